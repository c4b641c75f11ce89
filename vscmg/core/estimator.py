"""Multiplicative extended Kalman filter for attitude and gyro bias (docs/model.md §17; core only so far).

Lefferts, Markley & Shuster (1982); Markley & Crassidis, *Fundamentals of Spacecraft Attitude
Determination and Control* (2014), ch. 6.  Conventions of docs/model.md §1: ``beta`` is the N->B
quaternion (scalar first), rates in B.  Gyro model: ``omega_m = omega + b + eta_v`` with the
angle random walk ``sigma_v`` [rad/sqrt(s)] and a bias random walk ``db/dt = eta_u``,
``sigma_u`` [rad/s^(3/2)].  The attitude error is the small rotation ``dtheta`` [rad, B] from
the estimate to the truth (``L_BN = L(dtheta) L_B^N``, :func:`sensors.small_rotation`); the
error state is ``[dtheta, db]`` (6) with covariance ``P``.

* Propagation over a step h with ``omega_hat = omega_m - b_hat`` held:
  ``beta_hat <- L(omega_hat h) beta_hat``; ``Phi = [[R, -J], [0, 1]]`` with ``R = exp(-[w x] h)``
  and ``J = int_0^h exp(-[w x] s) ds``; ``Q`` the Farrenkopf discrete noise
  ``[[sv^2 h + su^2 h^3/3, -su^2 h^2/2], [-su^2 h^2/2, su^2 h]] x 1``.
* Update with a star-tracker quaternion ``beta_m`` of noise ``sigma_st`` (B axes, rad):
  residual ``y`` = the rotation from the estimate to ``beta_m``, ``H = [1, 0]``, Joseph form.
"""

from __future__ import annotations

import math

import numpy as np

from .attitude import error_rotation_vectors, skew
from .errors import ParameterError
from .sensors import small_rotation


def _rotation_and_integral(w: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(R, J): ``R = exp(-[w x] h)`` and ``J = int_0^h exp(-[w x] s) ds`` (Rodrigues, series near 0)."""
    W = skew(w)
    W2 = W @ W
    a = float(np.linalg.norm(w))
    x = a * h
    if x < 1e-4:  # the series of the three coefficients below (their closed forms lose digits here)
        a2 = a * a
        sine, one_cos, x_sine = h - a2 * h**3 / 6.0, h * h / 2.0 - a2 * h**4 / 24.0, h**3 / 6.0 - a2 * h**5 / 120.0
        return np.eye(3) - W * sine + W2 * one_cos, np.eye(3) * h - W * one_cos + W2 * x_sine
    R = np.eye(3) - W * (math.sin(x) / a) + W2 * ((1.0 - math.cos(x)) / (a * a))
    J = np.eye(3) * h - W * ((1.0 - math.cos(x)) / (a * a)) + W2 * ((x - math.sin(x)) / a**3)
    return R, J


class AttitudeEstimator:
    """The MEKF's state (``beta``, ``bias``, ``P``) and its two steps."""

    def __init__(self, sigma_v: float, sigma_u: float, sigma_st: np.ndarray, sigma_theta0: float = 1e-3,
                 sigma_bias0: float = 1e-4):
        for name, value in (("sigma_v", sigma_v), ("sigma_u", sigma_u), ("sigma_theta0", sigma_theta0),
                            ("sigma_bias0", sigma_bias0)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ParameterError(name, f"must be finite and >= 0; got {value:g}")
        st = np.broadcast_to(np.asarray(sigma_st, dtype=float), (3,)).copy()
        if not np.all(np.isfinite(st)) or np.any(st <= 0.0):
            raise ParameterError("sigma_st", "the star tracker's noise must be positive on every axis")
        self.sigma_v, self.sigma_u, self.R = float(sigma_v), float(sigma_u), np.diag(st * st)
        self.P0 = np.diag([sigma_theta0**2] * 3 + [sigma_bias0**2] * 3)
        self.beta: np.ndarray | None = None  # none until the first star-tracker sample
        self.bias = np.zeros(3)
        self.P = self.P0.copy()

    @property
    def initialised(self) -> bool:
        return self.beta is not None

    def initialise(self, beta_m: np.ndarray, bias: np.ndarray | None = None) -> None:
        """Start from a star-tracker sample (and a bias guess, default zero)."""
        b = np.asarray(beta_m, dtype=float)
        self.beta = b / math.sqrt(float(b @ b))
        self.bias = np.zeros(3) if bias is None else np.asarray(bias, dtype=float).copy()
        self.P = self.P0.copy()

    def rate(self, omega_m: np.ndarray) -> np.ndarray:
        """The estimated body rate ``omega_m - b_hat`` [rad/s, B]."""
        return np.asarray(omega_m, dtype=float) - self.bias

    def propagate(self, omega_m: np.ndarray, h: float) -> None:
        """Advance the estimate and its covariance over h [s] with the gyro rate held."""
        w = self.rate(omega_m)
        self.beta = small_rotation(self.beta, w * h)
        R, J = _rotation_and_integral(w, h)
        Phi = np.eye(6)
        Phi[:3, :3], Phi[:3, 3:] = R, -J
        sv2, su2 = self.sigma_v**2, self.sigma_u**2
        Q = np.zeros((6, 6))
        Q[:3, :3] = np.eye(3) * (sv2 * h + su2 * h**3 / 3.0)
        Q[:3, 3:] = Q[3:, :3] = -np.eye(3) * (su2 * h * h / 2.0)
        Q[3:, 3:] = np.eye(3) * (su2 * h)
        self.P = Phi @ self.P @ Phi.T + Q

    def residual(self, beta_m: np.ndarray) -> np.ndarray:
        """The rotation [rad, B] from the estimate to a measured attitude."""
        return error_rotation_vectors(np.asarray(beta_m, dtype=float), self.beta)[0]

    def update(self, beta_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Correct with a star-tracker sample; returns (residual, its covariance S) for NIS checks."""
        y = self.residual(beta_m)
        S = self.P[:3, :3] + self.R
        K = np.linalg.solve(S, self.P[:3, :]).T  # P H^T S^-1 (S and P symmetric)
        dx = K @ y
        self.beta = small_rotation(self.beta, dx[:3])
        self.bias = self.bias + dx[3:]
        A = np.eye(6)
        A[:, :3] -= K
        self.P = A @ self.P @ A.T + K @ self.R @ K.T
        return y, S

    @property
    def sigma_theta(self) -> np.ndarray:
        """1-sigma attitude error [rad] about the B axes."""
        return np.sqrt(np.diag(self.P)[:3])

    @property
    def sigma_bias(self) -> np.ndarray:
        """1-sigma bias error [rad/s]."""
        return np.sqrt(np.diag(self.P)[3:])
