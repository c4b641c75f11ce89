"""The power system (docs/model.md §18): solar array, loads, the bus regulator and a battery.

Sign convention: a storage power is positive when the storage is charged (power taken
from the bus), negative when it returns power to the bus.  Energies in J, powers in W.

* Solar array: ``P_array = eta A S cos_eff (1 - eclipse)`` with ``s_B = L_BN(beta) s_N``
  and ``cos_eff = max(0, n_B . s_B)`` for a body-fixed normal ``n_B``, or, for an array
  that turns about the body axis ``a_B`` to face the sun, ``cos_eff = sqrt(1 - (a_B . s_B)^2)``
  (the best normal perpendicular to ``a_B``).  Shadow: cylindrical (:func:`orbit.in_shadow`, which the
  PowerSystem calls).
* Loads: constant, piecewise linear in time, or a CSV table (:class:`reference.PowerProfile`).
* Bus regulator (:class:`BusRegulator`): the storage is asked for the bus surplus
  ``P_array - P_load`` plus a correction ``k_p E_bus + k_i int E_bus dt`` from the bus
  energy error ``E_bus = int (P_array - P_shed - P_load + P_unserved - P_taken) dt``, where
  ``P_taken`` is what the storage really took; gain errors and drag of the storage's
  motors are thus absorbed instead of building up.  A full storage sheds array power, an
  empty one leaves loads unserved, and both are counted.
* Flywheel state of charge from the wheel speed range:
  ``SOC = (T_W - T_min) / (T_max - T_min)``, ``T = 1/2 sum I_Ws,j Omega^2`` at the limits.
* Battery (:class:`Battery`): stored energy ``E``, ``dE/dt = eta_c P`` when charging and
  ``P / eta_d`` when discharging, held inside ``[SOC_min, SOC_max] x capacity`` (the bus
  power is cut so that the limit is reached exactly at the end of a step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from .errors import ParameterError

SOLAR_CONSTANT = 1361.0
"""Solar irradiance at 1 AU [W/m^2] (docs/model.md §18)."""
ARRAY_MODES = ("body_fixed", "sun_tracking")
"""Solar array orientations, in the order of their FMI codes."""
LOAD_MODES = ("constant", "profile", "table")
"""Load sources, in the order of their FMI codes."""
STORAGE_KINDS = ("flywheels", "external")
"""Where the bus's storage state of charge comes from: the flywheels' kinetic energy, or an
external storage block's own SOC (a :class:`Battery`)."""
TAKEN_SOURCES = ("storage", "electrical")
"""What the regulator counts as taken by the storage: the storage's own power (the wheels'
``P_W`` or a battery's ``P_taken``) or the wheel motors' electrical power ``P_elec``."""
WH = 3600.0
"""One watt-hour in J."""


def sun_in_body(beta, s_N) -> tuple[float, float, float]:
    """The sun direction in B, ``s_B = L_BN(beta) s_N`` with ``L_BN = (b0^2 - bv.bv) 1 + 2 bv bv^T
    - 2 b0 bv~`` (docs/model.md §1; beta N->B, normalised here); plain floats, as a tuple."""
    b0, b1, b2, b3 = (float(x) for x in beta)
    s1, s2, s3 = float(s_N[0]), float(s_N[1]), float(s_N[2])
    q = b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3
    diag = (b0 * b0 - b1 * b1 - b2 * b2 - b3 * b3) / q
    dot = 2.0 * (b1 * s1 + b2 * s2 + b3 * s3) / q
    c1, c2, c3 = b2 * s3 - b3 * s2, b3 * s1 - b1 * s3, b1 * s2 - b2 * s1  # bv x s
    k = 2.0 * b0 / q
    return (diag * s1 + dot * b1 - k * c1, diag * s2 + dot * b2 - k * c2, diag * s3 + dot * b3 - k * c3)


def array_cosine(s_B, axis_B, mode: str) -> float:
    """Effective cosine between the array normal and the sun, >= 0.

    ``body_fixed``: ``max(0, axis_B . s_B)`` (``axis_B`` is the normal); ``sun_tracking``: the
    array turns about ``axis_B`` to face the sun, ``sqrt(1 - (axis_B . s_B)^2)``."""
    along = float(axis_B[0]) * s_B[0] + float(axis_B[1]) * s_B[1] + float(axis_B[2]) * s_B[2]
    if mode == "body_fixed":
        return max(0.0, along)
    if mode == "sun_tracking":
        return math.sqrt(max(0.0, 1.0 - along * along))
    raise ParameterError("array_mode", f"unknown array mode '{mode}'; known: {', '.join(ARRAY_MODES)}")


@dataclass(frozen=True)
class SolarArray:
    """A flat array of ``area`` [m^2] and cell ``efficiency`` [-] under ``flux`` [W/m^2]."""

    area: float
    efficiency: float
    mode: str = "sun_tracking"
    axis: tuple[float, float, float] = (0.0, 1.0, 0.0)  # unit vector in B once checked
    flux: float = SOLAR_CONSTANT

    def __post_init__(self) -> None:
        if not (math.isfinite(self.area) and self.area >= 0.0):
            raise ParameterError("array_area", f"must be a finite area >= 0 m^2; got {self.area:g}")
        if not 0.0 <= self.efficiency <= 1.0:
            raise ParameterError("array_efficiency", f"must be within [0, 1]; got {self.efficiency:g}")
        if not (math.isfinite(self.flux) and self.flux >= 0.0):
            raise ParameterError("solar_flux", f"must be finite and >= 0 W/m^2; got {self.flux:g}")
        if self.mode not in ARRAY_MODES:
            raise ParameterError("array_mode", f"unknown array mode '{self.mode}'; known: {', '.join(ARRAY_MODES)}")
        axis = np.asarray(self.axis, dtype=float)
        norm = float(np.linalg.norm(axis))
        if axis.shape != (3,) or not (math.isfinite(norm) and norm > 0.0):
            raise ParameterError("array_axis[1..3]", "must be a nonzero finite vector in B")
        object.__setattr__(self, "axis", tuple(float(x) for x in axis / norm))

    @property
    def peak(self) -> float:
        """The largest power the array can give [W]: ``eta A S``."""
        return self.efficiency * self.area * self.flux

    def power(self, beta: np.ndarray, s_N: np.ndarray, eclipse: bool) -> float:
        """Array power [W] at attitude ``beta`` (N->B) with the sun along ``s_N`` (unit, N)."""
        if eclipse:
            return 0.0
        return self.peak * array_cosine(sun_in_body(beta, s_N), self.axis, self.mode)


def flywheel_energy(inertia: np.ndarray, speed: np.ndarray | float) -> float:
    """Kinetic energy ``1/2 sum I_Ws,j Omega_j^2`` [J] of the wheels."""
    inertia = np.asarray(inertia, dtype=float)
    speed = np.broadcast_to(np.asarray(speed, dtype=float), inertia.shape)
    return 0.5 * float(np.sum(inertia * speed * speed))


@dataclass(frozen=True)
class FlywheelCharge:
    """State of charge of the flywheels from their speed range [Omega_min, Omega_max] (rad/s)."""

    inertia: np.ndarray
    speed_min: float
    speed_max: float
    energy_min: float = field(init=False)  # [J] at speed_min
    energy_max: float = field(init=False)  # [J] at speed_max

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed_min) and self.speed_min >= 0.0):
            raise ParameterError("Omega_min", f"must be finite and >= 0 rad/s; got {self.speed_min:g}")
        if not (math.isfinite(self.speed_max) and self.speed_max > self.speed_min):
            raise ParameterError("Omega_max", f"must exceed Omega_min ({self.speed_min:g} rad/s); "
                                              f"got {self.speed_max:g}")
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.ndim != 1 or inertia.size == 0 or not np.all(inertia > 0.0) or not np.all(np.isfinite(inertia)):
            raise ParameterError("I_Ws", "every wheel spin inertia must be positive and finite")
        object.__setattr__(self, "inertia", inertia)
        object.__setattr__(self, "energy_min", flywheel_energy(inertia, self.speed_min))
        object.__setattr__(self, "energy_max", flywheel_energy(inertia, self.speed_max))

    def soc(self, T_W: float) -> float:
        """``(T_W - T_min) / (T_max - T_min)`` (not clipped: outside [0, 1] means beyond a limit)."""
        return (float(T_W) - self.energy_min) / (self.energy_max - self.energy_min)


@dataclass
class BusFlows:
    """One communication point of the bus [W, J]."""

    P_ref: float = 0.0  # what the storage is commanded to take
    P_storage: float = 0.0  # the surplus the storage should absorb: P_array - P_shed - P_load + P_unserved
    P_shed: float = 0.0  # array power not used (storage full)
    P_unserved: float = 0.0  # load power not supplied (storage empty)
    E_bus: float = 0.0
    limited: bool = False


class BusRegulator:
    """Commands the storage power from the bus surplus and the bus energy error (docs/model.md §18).

    Timing on a communication grid t_k = t_0 + k h: the surplus of point t_k is held over
    [t_k, t_k+1] (what the storage is commanded then); ``P_taken`` read at t_k+1 is what the
    storage took over that step, so ``E_bus(t_k+1) = E_bus(t_k) + h (net_k - P_taken)``
    (:meth:`point` with the storage's power, exact bookkeeping).  When the taken power is
    known at the start of its step instead (``P_elec``, read with the command), the step
    is booked in :meth:`advance`.
    """

    def __init__(self, k_p: float, k_i: float, E_bus0: float = 0.0):
        for name, value in (("bus_kp", k_p), ("bus_ki", k_i)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ParameterError(name, f"must be finite and >= 0; got {value:g}")
        self.k_p, self.k_i = float(k_p), float(k_i)
        self.E0 = float(E_bus0)
        self.reset()

    def reset(self) -> None:
        self.E_known = self.E0  # bus energy [J] up to the last booked power
        self.integral = 0.0  # int E_bus dt [J s]
        self.net_held = 0.0  # net bus power [W] held over the step that ends at the next point
        self.step = 0.0  # length of that step [s] (0 before the first)
        self.flows = BusFlows(E_bus=self.E0)

    def point(self, P_array: float, P_load: float, P_taken: float | None, soc: float) -> BusFlows:
        """The flows at the current point.  ``P_taken``: the storage's power over the step that
        ended here (None when it is booked in :meth:`advance`); ``soc``: usable state of charge
        (>= 1 full: no charging; <= 0 empty: no discharging)."""
        E_bus = self.E_known + (self.step * (self.net_held - P_taken) if P_taken is not None else 0.0)
        surplus = P_array - P_load
        demand = surplus + self.k_p * E_bus + self.k_i * self.integral
        f = BusFlows(E_bus=E_bus)
        if demand > 0.0 and soc >= 1.0:  # full: the array power not taken is shed
            f.P_shed, f.limited = min(P_array, demand), True
        elif demand < 0.0 and soc <= 0.0:  # empty: loads that cannot be served are dropped
            f.P_unserved, f.limited = min(P_load, -demand), True
        else:
            f.P_ref = demand
        f.P_storage = surplus - f.P_shed + f.P_unserved
        self.flows = f
        return f

    def advance(self, h: float, P_taken_now: float | None = None) -> None:
        """Book the step [t, t + h] that starts at the current point."""
        f = self.flows
        if not f.limited:  # no wind-up while the storage cannot follow
            self.integral += f.E_bus * h
        if P_taken_now is None:
            self.E_known = f.E_bus
        else:
            self.E_known = f.E_bus + h * (f.P_storage - P_taken_now)
        self.net_held = f.P_storage
        self.step = h if P_taken_now is None else 0.0


BATTERY_SPECIFIC_ENERGY = 150.0
"""Default specific energy of a Li-ion battery assembly [Wh/kg] (cells ~250 Wh/kg; the
pack with its structure, harness and electronics ~150 Wh/kg)."""


@dataclass
class Battery:
    """An energy store with charge and discharge efficiencies and SOC limits (docs/model.md §18).

    ``capacity`` [J]; ``soc_*`` as fractions of it.  :meth:`take` returns the bus power the
    battery takes over a step for a command, after its limits."""

    capacity: float
    eta_charge: float = 0.95
    eta_discharge: float = 0.95
    soc_min: float = 0.7
    soc_max: float = 1.0
    soc_init: float = 0.9
    specific_energy: float = BATTERY_SPECIFIC_ENERGY  # Wh/kg
    energy: float = field(init=False, default=0.0)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.capacity) and self.capacity > 0.0):
            raise ParameterError("capacity", f"must be positive and finite; got {self.capacity / WH:g} Wh")
        for name in ("eta_charge", "eta_discharge"):
            value = getattr(self, name)
            if not 0.0 < value <= 1.0:
                raise ParameterError(name, f"must be within (0, 1]; got {value:g}")
        if not 0.0 <= self.soc_min < self.soc_max <= 1.0:
            raise ParameterError("SOC_min", f"needs 0 <= SOC_min < SOC_max <= 1; got {self.soc_min:g}, "
                                            f"{self.soc_max:g}")
        if not self.soc_min <= self.soc_init <= self.soc_max:
            raise ParameterError("SOC_init", f"must be within [SOC_min, SOC_max] = [{self.soc_min:g}, "
                                             f"{self.soc_max:g}]; got {self.soc_init:g}")
        if not (math.isfinite(self.specific_energy) and self.specific_energy > 0.0):
            raise ParameterError("specific_energy", f"must be positive; got {self.specific_energy:g} Wh/kg")
        self.reset()

    def reset(self) -> None:
        self.energy = self.soc_init * self.capacity

    @property
    def mass(self) -> float:
        """Battery mass [kg]: capacity / specific energy."""
        return self.capacity / WH / self.specific_energy

    @property
    def soc(self) -> float:
        return self.energy / self.capacity

    @property
    def usable(self) -> float:
        """State of charge within the limits: 0 at SOC_min, 1 at SOC_max."""
        return (self.soc - self.soc_min) / (self.soc_max - self.soc_min)

    def take(self, command: float, h: float) -> float:
        """Bus power [W] taken over [t, t + h] for ``command`` (W, > 0 charging); advances E."""
        if not math.isfinite(command):
            raise ValueError(f"the storage power command is not finite ({command})")
        if command >= 0.0:
            room = max(0.0, self.soc_max * self.capacity - self.energy)
            power = min(command, room / (h * self.eta_charge)) if h > 0.0 else 0.0
            self.energy = min(self.energy + h * self.eta_charge * power, self.soc_max * self.capacity)
        else:
            left = max(0.0, self.energy - self.soc_min * self.capacity)
            power = max(command, -left * self.eta_discharge / h) if h > 0.0 else 0.0
            self.energy = max(self.energy + h * power / self.eta_discharge, self.soc_min * self.capacity)
        return power


def battery_default(name: str) -> float:
    """A :class:`Battery` field's default (the Battery FMU's start values and the summary's
    equivalent battery use them)."""
    return next(f.default for f in fields(Battery) if f.name == name)
