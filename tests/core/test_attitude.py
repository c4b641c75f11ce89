import numpy as np
import pytest

from vscmg.core.attitude import (
    check_unit_quaternion,
    cross,
    dcm_from_quaternion,
    q_matrix,
    quaternion_from_dcm,
    relative_quaternion,
    rotation_angle,
    skew,
)
from vscmg.core.errors import ParameterError

from .helpers import random_unit_quaternion


def test_skew_and_cross_agree_with_numpy():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-15)
    np.testing.assert_allclose(cross(a, b), np.cross(a, b), atol=1e-15)


def test_dcm_is_a_proper_rotation_and_round_trips():
    rng = np.random.default_rng(2)
    for _ in range(200):
        beta = random_unit_quaternion(rng)
        C = dcm_from_quaternion(beta)
        np.testing.assert_allclose(C @ C.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(C) == pytest.approx(1.0, abs=1e-14)
        back = quaternion_from_dcm(C)
        np.testing.assert_allclose(back, beta * np.sign(beta[0]), atol=1e-14)


def test_dcm_of_a_rotation_about_b3():
    angle = 0.3
    beta = np.array([np.cos(angle / 2), 0, 0, np.sin(angle / 2)])
    # N components -> B components of a frame turned by +angle about the common 3-axis
    expected = np.array([[np.cos(angle), np.sin(angle), 0], [-np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    np.testing.assert_allclose(dcm_from_quaternion(beta), expected, atol=1e-15)


def test_kinematics_match_the_strapdown_equation():
    """beta_dot = 1/2 Q(beta) omega must give dL_BN/dt = -omega~ L_BN (independent of Q)."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        beta, omega = random_unit_quaternion(rng), rng.normal(size=3)
        beta_dot = 0.5 * q_matrix(beta) @ omega
        h = 1e-6
        dC = (dcm_from_quaternion(beta + h * beta_dot) - dcm_from_quaternion(beta - h * beta_dot)) / (2 * h)
        np.testing.assert_allclose(dC, -skew(omega) @ dcm_from_quaternion(beta), atol=1e-8)
        assert beta @ beta_dot == pytest.approx(0.0, abs=1e-15)  # keeps |beta| = 1


def test_relative_quaternion_is_that_of_L_BR():
    rng = np.random.default_rng(4)
    for _ in range(100):
        beta, beta_r = random_unit_quaternion(rng), random_unit_quaternion(rng)
        d = relative_quaternion(beta, beta_r)
        L_BR = dcm_from_quaternion(beta) @ dcm_from_quaternion(beta_r).T
        np.testing.assert_allclose(dcm_from_quaternion(d), L_BR, atol=1e-13)
        assert d[0] >= 0.0
        assert np.linalg.norm(d) == pytest.approx(1.0, abs=1e-14)


def test_rotation_angle():
    assert rotation_angle(np.array([np.cos(0.4), np.sin(0.4), 0, 0])) == pytest.approx(0.8)
    assert rotation_angle(np.array([1.0, 0, 0, 0])) == 0.0


def test_non_unit_quaternion_is_rejected_by_name():
    with pytest.raises(ParameterError, match=r"beta_init.*unit quaternion.*1\.1"):
        check_unit_quaternion(np.array([1.1, 0, 0, 0]), "beta_init")
    with pytest.raises(ParameterError, match="4 finite numbers"):
        check_unit_quaternion(np.array([1.0, 0, 0]), "beta_init")
    np.testing.assert_allclose(check_unit_quaternion(np.array([1 + 1e-9, 0, 0, 0]), "b"), [1, 0, 0, 0])
