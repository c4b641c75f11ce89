"""Fixed-step integration of the plant over one communication step (inputs held).

Classical fourth-order Runge-Kutta with ``substeps`` equal sub-steps per call; the
quaternion is renormalised at the end of each call (SPEC §1 allows it).  The
sub-step count is chosen from the fastest rotation in the state so that the local
error stays far below the momentum-drift budget (see ``substeps_for``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

Derivative = Callable[[np.ndarray], np.ndarray]

MAX_ANGLE_PER_SUBSTEP = 0.005
"""Largest rotation [rad] of body or gimbals allowed in one RK4 sub-step."""


def rk4(f: Derivative, x: np.ndarray, h: float, substeps: int = 1) -> np.ndarray:
    """Advance dx/dt = f(x) by h [s] with ``substeps`` classical RK4 steps."""
    dt = h / substeps
    for _ in range(substeps):
        k1 = f(x)
        k2 = f(x + (0.5 * dt) * k1)
        k3 = f(x + (0.5 * dt) * k2)
        k4 = f(x + dt * k3)
        x = x + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
    return x


def substeps_for(h: float, rates: np.ndarray, max_angle: float = MAX_ANGLE_PER_SUBSTEP) -> int:
    """Sub-steps so that no rate [rad/s] turns more than ``max_angle`` in one sub-step."""
    fastest = float(np.max(np.abs(rates))) if rates.size else 0.0
    return max(1, math.ceil(abs(h) * fastest / max_angle))
