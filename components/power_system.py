"""PowerSystem FMU: solar array, loads and the bus regulator that commands the storage (docs/model.md §18).

The array power follows the attitude ``beta``, the orbit position ``r_N`` and the sun
``s_N`` (cylindrical shadow); the loads follow time.  The regulator sends the storage the
bus surplus ``P_array - P_load`` plus a correction from the bus energy error ``E_bus``
(vscmg/core/power.py), so that what the storage really took (``P_W`` of the Plant or of
a Battery, or the wheel motors' ``P_elec``) closes the loop.  Feedthrough: the outputs at
t follow beta, r_N, s_N, the storage energy/SOC and P_W at t; after ``do_step(t, h)`` the
time is t + h.
"""

import math

import numpy as np

from ..core.errors import ParameterError
from ..core.orbit import EARTH_RADIUS, in_shadow
from ..core.power import (
    ARRAY_MODES,
    LOAD_MODES,
    SOLAR_CONSTANT,
    STORAGE_KINDS,
    TAKEN_SOURCES,
    BusRegulator,
    FlywheelCharge,
    SolarArray,
)
from ..core.reference import PowerProfile
from ..core.scenarios import RPM
from ..fmu import BODY_AXES, QUATERNION, WorkbenchSlave, check_finite, labels, resolve_file, unit_labels

LOAD_POINTS = 6
"""Breakpoints of the piecewise-linear load profile."""
DEFAULT_ROTOR_MASS = 31.0
"""Mass [kg] of one flywheel rotor of the Table 5.1 wheels: a thin carbon-fibre rim of radius
0.15 m has I = m r^2 = 0.70 kg m^2 with m = 31 kg (tip speed 1020 m/s at 65 000 rpm)."""


class PowerSystem(WorkbenchSlave):
    MODEL = "PowerSystem"
    description = "Solar array, eclipse, loads and the bus regulator that commands the storage power P_ref and " \
                  "closes the loop on the power the storage took"

    def declare(self, io):
        n = self.n
        axes, quat, units = labels(BODY_AXES), labels(QUATERNION), unit_labels(n)
        points = labels(range(1, LOAD_POINTS + 1))
        io.real("array_area", "parameter", [""], "m2", "Solar array area [m^2]", start=4.4)
        io.real("array_efficiency", "parameter", [""], "1", "Solar array efficiency (cells, packing and "
                "regulation), 0..1", start=0.28)
        io.real("solar_flux", "parameter", [""], "W/m2", "Solar irradiance [W/m^2]", start=SOLAR_CONSTANT)
        io.choice("array_mode", "Array orientation: body_fixed (normal array_axis) or sun_tracking (turns about "
                  "array_axis to face the sun)", ARRAY_MODES, start="sun_tracking")
        io.real("array_axis", "parameter", axes, "1", "Array normal (body_fixed) or rotation axis (sun_tracking), "
                "B component {i}", start=np.array([0.0, 1.0, 0.0]))
        io.real("earth_radius", "parameter", [""], "m", "Earth radius for the cylindrical shadow [m]",
                start=EARTH_RADIUS)
        io.choice("load_mode", "Loads: constant (load_power), profile (load_time/load_level, piecewise linear) or "
                  "table (the CSV load_table)", LOAD_MODES, start="constant")
        io.real("load_power", "parameter", [""], "W", "Constant load [W]", start=680.0)
        io.real("load_time", "parameter", points, "s", "Load profile breakpoint {i}: time [s]",
                start=np.arange(LOAD_POINTS) * 1000.0)
        io.real("load_level", "parameter", points, "W", "Load profile breakpoint {i}: power [W]", start=680.0)
        io.string("load_table", "parameter", "CSV file (time [s], load power [W]) for load_mode 'table'; relative "
                  "paths: working directory, then the FMU resources", start="")
        io.choice("storage", "State of charge from: flywheels (T_W between the Omega_min and Omega_max energies) "
                  "or external (the input SOC_storage, e.g. Battery.SOC_usable)", STORAGE_KINDS, start="flywheels",
                  reads={"flywheels": ("T_W",), "external": ("SOC_storage",)})
        io.real("Omega_min", "parameter", [""], "rad/s", "Lowest usable wheel speed [rad/s] (SOC = 0)",
                start=20000.0 * RPM, display_unit="rpm")
        io.real("Omega_max", "parameter", [""], "rad/s", "Highest usable wheel speed [rad/s] (SOC = 1)",
                start=70000.0 * RPM, display_unit="rpm")
        io.real("I_Ws", "parameter", units, "kg.m2", "Unit {i} wheel spin-axis inertia [kg m^2] (flywheel SOC)",
                start=0.70)
        io.real("rotor_mass", "parameter", units, "kg", "Unit {i} flywheel rotor mass [kg] (storage-mass "
                "comparison)", start=DEFAULT_ROTOR_MASS)
        io.choice("taken_from", "What the storage took: storage (its own power P_W, exact energy bookkeeping) or "
                  "electrical (the wheel motors' P_elec, read with the command)", TAKEN_SOURCES, start="storage",
                  reads={"storage": ("P_W",), "electrical": ("P_elec",)})
        io.real("bus_kp", "parameter", [""], "1/s", "Regulator gain on the bus energy error [1/s]", start=0.1)
        io.real("bus_ki", "parameter", [""], "1/s2", "Regulator gain on the integral of the bus energy error "
                "[1/s^2]", start=0.0025)
        io.real("beta", "input", quat, "1", "Attitude quaternion N->B, element {i}",
                start=np.array([1.0, 0.0, 0.0, 0.0]))
        io.real("r_N", "input", axes, "m", "Spacecraft position, N component {i} [m]", display_unit="km",
                start=np.array([EARTH_RADIUS + 7e5, 0.0, 0.0]))
        io.real("s_N", "input", axes, "1", "Unit sun vector, N component {i}", start=np.array([1.0, 0.0, 0.0]))
        io.real("T_W", "input", [""], "J", "Wheel kinetic energy [J] (storage 'flywheels')", display_unit="MJ")
        io.real("P_W", "input", [""], "W", "Power the storage took over the step that ended now [W] (Plant.P_W or "
                "Battery.P_taken; taken_from 'storage')")
        io.real("P_elec", "input", [""], "W", "Electrical power of the wheel motors for the coming step [W] "
                "(WheelMotors.P_elec; taken_from 'electrical')")
        io.real("SOC_storage", "input", [""], "1", "Usable state of charge of an external storage, 0..1 (storage "
                "'external')")
        geometry = ("beta", "r_N", "s_N")
        flows = (*geometry, "T_W", "P_W", "SOC_storage")
        self.outputs = {}
        for name, unit, text, deps in (
            ("P_ref", "W", "Storage power command [W], > 0 charging: to Controller.P_ref or Battery.P_ref", flows),
            ("P_array", "W", "Solar array power [W] (0 in eclipse, at most efficiency x area x flux)", geometry),
            ("P_load", "W", "Load power [W]", ()),
            ("P_storage", "W", "Bus surplus the storage is to absorb [W]: P_array - P_shed - P_load + P_unserved",
             flows),
            ("P_shed", "W", "Array power shed because the storage is full [W]", flows),
            ("P_unserved", "W", "Load power not served because the storage is empty [W]", flows),
            ("SOC", "1", "Usable state of charge of the storage, 0..1", ("T_W", "SOC_storage")),
            ("E_bus", "J", "Bus energy error int (P_array - P_shed - P_load + P_unserved - P_taken) dt [J]",
             ("P_W",)),
            ("eclipse", "1", "1 inside the cylindrical Earth shadow, else 0", ("r_N", "s_N")),
            ("flywheel_mass", "kg", "Sum of the flywheel rotor masses [kg]", ()),
        ):
            self.outputs[name] = io.real(name, "output", [""], unit, text, depends_on=deps)
        self.flows = io.block(list(self.outputs))  # the outputs in their declared order

    def configure(self):
        io, v = self.io, self.io.value
        check_finite(io)
        self.array = SolarArray(float(v("array_area")[0]), float(v("array_efficiency")[0]),
                                io.chosen("array_mode"), np.array(v("array_axis")), float(v("solar_flux")[0]))
        self.radius = float(v("earth_radius")[0])
        if not self.radius > 0.0:
            raise ParameterError("earth_radius", "must be positive")
        self.loads = self._loads(io.chosen("load_mode"))
        self.storage = io.chosen("storage")
        self.charge = FlywheelCharge(np.array(v("I_Ws")), float(v("Omega_min")[0]), float(v("Omega_max")[0]))
        masses = np.array(v("rotor_mass"))
        if np.any(masses < 0.0):
            raise ParameterError("rotor_mass", "must not be negative")
        self.outputs["flywheel_mass"][0] = float(np.sum(masses))
        self.electrical = io.chosen("taken_from") == "electrical"
        self.regulator = BusRegulator(float(v("bus_kp")[0]), float(v("bus_ki")[0]))

    def _loads(self, mode: str):
        v = self.io.value
        if mode == "constant":
            level = float(v("load_power")[0])
            if level < 0.0:
                raise ParameterError("load_power", f"must not be negative; got {level:g}")
            return lambda t: level
        if mode == "table":
            text = str(v("load_table")[0])
            if not text:
                raise ParameterError("load_table", "load_mode 'table' needs the path of a CSV file (time, power)")
            profile = PowerProfile.from_csv(str(resolve_file(self.resources, "load_table", text)), "load").covers(
                self.start_time, self.stop_time, "load_table", f"load table '{text}'")
        else:
            profile = PowerProfile(np.array(v("load_time")), np.array(v("load_level")), "load")
        if np.any(profile.power < 0.0):
            k = int(np.argmax(profile.power < 0.0))
            if profile.lines is None:
                raise ParameterError(f"load_level[{k + 1}]", f"loads must not be negative; got {profile.power[k]:g} W")
            raise ParameterError("load_table", f"load table '{text}' line {profile.lines[k]}: loads must not be "
                                               f"negative; got {profile.power[k]:g} W")
        return profile

    def initialize(self):
        self.time = self.start_time
        self.regulator.reset()

    def compute(self):
        v = self.io.value
        beta, r_N, s_N = v("beta").tolist(), v("r_N").tolist(), v("s_N").tolist()
        if not math.isfinite(sum(beta) + sum(r_N) + sum(s_N)):
            raise ValueError(f"{self.MODEL}: at t = {self.time:.9g} s: beta, r_N or s_N is not finite")
        eclipse = in_shadow(r_N, s_N, self.radius)
        # a zero attitude or sun (a host's zero start before the first exchange) lights nothing
        lit = any(beta) and any(s_N)
        P_array = self.array.power(beta, s_N, eclipse) if lit else 0.0
        P_load = float(self.loads(self.time))
        soc = self.charge.soc(float(v("T_W")[0])) if self.storage == "flywheels" else float(v("SOC_storage")[0])
        taken = None if self.electrical else float(v("P_W")[0])
        f = self.regulator.point(P_array, P_load, taken, soc)
        self.flows[:9] = (f.P_ref, P_array, P_load, f.P_storage, f.P_shed, f.P_unserved, soc, f.E_bus,
                          1.0 if eclipse else 0.0)

    def advance(self, current_time, step_size):
        self.io.refresh()  # the flows of the current point (inputs may have changed since the last read)
        self.regulator.advance(step_size, float(self.io.value("P_elec")[0]) if self.electrical else None)
        self.time = current_time + step_size
