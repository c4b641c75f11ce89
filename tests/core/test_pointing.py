"""The Iridium 25578 pointing reference: exact rates against central differences (docs/model.md §12.4)."""

import numpy as np
import pytest

from vscmg.core.attitude import dcm_from_quaternion, q_matrix
from vscmg.core.orbit import (
    CAPE_CANAVERAL,
    EARTH_RATE,
    IRIDIUM_ELEMENTS,
    IRIDIUM_EPOCH,
    KeplerOrbit,
    julian_date,
    rotating_target,
    sun_direction,
)
from vscmg.core.pointing import PointingSingularity, TargetPointing, continue_sign

ORBIT = KeplerOrbit(**IRIDIUM_ELEMENTS)
SUN = sun_direction(julian_date(IRIDIUM_EPOCH))
REF = TargetPointing(ORBIT, np.array(CAPE_CANAVERAL), EARTH_RATE, SUN)


def test_typical_magnitudes():
    _, w0, _ = REF(0.0)
    np.testing.assert_allclose(w0, [0.52e-3, -1.11e-3, -0.26e-3], atol=0.01e-3)
    rates = [REF(t) for t in np.arange(0.0, ORBIT.period, 2.0)]
    assert max(np.linalg.norm(w) for _, w, _ in rates) == pytest.approx(0.044, abs=0.001)
    assert max(np.linalg.norm(wd) for _, _, wd in rates) == pytest.approx(1.2e-3, abs=0.1e-3)


def test_kinematics_and_rate_derivative_match_central_differences():
    rng = np.random.default_rng(61)
    h = 1e-3
    for t in rng.uniform(0.0, ORBIT.period, 1000):
        beta, w, wd = REF(t)
        b_p, w_p, _ = REF(t + h)
        b_m, w_m, _ = REF(t - h)
        b_p, b_m = continue_sign(b_p, beta), continue_sign(b_m, beta)
        beta_dot = (b_p - b_m) / (2 * h)
        w_fd = 2.0 * q_matrix(beta).T @ beta_dot  # beta_dot = 1/2 Q(beta) omega  <=>  omega = 2 Q^T beta_dot
        assert np.max(np.abs(w_fd - w)) < 1e-9
        assert np.max(np.abs((w_p - w_m) / (2 * h) - wd)) < 1e-9


def test_frame_geometry():
    for t in (0.0, 605.0, 3000.0):
        beta, _, _ = REF(t)
        L = dcm_from_quaternion(beta)
        x, y, z = L
        r, _, _ = ORBIT.state(t)
        target, _, _ = rotating_target(np.array(CAPE_CANAVERAL), EARTH_RATE, t)
        np.testing.assert_allclose(z, (target - r) / np.linalg.norm(target - r), atol=1e-12)
        assert abs(y @ SUN) < 1e-12 and x @ SUN > 0.0  # the sun is in the x-z plane, on the +x side
        np.testing.assert_allclose(L @ L.T, np.eye(3), atol=1e-12)


def test_sun_on_the_line_of_sight_is_reported_with_the_time():
    r, _, _ = ORBIT.state(100.0)
    target, _, _ = rotating_target(np.array(CAPE_CANAVERAL), EARTH_RATE, 100.0)
    along = (target - r) / np.linalg.norm(target - r)
    ref = TargetPointing(ORBIT, np.array(CAPE_CANAVERAL), EARTH_RATE, along)
    with pytest.raises(PointingSingularity, match=r"undefined at t = 100 s"):
        ref(100.0)


def test_continue_sign():
    q = np.array([0.5, 0.5, 0.5, 0.5])
    np.testing.assert_array_equal(continue_sign(-q, q), q)
    np.testing.assert_array_equal(continue_sign(q, q), q)
    np.testing.assert_array_equal(continue_sign(-q, None), -q)
