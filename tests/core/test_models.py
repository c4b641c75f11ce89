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
    with pytest.raises(ParameterError, match=r"line 4: time must increase"):
        PowerProfile.from_csv(str(f))
    with pytest.raises(ParameterError, match="cannot read"):
        PowerProfile.from_csv(str(tmp_path / "missing.csv"))


@pytest.mark.parametrize("text, message", [
    ("time,P_ref,P_ref\n0,1,2\n10,3,4\n", r"line 1: the header must name two columns"),
    ("# note\ntime,power\n0,10\n\n10,abc\n", r"line 5: a value is missing, not a number"),
    ("0,10\n10,20,30\n", r"line 2: 3 values; it needs two"),
    ("time,power\n", r"has a header but no rows"),
    ("0,1\n1,2\n1,3\n", r"line 3: time must increase strictly \(1 s follows 1 s\)"),
])
def test_power_table_errors_name_the_file_line(tmp_path, text, message):
    f = tmp_path / "power.csv"
    f.write_text(text)
    with pytest.raises(ParameterError, match=message) as info:
        PowerProfile.from_csv(str(f))
    assert info.value.variable == "power_table" and str(f) in str(info.value)


def test_regulation_reference():
    beta_r, omega_r, omega_r_dot = ConstantAttitudeReference(np.array([1.0, 0, 0, 0]), np.zeros(3))(12.0)
    np.testing.assert_array_equal(beta_r, [1, 0, 0, 0])
    assert not omega_r.any() and not omega_r_dot.any()
    with pytest.raises(ParameterError, match="beta_r.*unit"):
        ConstantAttitudeReference(np.array([1.0, 1.0, 0, 0]), np.zeros(3))
