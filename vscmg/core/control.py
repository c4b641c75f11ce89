"""Lyapunov attitude controllers I and II: the required torque tau_r (docs/model.md §7).

The actuators must satisfy ``B gamma_ddot + E Omega_dot + D gamma_dot + F Omega = tau_r``
(thesis 3.33).  Inputs: measured attitude beta (N->B), body rate omega [rad/s] in B,
gimbal angles gamma [rad] and rates; reference beta_r (N->R), omega_r [rad/s] and
omega_r_dot [rad/s^2] in R components.

Controller I (thesis 3.32), delta_omega = omega - omega_r:
    tau_r = K delta_omega - k Q(beta)^T beta_r - I_T omega_r_dot - omega x (I_T omega)
Controller II (thesis 3.35 / C.73 corrected), delta_beta = quaternion of L_BR,
delta_omega = omega - L_BR omega_r:
    tau_r = K delta_omega + k delta_beta_v - omega x (I_T omega)
            - I_T L_BR omega_r_dot + I_T omega~ L_BR omega_r
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .attitude import cross, dcm_from_quaternion, q_matrix, relative_quaternion
from .errors import ParameterError
from .spacecraft import Spacecraft

LAWS = (1, 2)


@dataclass(frozen=True)
class ControlGains:
    """Controller gains: K (3x3, positive definite) [N m s/rad] and k > 0 [N m]."""

    K: np.ndarray
    k: float
    law: int = 1

    def __post_init__(self) -> None:
        K = np.asarray(self.K, dtype=float)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)):
            raise ParameterError("K", "must be a finite 3x3 matrix")
        scale = max(float(np.max(np.abs(K))), 1e-300)
        if np.max(np.abs(K - K.T)) > 1e-9 * scale:
            raise ParameterError("K", "must be symmetric (K[i,j] == K[j,i])")
        smallest = float(np.linalg.eigvalsh(0.5 * (K + K.T))[0])
        if smallest <= 0.0:
            raise ParameterError("K", f"must be positive definite; smallest eigenvalue {smallest:.6g}")
        if not np.isfinite(self.k) or self.k <= 0.0:
            raise ParameterError("k", f"must be positive; got {self.k:g}")
        if self.law not in LAWS:
            raise ParameterError("law", f"must be 1 (controller I) or 2 (controller II); got {self.law}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "k", float(self.k))


@dataclass(frozen=True)
class TrackingError:
    """Attitude and rate errors as each law defines them.

    ``beta_error`` is beta - beta_r (law I) or delta_beta of L_BR (law II);
    ``omega_error`` [rad/s] in B; ``L_BR`` maps R components to B components.
    """

    beta_error: np.ndarray
    omega_error: np.ndarray
    L_BR: np.ndarray
    omega_r_B: np.ndarray
    omega_r_dot_B: np.ndarray


def tracking_error(law: int, beta, omega, beta_r, omega_r, omega_r_dot) -> TrackingError:
    """Errors used by controller ``law`` (1 or 2); see the module docstring."""
    if law == 1:
        eye = np.eye(3)
        return TrackingError(beta - beta_r, omega - omega_r, eye, omega_r, omega_r_dot)
    L_BR = dcm_from_quaternion(beta) @ dcm_from_quaternion(beta_r).T
    w_r = L_BR @ omega_r
    return TrackingError(relative_quaternion(beta, beta_r), omega - w_r, L_BR, w_r, L_BR @ omega_r_dot)


def required_torque(
    gains: ControlGains, I_T: np.ndarray, beta, omega, beta_r, omega_r, omega_r_dot
) -> tuple[np.ndarray, TrackingError]:
    """Required torque tau_r [N m] in B, and the errors it was computed from."""
    err = tracking_error(gains.law, beta, omega, beta_r, omega_r, omega_r_dot)
    gyro = cross(omega, I_T @ omega)
    if gains.law == 1:
        tau = gains.K @ err.omega_error - gains.k * (q_matrix(beta).T @ beta_r) - I_T @ omega_r_dot - gyro
    else:
        tau = (
            gains.K @ err.omega_error
            + gains.k * err.beta_error[1:4]
            - gyro
            - I_T @ err.omega_r_dot_B
            + I_T @ cross(omega, err.omega_r_B)
        )
    return tau, err


def lyapunov_function(gains: ControlGains, I_T: np.ndarray, err: TrackingError) -> float:
    """The thesis' Lyapunov function: 3.25 (law I) or C.39 (law II)."""
    rate = 0.5 * err.omega_error @ I_T @ err.omega_error
    if gains.law == 1:
        return gains.k * float(err.beta_error @ err.beta_error) + float(rate)
    d = err.beta_error
    return gains.k * float(d[1:4] @ d[1:4] + (d[0] - 1.0) ** 2) + float(rate)


def steering_matrix_R(sc: Spacecraft, G_s, G_t, omega_error) -> np.ndarray:
    """R (3 x n) of thesis 3.28-3.29 (corrected): R gamma_dot = -1/2 I_T_dot delta_omega."""
    dJ = sc.J_s - sc.J_t
    return -0.5 * (G_t * (dJ * (omega_error @ G_s)) + G_s * (dJ * (omega_error @ G_t)))
