"""The MEKF core (vscmg/core/estimator.py, docs/model.md §17): kinematics, consistency, bias convergence."""

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.stats import chi2

from vscmg.core.attitude import error_rotation_vectors, q_matrix, skew
from vscmg.core.estimator import AttitudeEstimator, _rotation_and_integral
from vscmg.core.sensors import small_rotation

ARW = 0.07 * np.pi / 180.0 / 60.0  # 0.07 deg/sqrt(h) in rad/sqrt(s) (the sensors-realistic gyro)
RRW = 0.01 * np.pi / 180.0 / 3600.0 / 60.0  # 0.01 deg/h/sqrt(h) in rad/s^(3/2)
STAR = np.radians(np.array([7.0, 7.0, 50.0]) / 3600.0)  # 7" cross-boresight, 50" about it


def test_propagation_is_the_exact_kinematics_and_the_transition_matrix_the_matrix_exponential():
    rng = np.random.default_rng(17)
    beta = rng.normal(size=4)
    beta /= np.linalg.norm(beta)
    w, h = np.array([0.03, -0.02, 0.05]), 0.1
    # beta_dot = 1/2 Q(beta) w integrated finely (RK4) against one rotation of w h
    b = beta.copy()
    for _ in range(1000):
        f = lambda q: 0.5 * q_matrix(q) @ w  # noqa: E731
        k1 = f(b)
        k2 = f(b + 0.5e-4 * k1)
        k3 = f(b + 0.5e-4 * k2)
        k4 = f(b + 1e-4 * k3)
        b = b + 1e-4 / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(small_rotation(beta, w * h), b, atol=1e-12)
    for scale, step in ((1.0, 0.1), (1e-6, 0.1), (30.0, 0.1)):  # both branches of the closed form
        ws = w * scale
        F = np.zeros((6, 6))
        F[:3, :3], F[:3, 3:] = -skew(ws), -np.eye(3)
        Phi = expm(F * step)
        R, J = _rotation_and_integral(ws, step)
        np.testing.assert_allclose(R, Phi[:3, :3], atol=1e-14)
        np.testing.assert_allclose(-J, Phi[:3, 3:], atol=1e-14)


def _campaign(runs: int, steps: int, h: float, seed: int, checkpoints):
    """Monte-Carlo runs of the filter on a simulated spacecraft: NEES at the checkpoints, summed
    over the runs, and the final bias errors with their sigmas."""
    nees = np.zeros(len(checkpoints))
    final = []
    for r in range(runs):
        rng = np.random.default_rng([seed, r])
        beta = rng.normal(size=4)
        beta /= np.linalg.norm(beta)
        bias = np.radians(rng.normal(scale=1.0, size=3)) / 3600.0  # turn-on bias ~1 deg/h
        f = AttitudeEstimator(ARW, RRW, STAR, sigma_theta0=STAR[2] * 3, sigma_bias0=np.radians(3.0) / 3600.0)
        f.initialise(small_rotation(beta, STAR * rng.normal(size=3)))
        c = 0
        for k in range(steps):
            t = k * h
            w = np.array([0.02 * np.sin(0.01 * t), 0.01, -0.015 * np.cos(0.007 * t)])  # slewing
            omega_m = w + bias + ARW / np.sqrt(h) * rng.normal(size=3)
            f.propagate(omega_m, h)
            beta = small_rotation(beta, w * h)
            bias = bias + RRW * np.sqrt(h) * rng.normal(size=3)
            f.update(small_rotation(beta, STAR * rng.normal(size=3)))
            if c < len(checkpoints) and k + 1 == checkpoints[c]:
                e = np.concatenate([error_rotation_vectors(beta, f.beta)[0], bias - f.bias])
                nees[c] += e @ np.linalg.solve(f.P, e)
                c += 1
        final.append((bias - f.bias, f.sigma_bias))
    return nees / runs, final


@pytest.mark.slow
def test_mekf_is_consistent_and_finds_the_gyro_bias():
    """NEES averaged over 8 runs at 8 times inside its 99.9 % chi-square bounds (6 x 8 dof);
    after 600 s every bias error within 3 sigma of its own estimate."""
    runs, h = 8, 0.1
    checkpoints = [500, 1000, 1500, 2000, 3000, 4000, 5000, 6000]
    nees, final = _campaign(runs, 6000, h, 2017, checkpoints)
    low, high = chi2.ppf([0.0005, 0.9995], 6 * runs) / runs
    assert np.all((nees > low) & (nees < high)), (nees, low, high)
    for error, sigma in final:
        assert np.all(np.abs(error) < 3.0 * sigma), (error, sigma)
    # and the bias is known far better than it was: from 3 deg/h (1 sigma) to below 0.3 deg/h
    assert max(float(np.max(s)) for _, s in final) < np.radians(0.3) / 3600.0


def test_estimator_rejects_bad_noise_parameters():
    from vscmg.core.errors import ParameterError

    with pytest.raises(ParameterError, match="sigma_st"):
        AttitudeEstimator(ARW, RRW, np.array([1e-5, 0.0, 1e-5]))
    with pytest.raises(ParameterError, match="sigma_v"):
        AttitudeEstimator(float("nan"), RRW, STAR)
