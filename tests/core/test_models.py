"""Reference models of the core (motors, sensors and disturbances have their own test modules)."""

import numpy as np
import pytest

from vscmg.core.errors import ParameterError
from vscmg.core.reference import ConstantAttitudeReference, PowerProfile


def test_default_power_profile_matches_spec_table():
    p = PowerProfile.default()
    assert p(0.0) == 1000.0 and p(300.0) == 1000.0 and p(305.0) == pytest.approx(160.0)
    assert p(630.0) == -1500.0 and p(910.0) == 1000.0 and p(5000.0) == 1000.0


def test_power_profile_from_csv(tmp_path):
    f = tmp_path / "power.csv"
    f.write_text("time,power\n0,10\n10,20\n")
    assert PowerProfile.from_csv(str(f))(5.0) == 15.0
    f.write_text("time,power\n0,10\n10,20\n5,30\n")
    with pytest.raises(ParameterError, match=r"power_time\[3\].*increase"):
        PowerProfile.from_csv(str(f))
    with pytest.raises(ParameterError, match="cannot read"):
        PowerProfile.from_csv(str(tmp_path / "missing.csv"))


def test_regulation_reference():
    beta_r, omega_r, omega_r_dot = ConstantAttitudeReference(np.array([1.0, 0, 0, 0]), np.zeros(3))(12.0)
    np.testing.assert_array_equal(beta_r, [1, 0, 0, 0])
    assert not omega_r.any() and not omega_r_dot.any()
    with pytest.raises(ParameterError, match="beta_r.*unit"):
        ConstantAttitudeReference(np.array([1.0, 1.0, 0, 0]), np.zeros(3))
