"""Velocity steering with null-motion power tracking (docs/model.md §8)."""

import numpy as np
import pytest

from vscmg.core.control import ControlGains
from vscmg.core.controller import controller_commands
from vscmg.core.errors import ParameterError
from vscmg.core.spacecraft import table_5_1_spacecraft
from vscmg.core.steering import ROBUST_ATTITUDE, ROBUST_POWER, SteeringGains, steer

from .helpers import random_spacecraft, random_state, random_unit_quaternion

GAINS = ControlGains(K=np.diag([700.0, 700.0, 700.0]), k=35.0, law=1)


def _solve(rng, steering=SteeringGains(), P_ref=None, law=1):
    sc = random_spacecraft(rng)
    beta, w, g, gd, Om = random_state(rng)
    ref = (random_unit_quaternion(rng), rng.normal(scale=0.01, size=3), rng.normal(scale=1e-3, size=3))
    P = rng.uniform(-1500, 1500) if P_ref is None else P_ref
    gains = ControlGains(GAINS.K, GAINS.k, law)
    return controller_commands(sc, gains, steering, beta, w, g, gd, Om, *ref, P), P, gd


@pytest.mark.parametrize("law", [1, 2])
def test_solution_meets_torque_and_power_equations(law):
    rng = np.random.default_rng(40 + law)
    for _ in range(200):
        out, P, _ = _solve(rng, law=law)
        s = out.steering
        u = np.concatenate([s.Omega_dot_c, s.gamma_dot_d])
        assert s.robust == 0
        scale = np.linalg.norm(s.F_pv) + np.linalg.norm(s.C1, 2) * np.linalg.norm(u)
        assert np.linalg.norm(s.C1 @ u - s.F_pv) <= 1e-9 * scale
        assert abs(s.C2 @ u - P) <= 1e-9 * max(abs(P), 1.0)


def test_unit_weights_give_the_plain_pseudo_inverse():
    rng = np.random.default_rng(43)
    for _ in range(50):
        sc = table_5_1_spacecraft()
        beta, w, g, gd, Om = random_state(rng)
        out = controller_commands(sc, GAINS, SteeringGains(1.0, 1.0, 0.0, 1.0), beta, w, g, gd, Om,
                                  np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3), 0.0)
        s = out.steering
        u_plain = np.linalg.pinv(s.C1) @ s.F_pv
        # choose P_ref so that no null motion is needed: then u = C1^+ F_pv exactly
        P = float(s.C2 @ u_plain)
        out = controller_commands(sc, GAINS, SteeringGains(1.0, 1.0, 0.0, 1.0), beta, w, g, gd, Om,
                                  np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3), P)
        u = np.concatenate([out.steering.Omega_dot_c, out.steering.gamma_dot_d])
        np.testing.assert_allclose(u, u_plain, rtol=1e-9, atol=1e-12)
        assert out.steering.W_s == 1.0


def test_weighted_solution_is_the_weighted_minimum_norm_one():
    """u0 = C1^+ F_pv minimises u^T W^-1 u on C1 u = F_pv: it is W^-1-orthogonal to the null space."""
    rng = np.random.default_rng(44)
    out, _, _ = _solve(rng, P_ref=None)
    s = out.steering
    # recover u0 by asking for exactly its power, so the null-motion term vanishes
    u_full = np.concatenate([s.Omega_dot_c, s.gamma_dot_d])
    null = np.linalg.svd(s.C1)[2][3:].T  # 8 x 5 basis of N(C1)
    n = 4
    w = np.concatenate([np.full(n, s.W_s), np.full(n, 1.0)])
    # u = u0 + u_n with u_n in N(C1): project u onto the W^-1-orthogonal complement of N(C1)
    M = null.T @ (null / w[:, None])
    u0 = u_full - null @ np.linalg.solve(M, null.T @ (u_full / w))
    np.testing.assert_allclose(s.C1 @ u0, s.F_pv, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(null.T @ (u0 / w), 0.0, atol=1e-9 * np.linalg.norm(u0))
    assert 0.0 < s.W_s < 40.0
    assert s.delta == pytest.approx(np.linalg.svd(s.C1, compute_uv=False)[-1])


def test_gimbal_rate_back_step():
    rng = np.random.default_rng(45)
    out, _, gd = _solve(rng, steering=SteeringGains(lam=2.5))
    np.testing.assert_allclose(out.steering.gamma_ddot_c, 2.5 * (out.steering.gamma_dot_d - gd))


def test_exactly_singular_configuration_gives_a_finite_reported_result():
    """Pyramid at gamma = 0 with wheels and body at rest: all spin axes lie in the b1-b2 plane."""
    sc = table_5_1_spacecraft()
    G_s, G_t = sc.spin_transverse_axes(np.zeros(4))
    R = np.zeros((3, 4))
    s = steer(sc, SteeringGains(), G_s, G_t, np.zeros(3), np.zeros(4), np.zeros(4), R,
              np.array([10.0, -5.0, 20.0]), 500.0)
    assert s.delta == pytest.approx(0.0, abs=1e-12)
    assert s.robust & ROBUST_ATTITUDE
    assert s.robust & ROBUST_POWER  # no wheel speed: power cannot be tracked
    for value in (s.gamma_ddot_c, s.Omega_dot_c, s.gamma_dot_d):
        assert np.all(np.isfinite(value))
    # the achievable part of the torque is still produced
    u = np.concatenate([s.Omega_dot_c, s.gamma_dot_d])
    np.testing.assert_allclose((s.C1 @ u)[:2], [10.0, -5.0], rtol=1e-6)


@pytest.mark.parametrize("kwargs, name", [(dict(W_s0=0.0), "W_s0"), (dict(W_g0=-1.0), "W_g0"),
                                          (dict(mu=-1e-4), "mu"), (dict(lam=0.0), "lambda")])
def test_bad_steering_gains_are_named(kwargs, name):
    with pytest.raises(ParameterError, match=f"'{name}'"):
        SteeringGains(**kwargs)
