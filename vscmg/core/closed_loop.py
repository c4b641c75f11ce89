"""The whole workbench loop in one process, without FMI (a reference for the master).

Same sampled-data semantics as the co-simulation master in its default mode: at
each communication point t_k = t0 + k h the reference, the (ideal) sensors, the
controller and the motors are evaluated from the plant state at t_k, and the
delivered accelerations are held over [t_k, t_k + h] while the plant integrates.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .actuators import MotorModel
from .control import ControlGains
from .controller import controller_commands
from .disturbances import Disturbance
from .dynamics import StateLayout, advance, diagnostics
from .integrator import DEFAULT_TOLERANCE
from .reference import PowerProfile
from .spacecraft import Spacecraft
from .steering import SteeringGains

AttitudeReference = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass
class ClosedLoopResult:
    """Histories at the communication points; arrays have one row per point."""

    time: np.ndarray
    state: np.ndarray  # plant state x (see StateLayout)
    gamma_ddot_c: np.ndarray
    Omega_dot_c: np.ndarray
    tau_r: np.ndarray
    delta: np.ndarray
    P_ref: np.ndarray
    H_N: np.ndarray
    P_W: np.ndarray  # wheel power with the inputs held over the step ending at t_k


def simulate_closed_loop(
    sc: Spacecraft,
    gains: ControlGains,
    steering: SteeringGains,
    x0: np.ndarray,
    reference: AttitudeReference,
    power: PowerProfile,
    stop_time: float,
    step: float,
    wheel_motors: MotorModel | None = None,
    gimbal_motors: MotorModel | None = None,
    disturbance: Disturbance | None = None,
    start_time: float = 0.0,
    tolerance: float = DEFAULT_TOLERANCE,
    controller_spacecraft: Spacecraft | None = None,
) -> ClosedLoopResult:
    """Run the loop from ``start_time`` to ``stop_time`` with communication step ``step`` [s]."""
    n = sc.n
    lay = StateLayout(n)
    wheel_motors = wheel_motors or MotorModel("ideal", sc.I_Ws)
    gimbal_motors = gimbal_motors or MotorModel("ideal", sc.J_g)
    disturbance = disturbance or Disturbance()
    model = controller_spacecraft or sc
    steps = int(round((stop_time - start_time) / step))
    rows = steps + 1
    out = ClosedLoopResult(
        time=start_time + step * np.arange(rows), state=np.empty((rows, lay.size)),
        gamma_ddot_c=np.empty((rows, n)), Omega_dot_c=np.empty((rows, n)), tau_r=np.empty((rows, 3)),
        delta=np.empty(rows), P_ref=np.empty(rows), H_N=np.empty((rows, 3)), P_W=np.empty(rows),
    )
    x = np.array(x0, dtype=float)
    held = (np.zeros(n), np.zeros(n), disturbance.torque(start_time))
    hint = None
    for k in range(rows):
        t = out.time[k]
        beta_r, omega_r, omega_r_dot = reference(t)
        P_ref = power(t)
        beta, omega, gamma, gamma_dot, Omega = lay.unpack(x)
        cmd = controller_commands(model, gains, steering, beta, omega, gamma, gamma_dot, Omega,
                                  beta_r, omega_r, omega_r_dot, P_ref)
        diag = diagnostics(sc, x, *held)
        out.state[k] = x
        out.gamma_ddot_c[k] = cmd.steering.gamma_ddot_c
        out.Omega_dot_c[k] = cmd.steering.Omega_dot_c
        out.tau_r[k] = cmd.tau_r
        out.delta[k] = cmd.steering.delta
        out.P_ref[k] = P_ref
        out.H_N[k] = diag["H_N"]
        out.P_W[k] = diag["P_W"]
        if k == steps:
            break
        Omega_dot, _ = wheel_motors.deliver(cmd.steering.Omega_dot_c, Omega)
        gamma_ddot, _ = gimbal_motors.deliver(cmd.steering.gamma_ddot_c, gamma_dot)
        held = (gamma_ddot, Omega_dot, disturbance.torque(t))
        x, hint = advance(sc, x, gamma_ddot, Omega_dot, held[2], step, tolerance, hint)
    return out
