"""The Estimator FMU as a host drives it (docs/model.md §17): no attitude before the first sample, a new
star-tracker sample is used once, the gyro bias is found."""

import re

import numpy as np
import pytest

from vscmg.core.sensors import small_rotation
from vscmg.cosim.fmi import Slave

QUAT = [f"beta_e[{i}]" for i in range(4)]
BIAS = [f"bias_e[{i}]" for i in (1, 2, 3)]


def _set(slave, beta, omega):
    slave.set_values({**{f"beta_m[{i}]": float(beta[i]) for i in range(4)},
                      **{f"omega_m[{i + 1}]": float(omega[i]) for i in range(3)}})


def test_no_attitude_until_the_first_sample_then_the_bias_is_found(fmus):
    rng = np.random.default_rng(3)
    bias = np.radians(np.array([2.0, -1.0, 1.5])) / 3600.0  # deg/h
    star = np.radians(np.array([7.0, 7.0, 50.0]) / 3600.0)
    with Slave(fmus["Estimator"]) as est:
        est.initialize(0.0)
        assert all(v == 0.0 for v in est.get_values(QUAT).values())  # zero inputs: no attitude yet
        beta, w, h = np.array([0.5, 0.5, 0.5, 0.5]), np.array([0.01, -0.02, 0.005]), 0.1
        sigma0 = None
        for k in range(3000):
            measured = small_rotation(beta, star * rng.normal(size=3))
            _set(est, measured, w + bias + 1e-5 * rng.normal(size=3))
            out = est.get_values(QUAT + BIAS + ["sigma_bias[1]"])
            if k == 0:
                sigma0 = out["sigma_bias[1]"]
                np.testing.assert_allclose([out[q] for q in QUAT], measured, atol=1e-12)  # starts from it
            est.do_step(k * h, h)
            beta = small_rotation(beta, w * h)
        found = np.array([out[b] for b in BIAS])
        sigma = out["sigma_bias[1]"]
        assert sigma < 0.5 * sigma0
        assert np.all(np.abs(found - bias) < 3.0 * sigma), (found, bias, sigma)


def test_a_held_sample_is_used_once(fmus):
    """The Sensors hold a star-tracker sample between updates: the same beta_m twice is one update."""
    with Slave(fmus["Estimator"]) as a, Slave(fmus["Estimator"], "second") as b:
        for s in (a, b):
            s.initialize(0.0)
        beta, w = np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)
        for s in (a, b):
            _set(s, beta, w)
            s.get_values(QUAT)
            s.do_step(0.0, 0.1)
        _set(a, beta, w)  # the same sample again: propagate only
        _set(b, small_rotation(beta, np.array([1e-5, 0.0, 0.0])), w)  # a new one: an update
        sa, sb = (s.get_values(["sigma_theta[1]"])["sigma_theta[1]"] for s in (a, b))
        assert sb < sa


def test_estimator_rejects_a_bad_correlation_time(fmus):
    from vscmg.cosim.fmi import FmuError

    with Slave(fmus["Estimator"]) as est, pytest.raises(FmuError, match="gyro_bias_time"):
        est.initialize(0.0, parameters={"gyro_bias_time": 0.0})


@pytest.mark.parametrize("name, value, unit", [("gyro_arw", -0.07, "deg/sqrt(h)"),
                                               ("star_tracker_noise_z", 0.0, "arcsec"),
                                               ("gyro_rrw", -1.0, "deg/h/sqrt(h)")])
def test_a_bad_noise_value_is_named_as_the_user_gave_it(fmus, name, value, unit):
    """Not as the filter's internal sigma_v (rad/sqrt(s)) it becomes: the user's name, value and unit."""
    from vscmg.cosim.fmi import FmuError

    with Slave(fmus["Estimator"]) as estimator, pytest.raises(FmuError, match=rf"parameter '{name}': must .*; got "
                                                                               rf"{value:g} {re.escape(unit)}"):
        estimator.initialize(0.0, parameters={name: value})
