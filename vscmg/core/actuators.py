"""Wheel and gimbal motor models (docs/model.md §9): commanded -> delivered acceleration.

The plant holds the delivered acceleration a over the step [t, t + h], so a model
returns the acceleration it achieves *on average over that step* given the axis
speed the plant reports at t.  Models (``WHEEL_MOTORS`` / ``GIMBAL_MOTORS``):

* ``ideal``: a = command; ``gain``: a = g x command (thesis §6.5 "uniform gain");
* ``dc_motor`` (wheels) and ``geared_dc_motor`` (gimbals): armature
  ``L di/dt = V - R i - k_e w_m`` with ``V = sat(R i_c + k_e w_m, +-V_max)``, the
  commanded current ``i_c = I_eff a_c / g`` limited to ``+-i_max`` and the
  motor speed ``w_m = N x axis speed``; the gear gives ``g = N eta k_t`` per ampere.  The
  armature is linear, so it is integrated exactly over the step (any L/R works at any h):
  ``i(s) = i_ss + (i_0 - i_ss) exp(-s R/L)``, ``i_ss = (V - k_e w_m)/R``, and
  ``a = (g i_mean - tau_f) / I_eff`` with ``I_eff = I_axis + N^2 J_m``
  (the rotor inertia reflected through the gear) and friction
  ``tau_f = c sat(w / w_eps) + b w`` (Coulomb c, viscous b, w_eps = 1e-3 rad/s).
  ``P_elec = V i_mean`` per unit.  Wheels: N = 1, eta = 1, J_m = 0.

Limits apply to every model: |I_axis a| <= tau_max, and the speed limits hold at
every instant of the step: a is cut so that speed + a s stays inside
[speed_min, speed_max] for 0 <= s <= h (a speed already outside may only move back).

In a torque-input system (docs/model.md §16) a servo (``drives.Servo``) asks the motor for an axis
torque instead: ``deliver_torque`` returns what the motor gives over the step (ideal: the
demand; gain: g x demand; DC: the same armature driven by i_c = demand / g, less friction and
the torque that accelerates the reflected rotor), and which units were at a limit (current,
voltage or torque) with the shortfall.  The DC models hold tau_max on their current (the current
the torque limit allows is a current limit beside i_max): the current, the voltage and P_elec
are those of the torque delivered.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError
from .registry import ModelRegistry, ParameterInfo, positive

WHEEL_MOTORS = ModelRegistry("wheel motor")
GIMBAL_MOTORS = ModelRegistry("gimbal motor")

FRICTION_SPEED = 1e-3
"""Speed [rad/s] below which Coulomb friction ramps linearly to zero (no stick-slip chatter)."""


@dataclass(frozen=True)
class MotorLimits:
    """Optional limits of a motor set (inf = none): torque [N m] and axis speed [rad/s]."""

    torque_max: float = math.inf
    speed_min: float = -math.inf
    speed_max: float = math.inf

    def __post_init__(self) -> None:
        if not self.torque_max > 0.0:
            raise ParameterError("torque_max", f"must be positive (inf for no limit); got {self.torque_max:g}")
        if not self.speed_min < self.speed_max:
            raise ParameterError("speed_min", "must be below speed_max")

    @property
    def uses_speed(self) -> bool:
        return math.isfinite(self.speed_min) or math.isfinite(self.speed_max)

    def acceleration_range(self, speed: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Bounds on a held acceleration that keep the speed inside the limits over [0, h]."""
        low = np.minimum(0.0, (self.speed_min - speed) / h)
        high = np.maximum(0.0, (self.speed_max - speed) / h)
        return low, high


@dataclass
class MotorOutput:
    """What a motor set delivers over one step (arrays per unit)."""

    accel: np.ndarray  # delivered acceleration [rad/s^2], held over the step
    torque: np.ndarray  # axis inertia x delivered acceleration [N m]
    current: np.ndarray  # mean armature current [A] (0 for ideal/gain)
    voltage: np.ndarray  # armature voltage [V] (0 for ideal/gain)
    power: float  # electrical power drawn by the set [W] (ideal/gain: the shaft power)


@dataclass
class TorqueOutput:
    """What a motor set delivers over one step in a torque-input system (arrays per unit)."""

    torque: np.ndarray  # delivered axis torque [N m], held over the step
    current: np.ndarray  # mean armature current [A] (0 for ideal/gain)
    voltage: np.ndarray  # armature voltage [V] (0 for ideal/gain)
    power: float  # electrical power drawn by the set [W] (ideal/gain: the shaft power)
    saturated: np.ndarray  # 1.0 where a current, voltage or torque limit cut the demand, else 0.0
    shortfall: np.ndarray  # |demand - delivered| [N m] where saturated, else 0


class Motor:
    """One motor set of n units.  Subclasses implement :meth:`_accelerate` and may keep state."""

    NAME = ""
    PARAMETERS: dict[str, ParameterInfo] = {}
    STATEFUL = True
    """False for a model without state: ``advance`` then has nothing to do."""

    def __init__(self, inertia, limits: MotorLimits | None = None, params: Mapping[str, float] | None = None):
        inertia = np.asarray(inertia, dtype=float)
        if np.any(~(inertia > 0.0)) or not np.all(np.isfinite(inertia)):
            raise ParameterError("inertia", "axis inertias must be positive and finite")
        self.inertia = inertia
        self.limits = limits or MotorLimits()
        self._limits_torque = math.isfinite(self.limits.torque_max)
        self._limits_speed = self.limits.uses_speed
        self._zero = np.zeros(len(inertia))
        self._zero.flags.writeable = False
        params = dict(params or {})
        self.params = {key: float(params.get(key, info.default)) for key, info in self.PARAMETERS.items()}
        self.check()

    @property
    def limited(self) -> bool:
        """Whether a torque or speed limit applies."""
        return self._limits_torque or self._limits_speed

    def check(self) -> None:
        """Validate ``self.params`` (ParameterError naming the parameter)."""

    def reset(self) -> None:
        """Forget the state (start of a run)."""

    def deliver(self, command: np.ndarray, speed: np.ndarray, h: float) -> MotorOutput:
        """Delivered acceleration over [t, t + h] for the command and axis speed at t."""
        command = np.asarray(command, dtype=float)
        speed = np.asarray(speed, dtype=float)
        command = self._limit(command, speed, h)
        accel, current, voltage = self._accelerate(command, speed, h, advance=False)
        accel = self._limit(accel, speed, h)  # a model may overshoot its command: the limits still hold
        return self._output(accel, speed, current, voltage)

    def deliver_into(self, command: np.ndarray, speed: np.ndarray, h: float, out: np.ndarray) -> None:
        """``deliver`` written into ``out`` = [accel(n), torque(n), current(n), voltage(n), power]."""
        o = self.deliver(command, speed, h)
        out[:] = np.concatenate([o.accel, o.torque, o.current, o.voltage, (o.power,)])

    def advance(self, command: np.ndarray, speed: np.ndarray, h: float) -> None:
        """Move the model's state over the step [t, t + h] (the same inputs as ``deliver``)."""
        if not self.STATEFUL:
            return
        command = self._limit(np.asarray(command, dtype=float), np.asarray(speed, dtype=float), h)
        self._accelerate(command, np.asarray(speed, dtype=float), h, advance=True)

    def _accelerate(self, command, speed, h, advance):
        raise NotImplementedError

    def deliver_torque(self, demand: np.ndarray, speed: np.ndarray, h: float, accel: np.ndarray) -> TorqueOutput:
        """Axis torque over [t, t + h] for the demanded axis torque [N m], the axis speed at t and
        the acceleration [rad/s^2] the servo intends (for a geared motor's rotor)."""
        demand = np.asarray(demand, dtype=float)
        limited = self._limit_torque(demand)
        torque, current, voltage, cut = self._drive(limited, np.asarray(speed, float), h, np.asarray(accel, float),
                                                    advance=False)
        if not self.ELECTRICAL:  # an armature holds tau_max on its current (DcMotor._drive): P_elec is its own
            torque = self._limit_torque(torque)
        saturated = (cut | (limited != demand)).astype(float)
        shortfall = saturated * np.abs(demand - torque)
        power = float(voltage @ current) if self.ELECTRICAL else float(torque @ speed)
        return TorqueOutput(torque, current, voltage, power, saturated, shortfall)

    def advance_torque(self, demand: np.ndarray, speed: np.ndarray, h: float, accel: np.ndarray) -> None:
        """Move the state over the step for ``deliver_torque``'s inputs."""
        if self.STATEFUL:
            self._drive(self._limit_torque(np.asarray(demand, float)), np.asarray(speed, float), h,
                        np.asarray(accel, float), advance=True)

    ELECTRICAL = False
    """True where the model has an armature (P_elec = sum V i)."""

    def torque_range(self, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lowest, highest) axis torque [N m] the motor can give at the axis speed [rad/s] once its
        armature has settled: +-tau_max (inf without one); the DC models add their current and
        voltage limits and friction."""
        limit = np.full(len(self.inertia), self.limits.torque_max)
        return -limit, limit.copy()

    def friction(self, speed: np.ndarray) -> np.ndarray:
        """Friction torque [N m] at the axis (none in the ideal and gain models)."""
        return np.zeros_like(np.asarray(speed, float))

    def _limit_torque(self, torque: np.ndarray) -> np.ndarray:
        if self._limits_torque:
            return np.clip(torque, -self.limits.torque_max, self.limits.torque_max)
        return torque

    def _drive(self, demand, speed, h, accel, advance):
        """(torque, current, voltage, limited) for a demand already inside tau_max."""
        return demand, self._zero, self._zero, np.zeros(len(demand), bool)

    def _limit(self, accel: np.ndarray, speed: np.ndarray, h: float) -> np.ndarray:
        lim = self.limits
        if self._limits_torque:
            torque = np.abs(self.inertia * accel)
            accel = accel * np.minimum(1.0, lim.torque_max / np.maximum(torque, 1e-300))
        if self._limits_speed:
            low, high = lim.acceleration_range(speed, h)
            accel = np.clip(accel, low, high)
        return accel

    def _output(self, accel, speed, current, voltage) -> MotorOutput:
        torque = self.inertia * accel
        return MotorOutput(accel, torque, current, voltage, float(torque @ speed))


@WHEEL_MOTORS.register
@GIMBAL_MOTORS.register
class IdealMotor(Motor):
    """Delivered = command (thesis "identity gain")."""

    NAME = "ideal"
    CODE = 1
    STATEFUL = False

    def _accelerate(self, command, speed, h, advance):
        return command, self._zero, self._zero

    def deliver_into(self, command: np.ndarray, speed: np.ndarray, h: float, out: np.ndarray) -> None:
        if self._limits_torque or self._limits_speed:
            super().deliver_into(command, speed, h, out)
            return
        views = self._views if self._views is not None and self._views[0] is out else self._bind(out)
        _, accel, torque, electrical, n = views  # no limit to apply: delivered = command
        accel[:] = command
        np.multiply(self.inertia, command, out=torque)
        electrical[:] = 0.0
        out[n] = torque @ speed

    _views = None

    def _bind(self, out: np.ndarray):
        """Views of ``out`` (accel, torque, current and voltage) kept for the next call on it."""
        n = len(self.inertia)
        self._views = (out, out[:n], out[n:2 * n], out[2 * n:4 * n], 4 * n)
        return self._views


@WHEEL_MOTORS.register
@GIMBAL_MOTORS.register
class GainMotor(IdealMotor):
    """Delivered = gain x command (thesis §6.5, e.g. 0.9)."""

    NAME = "gain"
    CODE = 2
    PARAMETERS = {"gain": ParameterInfo(1.0, "1", "Acceleration gain of the 'gain' model (thesis §6.5: 0.9)")}

    def check(self) -> None:
        if not math.isfinite(self.params["gain"]):
            raise ParameterError("gain", "must be finite")

    def _accelerate(self, command, speed, h, advance):
        return self.params["gain"] * command, self._zero, self._zero

    def _drive(self, demand, speed, h, accel, advance):
        return self.params["gain"] * demand, self._zero, self._zero, np.zeros(len(demand), bool)

    deliver_into = Motor.deliver_into  # not the ideal model's shortcut


# Defaults: an ISS-class flywheel energy-storage motor/generator (NASA G2 flywheel class: 60 000 rpm,
# permanent-magnet machine on a 120-160 V bus) for the wheels, and a small brushed DC motor with a
# 100:1 harmonic drive for the gimbals; see docs/models.md for the figures and their sources.
def _dc_parameters(axis: str, k: float, R: float, L: float, V_max: float, i_max: float, coulomb: float,
                   viscous: float) -> dict[str, ParameterInfo]:
    """The armature, drive and friction parameters of a DC motor (defaults as given)."""
    return {
        "k_t": ParameterInfo(k, "N.m/A", "Motor torque constant k_t [N m/A]"),
        "k_e": ParameterInfo(k, "V.s/rad", "Motor back-EMF constant k_e [V s/rad]"),
        "R": ParameterInfo(R, "Ohm", "Armature resistance R [Ohm]"),
        "L": ParameterInfo(L, "H", f"Armature inductance L [H] (L/R = {L / R * 1e3:g} ms)"),
        "V_max": ParameterInfo(V_max, "V", "Supply voltage limit: |V| <= V_max [V]"),
        "i_max": ParameterInfo(i_max, "A", "Current limit of the drive: |i_c| <= i_max [A]"),
        "friction_coulomb": ParameterInfo(coulomb, "N.m", f"Coulomb friction torque at the {axis} [N m]"),
        "friction_viscous": ParameterInfo(viscous, "N.m.s/rad", f"Viscous friction coefficient at the {axis} "
                                          "[N m s/rad]"),
        "armature_start": ParameterInfo(0.0, "1", "Armature current at the start: 0 = at rest (0 A), 1 = already "
                                        "carrying the steady current of the first step's request (a drive that "
                                        "was running)"),
    }


DC_PARAMETERS = _dc_parameters("wheel axis", k=0.02, R=0.1, L=1e-4, V_max=160.0, i_max=30.0, coulomb=1e-3,
                               viscous=1e-7)
GEARED_DC_PARAMETERS = {
    **_dc_parameters("gimbal axis", k=0.05, R=2.0, L=2e-3, V_max=28.0, i_max=3.0, coulomb=1e-4, viscous=1e-3),
    "gear_ratio": ParameterInfo(100.0, "1", "Gear ratio N = motor speed / gimbal rate"),
    "gear_efficiency": ParameterInfo(0.9, "1", "Gear efficiency eta in (0, 1]"),
    "J_m": ParameterInfo(1e-5, "kg.m2", "Motor rotor inertia J_m [kg m^2] (reflected: N^2 J_m)"),
}


@WHEEL_MOTORS.register
class DcMotor(Motor):
    """DC motor with its armature circuit, voltage and current limits and friction (docs/model.md §9)."""

    NAME = "dc_motor"
    CODE = 3
    PARAMETERS = DC_PARAMETERS
    geared = False
    ELECTRICAL = True

    def check(self) -> None:
        p = self.params
        for name in ("k_t", "k_e", "R", "L", "V_max", "i_max"):
            positive(name, p[name])
        for name in ("friction_coulomb", "friction_viscous"):
            positive(name, p[name], allow_zero=True)
        if p["armature_start"] not in (0.0, 1.0):
            raise ParameterError("armature_start", f"must be 0 (at rest) or 1 (steady); got {p['armature_start']:g}")
        self.ratio = positive("gear_ratio", p["gear_ratio"]) if self.geared else 1.0
        self.efficiency = p["gear_efficiency"] if self.geared else 1.0
        if not 0.0 < self.efficiency <= 1.0:
            raise ParameterError("gear_efficiency", f"must be in (0, 1]; got {self.efficiency:g}")
        rotor = positive("J_m", p["J_m"], allow_zero=True) if self.geared else 0.0
        self.effective_inertia = self.inertia + self.ratio ** 2 * rotor
        self.reset()

    def reset(self) -> None:
        self.current = np.zeros_like(self.inertia)
        self._steady_start = self.params["armature_start"] == 1.0  # until the first step is taken

    def friction(self, speed: np.ndarray) -> np.ndarray:
        """Friction torque [N m] at the axis for the axis speed [rad/s]."""
        p = self.params
        return p["friction_coulomb"] * np.clip(speed / FRICTION_SPEED, -1.0, 1.0) + p["friction_viscous"] * speed

    def axis_gain(self, current, speed) -> np.ndarray:
        """Axis torque per ampere [N m/A]: N eta k_t, in either power direction (docs/model.md §9;
        a back-driven gear would give N k_t / eta, which the servo drives do not yet model)."""
        return np.full(np.shape(current), self.ratio * self.efficiency * self.params["k_t"])

    def torque_range(self, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = self.params
        speed = np.asarray(speed, float)
        back_emf = p["k_e"] * self.ratio * speed
        high = np.minimum(p["i_max"], (p["V_max"] - back_emf) / p["R"])  # V = R i + k_e w_m <= V_max
        low = np.maximum(-p["i_max"], (-p["V_max"] - back_emf) / p["R"])
        friction = self.friction(speed)
        low_t, high_t = super().torque_range(speed)
        return (np.maximum(self.axis_gain(low, speed) * low - friction, low_t),
                np.minimum(self.axis_gain(high, speed) * high - friction, high_t))

    def _armature(self, i_request, speed, h, advance, bounds=None):
        """(mean current, voltage, limited) over the step for the requested current, held in
        +-i_max and in ``bounds`` (low, high) where given (the current of the torque limit); with
        ``advance`` the armature current moves to the step's end instead (returns None)."""
        p = self.params
        i_c = np.clip(i_request, -p["i_max"], p["i_max"])
        if bounds is not None:
            i_c = np.clip(i_c, bounds[0], bounds[1])
        w_m = self.ratio * speed
        wanted = p["R"] * i_c + p["k_e"] * w_m
        voltage = np.clip(wanted, -p["V_max"], p["V_max"])
        i_ss = (voltage - p["k_e"] * w_m) / p["R"]
        x = h * p["R"] / p["L"]  # steps in armature time constants
        i0 = i_ss if self._steady_start else self.current
        if advance:
            self.current = i_ss + (i0 - i_ss) * math.exp(-x)
            self._steady_start = False
            return None
        mean_factor = -math.expm1(-x) / x if x > 0.0 else 1.0  # (1 - e^-x)/x
        return i_ss + (i0 - i_ss) * mean_factor, voltage, (i_c != i_request) | (voltage != wanted)

    def _accelerate(self, command, speed, h, advance):
        wanted = self.effective_inertia * command  # axis torque; the current has its sign
        armature = self._armature(wanted / self.axis_gain(wanted, speed), speed, h, advance)
        if advance:
            return None
        i_mean, voltage, _ = armature
        accel = (self.axis_gain(i_mean, speed) * i_mean - self.friction(speed)) / self.effective_inertia
        return accel, i_mean, voltage

    def _drive(self, demand, speed, h, accel, advance):
        rotor = (self.effective_inertia - self.inertia) * accel  # torque spent on the reflected rotor
        wanted = demand + rotor
        bounds = None
        if self._limits_torque:  # the currents of the axis torques -+tau_max: tau_max held on the current
            tmax, friction = self.limits.torque_max, self.friction(speed)
            low, high = friction + rotor - tmax, friction + rotor + tmax
            bounds = (low / self.axis_gain(low, speed), high / self.axis_gain(high, speed))
        armature = self._armature(wanted / self.axis_gain(wanted, speed), speed, h, advance, bounds)
        if advance:
            return None
        i_mean, voltage, limited = armature
        return self.axis_gain(i_mean, speed) * i_mean - self.friction(speed) - rotor, i_mean, voltage, limited

    def deliver(self, command, speed, h) -> MotorOutput:
        out = super().deliver(command, speed, h)
        out.power = float(out.voltage @ out.current)
        return out


@GIMBAL_MOTORS.register
class GearedDcMotor(DcMotor):
    """DC motor driving the gimbal through a gear of ratio N and efficiency eta (docs/model.md §9)."""

    NAME = "geared_dc_motor"
    CODE = 3
    PARAMETERS = GEARED_DC_PARAMETERS
    geared = True
