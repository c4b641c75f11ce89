"""Weighted velocity steering with null-motion power tracking (docs/model.md §8, thesis 3.34-3.52).

Unknowns u = [Omega_dot; gamma_dot_d] (2n).  Attitude row block and power row:

    C1 u = F_pv,   C1 = [E  D],   F_pv = tau_r - F Omega          (3 equations)
    C2 u = P_ref,  C2 = [Omega^T diag(I_Ws), 0_n]                  (1 equation)

    delta = sigma_min(C1)                      singularity measure [N m s]
    W = diag(W_s0 exp(-mu delta) (n times), W_g0 (n times))
    C1^+ = W C1^T (C1 W C1^T)^-1,  u0 = C1^+ F_pv
    P_N = I - C1^+ C1,  u_n = P_N C2^T (C2 P_N C2^T)^-1 (P_ref - C2 u0),  u = u0 + u_n
    gamma_ddot_c = lambda (gamma_dot_d - gamma_dot),  Omega_dot_c = u[:n]

Both inverses are guarded: when a matrix is too ill-conditioned a damped
(singularity-robust) inverse is used instead and reported; the result is never NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .attitude import cross, skew
from .errors import ParameterError
from .linalg3 import inverse3, symmetric_eigenvalues3
from .spacecraft import Spacecraft

CONDITION_LIMIT = 1e10
"""Largest condition number of C1 W C1^T that is inverted exactly."""

POWER_PIVOT_LIMIT = 1e-12
"""Smallest C2 P_N C2^T, relative to |C2|^2, that is inverted exactly."""

ROBUST_NONE = 0
ROBUST_ATTITUDE = 1  # C1 W C1^T was damped
ROBUST_POWER = 2  # C2 P_N C2^T was damped


@dataclass(frozen=True)
class SteeringGains:
    """Mode weights and loop gain (Table 5.1): W_s0, W_g0 > 0, mu >= 0 [1/(N m s)], lambda > 0 [1/s]."""

    W_s0: float = 40.0
    W_g0: float = 1.0
    mu: float = 1e-4
    lam: float = 1.0

    def __post_init__(self) -> None:
        for name, value, strict in (
            ("W_s0", self.W_s0, True),
            ("W_g0", self.W_g0, True),
            ("mu", self.mu, False),
            ("lambda", self.lam, True),
        ):
            if not np.isfinite(value) or value < 0.0 or (strict and value == 0.0):
                rule = "must be positive" if strict else "must not be negative"
                raise ParameterError(name, f"{rule}; got {value:g}")


@dataclass(frozen=True)
class SteeringResult:
    """Actuator commands and diagnostics of one steering solution."""

    gamma_ddot_c: np.ndarray  # [rad/s^2]
    Omega_dot_c: np.ndarray  # [rad/s^2]
    gamma_dot_d: np.ndarray  # desired gimbal rates [rad/s]
    delta: float  # singularity measure sigma_min(C1) [N m s]
    W_s: float  # wheel-mode weight
    robust: int  # bit mask: ROBUST_ATTITUDE | ROBUST_POWER
    C1: np.ndarray | None = None  # the matrices, for checks (the plain-float kernel leaves them out)
    F_pv: np.ndarray | None = None
    C2: np.ndarray | None = None


def steering_matrices(
    sc: Spacecraft, G_s, G_t, omega, Omega, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """C1 = [E  D_s + R] (3 x 2n) and F Omega = omega x (E Omega) [N m]."""
    E = G_s * sc.I_Ws
    w_s, w_t = omega @ G_s, omega @ G_t
    dJ = sc.J_s - sc.J_t
    w_x_gg = skew(omega) @ sc.G_g  # omega x g_g of every unit
    D_s = G_t * (sc.I_Ws * Omega) + G_t * (dJ * w_s) + G_s * (dJ * w_t) + w_x_gg * sc.J_g
    return np.hstack([E, D_s + R]), cross(omega, E @ Omega)


def singularity_measure(C1: np.ndarray) -> float:
    """delta = sigma_min(C1) [N m s] (from the 3x3 Gram matrix; an SVD where that loses digits)."""
    low, _, high = symmetric_eigenvalues3(C1 @ C1.T)
    if low > 1e-8 * high:
        return math.sqrt(low)
    return float(np.linalg.svd(C1, compute_uv=False)[-1])


def _guarded_inverse(A: np.ndarray) -> tuple[np.ndarray, bool]:
    """Inverse of the symmetric positive semi-definite 3x3 A, damped when ill-conditioned."""
    low, _, high = symmetric_eigenvalues3(A)
    high = max(high, 1e-300)
    if low > high / CONDITION_LIMIT:
        return inverse3(A), False
    return inverse3(A + (high / CONDITION_LIMIT) * np.eye(3)), True


def steer(
    sc: Spacecraft,
    gains: SteeringGains,
    G_s: np.ndarray,
    G_t: np.ndarray,
    omega: np.ndarray,
    gamma_dot: np.ndarray,
    Omega: np.ndarray,
    R: np.ndarray,
    tau_r: np.ndarray,
    P_ref: float,
) -> SteeringResult:
    """Solve the steering law for tau_r [N m] and P_ref [W] (see module docstring)."""
    n = sc.n
    C1, F_Omega = steering_matrices(sc, G_s, G_t, omega, Omega, R)
    F_pv = tau_r - F_Omega
    delta = singularity_measure(C1)
    W_s = gains.W_s0 * math.exp(-gains.mu * delta)
    w = np.concatenate([np.full(n, W_s), np.full(n, gains.W_g0)])
    C1W = C1 * w  # C1 diag(w)
    robust = ROBUST_NONE
    A_inv, damped = _guarded_inverse(C1W @ C1.T)
    if damped:
        robust |= ROBUST_ATTITUDE
    # C1^+ = W C1^T (C1 W C1^T)^-1;  P_N C2^T = C2^T - C1^+ (C1 C2^T)  (P_N itself is never formed)
    u0 = C1W.T @ (A_inv @ F_pv)
    C2 = np.concatenate([sc.I_Ws * Omega, np.zeros(n)])
    v = C2 - C1W.T @ (A_inv @ (C1 @ C2))
    pivot = float(C2 @ v)
    scale = float(C2 @ C2)
    P_m = P_ref - float(C2 @ u0)
    if scale == 0.0:
        u = u0  # wheels at rest: no power can be exchanged
        robust |= ROBUST_POWER if P_m != 0.0 else 0
    elif pivot > POWER_PIVOT_LIMIT * scale:
        u = u0 + v * (P_m / pivot)
    else:
        u = u0 + v * (P_m / (pivot + POWER_PIVOT_LIMIT * scale))
        robust |= ROBUST_POWER
    gamma_dot_d = u[n:]
    return SteeringResult(
        gamma_ddot_c=gains.lam * (gamma_dot_d - gamma_dot),
        Omega_dot_c=u[:n].copy(),
        gamma_dot_d=gamma_dot_d.copy(),
        delta=delta,
        W_s=W_s,
        robust=robust,
        C1=C1,
        F_pv=F_pv,
        C2=C2,
    )
