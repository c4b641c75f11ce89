"""Controllers I and II (docs/model.md §7): Lyapunov decrease, error definitions, equivalence in regulation."""

import numpy as np
import pytest

from vscmg.core.attitude import dcm_from_quaternion, q_matrix
from vscmg.core.control import (
    ControlGains,
    lyapunov_function,
    required_torque,
    steering_matrix_R,
    tracking_error,
)
from vscmg.core.dynamics import StateLayout
from vscmg.core.errors import ParameterError
from vscmg.core.steering import steering_matrices

from .helpers import flow, random_spacecraft, random_state, random_unit_quaternion

K = np.diag([700.0, 650.0, 720.0])


def _reference(rng):
    return random_unit_quaternion(rng), rng.normal(scale=0.02, size=3), rng.normal(scale=1e-3, size=3)


def _reference_at(t, beta_r, omega_r, omega_r_dot):
    """A smooth reference through (beta_r, omega_r) at t = 0 obeying beta_r_dot = 1/2 Q(beta_r) omega_r."""
    b = beta_r + t * 0.5 * q_matrix(beta_r) @ omega_r
    return b / np.linalg.norm(b), omega_r + t * omega_r_dot


def _lyapunov_at(t, sc, gains, x, gdd, Od, ref):
    """V at time t along the plant driven by (gdd, Od) and the reference through ref at t = 0."""
    lay = StateLayout(sc.n)
    y = flow(sc, x, t, gdd, Od)
    I_T = sc.total_inertia(*sc.spin_transverse_axes(y[lay.gamma]))
    b_r, w_r = _reference_at(t, *ref)
    err = tracking_error(gains.law, y[lay.beta], y[lay.omega], b_r, w_r, ref[2])
    return lyapunov_function(gains, I_T, err)


@pytest.mark.parametrize("law", [1, 2])
def test_lyapunov_rate_is_minus_delta_omega_K_delta_omega(law):
    """With actuators that realise tau_r exactly, dV/dt along the true plant = -dw^T K dw <= 0."""
    rng = np.random.default_rng(20 + law)
    gains = ControlGains(K=K, k=35.0, law=law)
    for _ in range(20):
        sc = random_spacecraft(rng)
        beta, w, g, gd, Om = random_state(rng)
        ref = _reference(rng)
        G_s, G_t = sc.spin_transverse_axes(g)
        I_T = sc.total_inertia(G_s, G_t)
        tau_r, err = required_torque(gains, I_T, beta, w, *ref)
        R = steering_matrix_R(sc, G_s, G_t, err.omega_error)
        C1, F_Omega = steering_matrices(sc, G_s, G_t, w, Om, R)
        # gimbal and wheel accelerations with B gdd + E Od = tau_r - D gd - F Omega exactly
        B = sc.G_g * sc.J_g
        rhs = tau_r - C1[:, 4:] @ gd - F_Omega
        sol = np.linalg.lstsq(np.hstack([B, C1[:, :4]]), rhs, rcond=None)[0]
        gdd, Od = sol[:4], sol[4:]
        x = StateLayout(4).pack(beta, w, g, gd, Om)
        h = 1e-6  # the accelerations that realise tau_r exactly are large: keep h small
        V_dot = (_lyapunov_at(h, sc, gains, x, gdd, Od, ref) - _lyapunov_at(-h, sc, gains, x, gdd, Od, ref)) / (2 * h)
        expected = -err.omega_error @ K @ err.omega_error
        assert expected <= 0.0
        assert V_dot == pytest.approx(expected, rel=1e-5, abs=1e-9)


def test_controller_II_error_is_the_quaternion_of_L_BR():
    rng = np.random.default_rng(30)
    for _ in range(50):
        beta, beta_r = random_unit_quaternion(rng), random_unit_quaternion(rng)
        omega, omega_r, omega_r_dot = rng.normal(size=(3, 3))
        err = tracking_error(2, beta, omega, beta_r, omega_r, omega_r_dot)
        L_BR = dcm_from_quaternion(beta) @ dcm_from_quaternion(beta_r).T
        np.testing.assert_allclose(err.L_BR, L_BR, atol=1e-14)
        np.testing.assert_allclose(dcm_from_quaternion(err.beta_error), L_BR, atol=1e-13)
        assert err.beta_error[0] >= 0.0  # shorter rotation
        np.testing.assert_allclose(err.omega_error, omega - L_BR @ omega_r, atol=1e-14)


def test_both_laws_give_the_same_torque_in_regulation():
    """beta_r = [1,0,0,0], omega_r = 0: Q(beta)^T beta_r = -beta_v, so -k Q^T beta_r = +k delta_beta_v."""
    rng = np.random.default_rng(31)
    sc = random_spacecraft(rng)
    for _ in range(50):
        beta, w, g, _, _ = random_state(rng)
        beta = beta * np.sign(beta[0])  # the shorter rotation, as law II chooses
        I_T = sc.total_inertia(*sc.spin_transverse_axes(g))
        ref = (np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3))
        tau1, _ = required_torque(ControlGains(K, 35.0, 1), I_T, beta, w, *ref)
        tau2, _ = required_torque(ControlGains(K, 35.0, 2), I_T, beta, w, *ref)
        np.testing.assert_allclose(tau1, tau2, rtol=1e-12, atol=1e-9)


def test_law_II_takes_the_shorter_rotation_where_law_I_does_not():
    beta = np.array([-0.5, 0.5, 0.5, 0.5])  # the same attitude as -beta
    I_T = np.diag([1.0, 2.0, 3.0])
    ref = (np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3))
    tau1, _ = required_torque(ControlGains(K, 35.0, 1), I_T, beta, np.zeros(3), *ref)
    tau2, _ = required_torque(ControlGains(K, 35.0, 2), I_T, beta, np.zeros(3), *ref)
    tau2_flipped, _ = required_torque(ControlGains(K, 35.0, 2), I_T, -beta, np.zeros(3), *ref)
    np.testing.assert_allclose(tau2, tau2_flipped)
    np.testing.assert_allclose(tau1, -tau2)


@pytest.mark.parametrize(
    "kwargs, pattern",
    [
        (dict(K=np.diag([700.0, -1.0, 700.0]), k=35.0), "K.*positive definite"),
        (dict(K=np.array([[700.0, 1, 0], [0, 700, 0], [0, 0, 700]]), k=35.0), "K.*symmetric"),
        (dict(K=np.eye(2), k=35.0), "K.*3x3"),
        (dict(K=K, k=0.0), "'k'.*positive"),
        (dict(K=K, k=35.0, law=3), "law.*1 .*or 2"),
    ],
)
def test_bad_gains_are_named(kwargs, pattern):
    with pytest.raises(ParameterError, match=pattern):
        ControlGains(**kwargs)
