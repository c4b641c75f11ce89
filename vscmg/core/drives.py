"""Motor drives of the torque-input system (docs/model.md §16): a servo turns an acceleration command
into an axis torque for a motor model (``actuators``), which then gives what it can.

Per unit, with I the axis inertia (J_g or I_Ws), a_c the commanded acceleration, w the axis
speed the plant reports at t and L the load torque the plant reports at t (``u_g_load`` /
``u_s_load``: what holds the axis at zero acceleration, the gyroscopic reaction included):

    a    = a_c + K (w_ref - w)               the acceleration the servo intends [rad/s^2]
    tau* = I a + L (+ friction estimate)     the torque it demands [N m] (computed torque)

``w_ref`` is the desired rate the controller gives (the gimbals: ``gamma_dot_d``), or a
reference integrated from the commands, ``w_ref(t + h) = w_ref(t) + h a_c`` (the wheels),
re-anchored to the measured speed after a step at a limit (no wind-up).  ``a`` is cut to
the motor set's speed limits like an acceleration command.  The loop is the plant's own
axis under a held torque, so ``w_ref - w`` shrinks by (1 - K h) a step: stable for
0 <= K h < 2, dead-beat at K h = 1; K = 0 is pure computed torque, which on the torque-input
plant reproduces the acceleration-input plant to within the torque's variation over a step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .actuators import IdealMotor, Motor, TorqueOutput
from .errors import ParameterError

DRIVE_MODES = ("acceleration", "servo")
"""Motor FMU modes: ``acceleration`` (delivered accelerations for the Plant; docs/model.md §9) or
``servo`` (torques for the TorquePlant; docs/model.md §16).  Choice codes 1, 2: never reordered."""


@dataclass(frozen=True)
class ServoGains:
    """Rate-loop gain K [1/s] and whether the demand adds the motor's own friction model."""

    rate_gain: float = 0.0
    friction_compensation: bool = False

    def check(self, h: float | None = None) -> None:
        if not (math.isfinite(self.rate_gain) and self.rate_gain >= 0.0):
            raise ParameterError("rate_gain", f"must be finite and not negative; got {self.rate_gain:g}")
        if h is not None and self.rate_gain * h >= 2.0:
            raise ParameterError("rate_gain", f"K h = {self.rate_gain * h:g} >= 2: the rate loop is unstable at the "
                                 f"step h = {h:g} s (K < {2.0 / h:g} 1/s)")


@dataclass
class DriveStep:
    """A servo's step: the motor's output, the intended acceleration and the demanded torque."""

    motor: TorqueOutput
    accel: np.ndarray  # intended acceleration a [rad/s^2]
    demand: np.ndarray  # demanded axis torque tau* [N m]
    expected: np.ndarray  # (delivered torque - load) / I: the acceleration at the load held [rad/s^2]


class Servo:
    """The computed-torque rate servo of one motor set (n units) on a motor model."""

    def __init__(self, motor: Motor, gains: ServoGains):
        gains.check()
        self.motor, self.gains = motor, gains
        self.reference: np.ndarray | None = None  # integrated rate reference (None: take the speed)
        self._reanchor: np.ndarray | None = None  # units whose reference restarts from their speed
        # an ideal motor without limits gives the demand as it is: no motor model to run
        self._exact = type(motor) is IdealMotor and not motor.limited
        self._zero = np.zeros(len(motor.inertia))

    def reset(self) -> None:
        self.motor.reset()
        self.reference = self._reanchor = None

    def step(self, command, speed, load, h: float, rate_reference=None) -> DriveStep:
        """The drive's output over [t, t + h] (``rate_reference``: the desired rate, or None to
        use the reference integrated from the commands)."""
        command, speed, load = (np.asarray(v, float) for v in (command, speed, load))
        motor, K = self.motor, self.gains.rate_gain
        if K == 0.0:
            accel = command
        else:
            reference = self._reference(speed) if rate_reference is None else np.asarray(rate_reference, float)
            accel = command + K * (reference - speed)
        if self._exact:
            demand = motor.inertia * accel + load
            zero = self._zero
            return DriveStep(TorqueOutput(demand, zero, zero, float(demand @ speed), zero, zero), accel, demand, accel)
        if motor.limits.uses_speed:
            low, high = motor.limits.acceleration_range(speed, h)
            accel = np.clip(accel, low, high)
        demand = motor.inertia * accel + load
        if self.gains.friction_compensation:
            demand = demand + motor.friction(speed)
        out = motor.deliver_torque(demand, speed, h, accel)
        return DriveStep(out, accel, demand, (out.torque - load) / motor.inertia)

    def advance(self, command, speed, load, h: float, rate_reference=None, step: DriveStep | None = None) -> None:
        """Move the motor's state and the integrated reference over the step (``step``'s inputs;
        ``step``: what ``step`` returned for them, if at hand)."""
        s = step if step is not None else self.step(command, speed, load, h, rate_reference)
        if not self._exact:
            self.motor.advance_torque(s.demand, np.asarray(speed, float), h, s.accel)
        if rate_reference is None and self.gains.rate_gain != 0.0:
            self.reference = self._reference(np.asarray(speed, float)) + h * np.asarray(command, float)
            at_limit = s.motor.saturated > 0.0
            self._reanchor = at_limit if at_limit.any() else None

    def _reference(self, speed: np.ndarray) -> np.ndarray:
        if self.reference is None:
            return speed
        if self._reanchor is None:
            return self.reference
        return np.where(self._reanchor, speed, self.reference)
