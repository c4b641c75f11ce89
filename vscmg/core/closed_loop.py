"""The whole workbench loop in one process, without FMI (a reference for the master).

It runs the same block models the FMUs run (``controller_block``, the ``SENSORS``,
``WHEEL_MOTORS``/``GIMBAL_MOTORS`` and ``DISTURBANCES`` models, ``advance``) with the
master's default sampled-data semantics: at each communication point t_k = t0 + k h
the reference, the sensors, the controller, the motors and the disturbance are
evaluated from the plant state at t_k, their stateful models advance over
[t_k, t_k + h], and the delivered accelerations and torque are held over the step
while the plant integrates.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .actuators import IdealMotor, Motor
from .control import ControlGains
from .controller import controller_block
from .disturbances import DisturbanceInputs, DisturbanceModel, DisturbanceSum, NoDisturbance
from .dynamics import StateLayout, advance, diagnostics
from .integrator import DEFAULT_TOLERANCE
from .reference import PowerProfile
from .sensors import IdealSensors, Measurement, SensorModel
from .spacecraft import Spacecraft
from .steering import SteeringGains

AttitudeReference = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]
Position = Callable[[float], np.ndarray]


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
    tau_d: np.ndarray  # disturbance torque held over the step starting at t_k


def simulate_closed_loop(
    sc: Spacecraft,
    gains: ControlGains,
    steering: SteeringGains,
    x0: np.ndarray,
    reference: AttitudeReference,
    power: PowerProfile,
    stop_time: float,
    step: float,
    wheel_motors: Motor | None = None,
    gimbal_motors: Motor | None = None,
    disturbance: DisturbanceModel | DisturbanceSum | None = None,
    start_time: float = 0.0,
    tolerance: float = DEFAULT_TOLERANCE,
    controller_spacecraft: Spacecraft | None = None,
    sensors: SensorModel | None = None,
    position: Position | None = None,
) -> ClosedLoopResult:
    """Run the loop from ``start_time`` to ``stop_time`` with communication step ``step`` [s].

    ``position(t)`` is the spacecraft position r_N [m] the disturbance sees (default: none).
    """
    n = sc.n
    lay = StateLayout(n)
    wheel_motors = wheel_motors or IdealMotor(sc.I_Ws)
    gimbal_motors = gimbal_motors or IdealMotor(sc.J_g)
    disturbance = disturbance or NoDisturbance({})
    sensors = sensors or IdealSensors(n)
    model = controller_spacecraft or sc
    steps = int(round((stop_time - start_time) / step))
    rows = steps + 1
    out = ClosedLoopResult(
        time=start_time + step * np.arange(rows), state=np.empty((rows, lay.size)),
        gamma_ddot_c=np.empty((rows, n)), Omega_dot_c=np.empty((rows, n)), tau_r=np.empty((rows, 3)),
        delta=np.empty(rows), P_ref=np.empty(rows), H_N=np.empty((rows, 3)), P_W=np.empty(rows),
        tau_d=np.empty((rows, 3)),
    )
    x = np.array(x0, dtype=float)
    wheel_motors.reset()
    gimbal_motors.reset()
    disturbance.reset(start_time)
    sensors.reset(start_time, Measurement(*lay.unpack(x)))
    held = (np.zeros(n), np.zeros(n), np.zeros(3))
    hint = None
    for k in range(rows):
        t = out.time[k]
        beta_r, omega_r, omega_r_dot = reference(t)
        P_ref = power(t)
        true = Measurement(*lay.unpack(x))
        beta, _, gamma, gamma_dot, Omega = true.values()
        measured = sensors.measure(true, t)
        cmd = controller_block(model, gains, steering, *measured.values(), beta_r, omega_r, omega_r_dot, P_ref)
        if cmd is None:
            raise ValueError(f"closed loop: no usable attitude at t = {t:g} s")
        inputs = DisturbanceInputs(beta=beta, r_N=position(t) if position else np.zeros(3),
                                   I_T=sc.total_inertia(*sc.spin_transverse_axes(gamma)), gamma=gamma, Omega=Omega)
        tau_d = disturbance.torque(t, step, inputs)
        wheel = wheel_motors.deliver(cmd.steering.Omega_dot_c, Omega, step)
        gimbal = gimbal_motors.deliver(cmd.steering.gamma_ddot_c, gamma_dot, step)
        # diagnostics at t_k of the inputs held over the step that ended there; at the start time of
        # the inputs given then (what the Plant FMU reports once the master has set them in
        # Initialization Mode)
        diag = diagnostics(sc, x, *held) if k else diagnostics(sc, x, gimbal.accel, wheel.accel, tau_d)
        out.state[k] = x
        out.gamma_ddot_c[k] = cmd.steering.gamma_ddot_c
        out.Omega_dot_c[k] = cmd.steering.Omega_dot_c
        out.tau_r[k] = cmd.tau_r
        out.delta[k] = cmd.steering.delta
        out.P_ref[k] = P_ref
        out.H_N[k] = diag["H_N"]
        out.P_W[k] = diag["P_W"]
        out.tau_d[k] = tau_d
        if k == steps:
            break
        wheel_motors.advance(cmd.steering.Omega_dot_c, Omega, step)
        gimbal_motors.advance(cmd.steering.gamma_ddot_c, gamma_dot, step)
        disturbance.advance(t, step, inputs)
        sensors.advance(true, t, step)
        held = (gimbal.accel, wheel.accel, tau_d)
        x, hint = advance(sc, x, gimbal.accel, wheel.accel, tau_d, step, tolerance, hint)
    return out
