"""The Controller block (thesis Fig. 4.2): required torque, then steering.

Given the measured state and the reference it returns the actuator commands
(gamma_ddot_c, Omega_dot_c), the required torque tau_r and the steering diagnostics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .control import ControlGains, TrackingError, required_torque, steering_matrix_R
from .spacecraft import Spacecraft
from .steering import SteeringGains, SteeringResult, steer


@dataclass(frozen=True)
class ControllerOutput:
    """Commands and diagnostics of the controller at one instant."""

    tau_r: np.ndarray  # [N m] in B
    steering: SteeringResult
    error: TrackingError


def controller_commands(
    sc: Spacecraft,
    gains: ControlGains,
    steering_gains: SteeringGains,
    beta,
    omega,
    gamma,
    gamma_dot,
    Omega,
    beta_r,
    omega_r,
    omega_r_dot,
    P_ref: float,
) -> ControllerOutput:
    """Required torque (law I or II) and the steering/power-tracking solution."""
    G_s, G_t = sc.spin_transverse_axes(gamma)
    I_T = sc.total_inertia(G_s, G_t)
    tau_r, err = required_torque(gains, I_T, beta, omega, beta_r, omega_r, omega_r_dot)
    R = steering_matrix_R(sc, G_s, G_t, err.omega_error)
    result = steer(sc, steering_gains, G_s, G_t, omega, gamma_dot, Omega, R, tau_r, P_ref)
    return ControllerOutput(tau_r=tau_r, steering=result, error=err)
