"""The Controller block (thesis Fig. 4.2): required torque, then steering.

Given the measured state and the reference it returns the actuator commands
(gamma_ddot_c, Omega_dot_c), the required torque tau_r and the steering diagnostics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .attitude import NO_ATTITUDE_NORM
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


MIN_QUATERNION_NORM = NO_ATTITUDE_NORM
"""Quaternion inputs shorter than this mean 'no attitude available'; others are normalised."""


def controller_block(
    sc: Spacecraft, gains: ControlGains, steering_gains: SteeringGains, beta_m, omega_m, gamma_m, gamma_dot_m,
    Omega_m, beta_r, omega_r, omega_r_dot, P_ref: float,
) -> ControllerOutput | None:
    """The Controller block as the FMU runs it: both quaternions normalised, and None (command
    nothing) when one is shorter than MIN_QUATERNION_NORM, e.g. a Jacobi master's first step.
    The readable reference of the compiled block (``vscmg_controller`` in kernels.c)."""
    beta_r, beta_m = np.asarray(beta_r, dtype=float), np.asarray(beta_m, dtype=float)
    norm_r, norm_m = math.sqrt(float(beta_r @ beta_r)), math.sqrt(float(beta_m @ beta_m))
    if min(norm_r, norm_m) < MIN_QUATERNION_NORM:
        return None
    return controller_commands(sc, gains, steering_gains, beta_m / norm_m, omega_m, gamma_m, gamma_dot_m, Omega_m,
                               beta_r / norm_r, omega_r, omega_r_dot, P_ref)
