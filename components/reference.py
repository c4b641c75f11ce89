"""Reference FMU: attitude reference (beta_r, omega_r, omega_r_dot) and power profile P_ref.

Attitude ``mode``:
* 'regulation' (docs/model.md §12.1): the fixed attitude ``beta_r_fixed``, zero rates;
* 'orbit' (docs/model.md §12.4): a two-body orbit points z_R at a rotating ground target with
  the sun in the R x-z plane; exact omega_r and omega_r_dot (R components);
* 'table' (thesis §4.1): a CSV file of time, beta_r, omega_r, omega_r_dot (and P_ref).
Every mode also gives the orbit position r_N, the sun direction s_N and the cylindrical
shadow flag ``eclipse`` (docs/model.md §18).
``power_mode``: 'profile' (piecewise linear power_time/power_level or the CSV
``power_table``), 'orbit' (P_sunlight in sunlight, P_eclipse in the cylindrical
shadow) or 'table' (the P_ref column of the reference table).
Outputs depend only on time: after ``do_step(t, h)`` they hold the values at t + h,
with the sign of beta_r kept continuous along the run.
"""

import numpy as np

from ..core.errors import ParameterError
from ..core.native import CompiledPointing
from ..core.orbit import (
    CAPE_CANAVERAL,
    EARTH_RADIUS,
    EARTH_RATE,
    IRIDIUM_ELEMENTS,
    IRIDIUM_EPOCH,
    MU_EARTH,
    KeplerOrbit,
    in_shadow,
    julian_date,
    sun_direction,
)
from ..core.pointing import TargetPointing, continue_sign
from ..core.reference import (
    ATTITUDE_MODES,
    DEFAULT_POWER_LEVELS,
    DEFAULT_POWER_TIMES,
    POWER_MODES,
    ConstantAttitudeReference,
    EclipsePower,
    PowerProfile,
    TableReference,
)
from ..fmu import BODY_AXES, QUATERNION, WorkbenchSlave, labels, resolve_file


class Reference(WorkbenchSlave):
    MODEL = "Reference"
    description = "Reference attitude, rates and wheel power profile (regulation, orbit pointing or table) and " \
                  "the spacecraft's orbit position"

    def declare(self, io):
        axes, quat = labels(BODY_AXES), labels(QUATERNION)
        points = labels(range(1, len(DEFAULT_POWER_TIMES) + 1))
        io.choice("mode", "Attitude reference: regulation (fixed beta_r_fixed), orbit (target pointing from a "
                  "Kepler orbit) or table (the CSV file 'table')", ATTITUDE_MODES,
                  start="regulation")
        io.real("beta_r_fixed", "parameter", quat, "1", "Regulation target quaternion N->R, element {i}",
                start=np.array([1.0, 0.0, 0.0, 0.0]))
        el = IRIDIUM_ELEMENTS
        io.real("mean_motion", "parameter", [""], "rad/s", "Orbit mean motion [rad/s] (Iridium 25578: "
                "14.57788549 rev/day)", start=el["mean_motion"], display_unit="rev/d")
        io.real("eccentricity", "parameter", [""], "1", "Orbit eccentricity, 0 <= e < 1", start=el["eccentricity"])
        for name, what in (("inclination", "inclination"), ("raan", "right ascension of the ascending node"),
                           ("arg_perigee", "argument of perigee"), ("mean_anomaly", "mean anomaly at the epoch")):
            io.real(name, "parameter", [""], "rad", f"Orbit {what} [rad]", start=el[name], display_unit="deg")
        io.real("epoch_jd", "parameter", [""], "1", "Epoch of t = 0 and of the orbit elements: Julian date, UTC "
                "[days] (Iridium 25578: 1999-05-23 00:16:12.24 = 2451321.5112527776)", start=julian_date(IRIDIUM_EPOCH))
        io.real("mu_earth", "parameter", [""], "m3/s2", "Earth gravitational parameter [m^3/s^2]", start=MU_EARTH)
        io.real("earth_rate", "parameter", [""], "rad/s", "Earth rotation rate about N z [rad/s]", start=EARTH_RATE)
        io.real("earth_radius", "parameter", [""], "m", "Earth radius for the cylindrical shadow [m]",
                start=EARTH_RADIUS)
        io.real("target_position", "parameter", axes, "m", "Ground target position at t = 0, N component {i} [m] "
                "(default Cape Canaveral)", start=np.array(CAPE_CANAVERAL), display_unit="km")
        io.real("sun_direction", "parameter", axes, "1", "Sun direction, N component {i}; all zero = low-precision "
                "solar ephemeris at the epoch (held fixed)", start=np.zeros(3))
        io.string("table", "parameter", "Reference table CSV for mode 'table' (columns time, beta_r[0..3], "
                  "omega_r[1..3], omega_r_dot[1..3], optional P_ref); relative paths: working directory, then "
                  "the FMU resources", start="")
        io.choice("power_mode", "P_ref source: profile (power_time/power_level or power_table), orbit (P_sunlight / "
                  "P_eclipse by the cylindrical shadow) or table (the P_ref column of the reference table)",
                  POWER_MODES, start="profile")
        io.real("power_time", "parameter", points, "s", "Power profile breakpoint {i}: time [s]",
                start=np.array(DEFAULT_POWER_TIMES))
        io.real("power_level", "parameter", points, "W", "Power profile breakpoint {i}: power [W], > 0 charging",
                start=np.array(DEFAULT_POWER_LEVELS))
        io.string("power_table", "parameter", "Optional CSV file (time [s], power [W]) replacing power_time/"
                  "power_level; relative paths: working directory, then the FMU resources", start="")
        io.real("P_sunlight", "parameter", [""], "W", "Power mode 'orbit': P_ref in sunlight [W]", start=1000.0)
        io.real("P_eclipse", "parameter", [""], "W", "Power mode 'orbit': P_ref in eclipse [W]", start=-680.0)
        self.beta_r = io.real("beta_r", "output", quat, "1", "Reference attitude quaternion N->R, element {i}")
        self.omega_r = io.real("omega_r", "output", axes, "rad/s", "Reference rate of R relative to N, "
                               "R component {i} [rad/s]")
        self.omega_r_dot = io.real("omega_r_dot", "output", axes, "rad/s2", "Time derivative of omega_r, "
                                   "R component {i} [rad/s^2]")
        self.P_ref = io.real("P_ref", "output", [""], "W", "Reference wheel power [W], > 0 charging the wheels")
        self.r_N = io.real("r_N", "output", axes, "m", "Spacecraft position from the orbit elements (every mode), "
                           "N component {i} [m]", display_unit="km")
        self.s_N = io.real("s_N", "output", axes, "1", "Unit vector to the sun (sun_direction or the ephemeris at "
                           "epoch_jd, held fixed; every mode), N component {i}")
        self.eclipse = io.real("eclipse", "output", [""], "1", "1 inside the cylindrical Earth shadow of "
                               "earth_radius (from r_N and s_N; every mode), else 0")
        self.previous = None

    def initialize(self):
        try:
            mode = self.io.chosen("mode")
            power_mode = self.io.chosen("power_mode")
            table = self._table() if mode == "table" or power_mode == "table" else None
            self.kepler = self._kepler()
            self.sun = self._sun()
            self.radius = float(self.io.value("earth_radius")[0])
            if not self.radius > 0.0:
                raise ParameterError("earth_radius", "must be positive")
            orbit = self._orbit() if mode == "orbit" or power_mode == "orbit" else None
            self.attitude = self._attitude(mode, orbit, table)
            self.power = self._power(power_mode, orbit, table)
        except ParameterError as exc:
            if exc.variable == "beta_r":
                exc = ParameterError("beta_r_fixed[0..3]", exc.rule)
            raise exc
        self.previous = None
        self.compiled = isinstance(self.attitude, CompiledPointing)
        self.fixed = isinstance(self.attitude, ConstantAttitudeReference)
        self.sun_tuple = tuple(float(x) for x in self.sun)
        self.s_N[:] = self.sun  # held fixed over the run
        self._publish(self.start_time)

    def _table(self) -> TableReference:
        text = str(self.io.value("table")[0])
        if not text:
            raise ParameterError("table", "mode 'table' needs the path of a reference table CSV")
        table = TableReference.from_csv(str(resolve_file(self.resources, "table", text)))
        table.covers(self.start_time, self.stop_time if self.stop_time is not None else self.start_time)
        return table

    def _kepler(self) -> KeplerOrbit:
        v = self.io.value
        return KeplerOrbit(mean_motion=float(v("mean_motion")[0]), eccentricity=float(v("eccentricity")[0]),
                           inclination=float(v("inclination")[0]), raan=float(v("raan")[0]),
                           arg_perigee=float(v("arg_perigee")[0]), mean_anomaly=float(v("mean_anomaly")[0]),
                           mu=float(v("mu_earth")[0]))

    def _sun(self) -> np.ndarray:
        """The unit sun vector in N: the parameter, or the ephemeris at the epoch when it is zero."""
        v = self.io.value
        sun = np.array(v("sun_direction"))
        if not np.any(sun):
            jd = float(v("epoch_jd")[0])
            if not 2e6 < jd < 3e6:
                raise ParameterError("epoch_jd", f"must be a Julian date (2451545 is 2000-01-01 12:00); got {jd:g}")
            sun = sun_direction(jd)
        elif abs(np.linalg.norm(sun) - 1.0) > 1e-6:
            raise ParameterError("sun_direction[1..3]", "must be a unit vector (or all zero for the ephemeris)")
        return sun / np.linalg.norm(sun)

    def _orbit(self):
        v = self.io.value
        orbit = self.kepler
        sun = self.sun
        target = np.array(v("target_position"))
        if not np.linalg.norm(target) > 0.0:
            raise ParameterError("target_position[1..3]", "must not be the zero vector")
        return orbit, target, float(v("earth_rate")[0]), sun

    def _attitude(self, mode, orbit, table):
        if mode == "regulation":
            return ConstantAttitudeReference(np.array(self.io.value("beta_r_fixed")), np.zeros(3))
        if mode == "table":
            return table
        orbit_, target, rate, sun = orbit
        pointing = TargetPointing(orbit_, target, rate, sun)
        # the compiled pointing where it was built (vscmg_fmu/core/native.py), else the Python one
        lib = self.compiled_kernels()
        return pointing if lib is None else CompiledPointing(lib, pointing)

    def _power(self, power_mode, orbit, table):
        v = self.io.value
        if power_mode == "table":
            if table.P_ref is None:
                raise ParameterError("power_mode", f"'table' needs a P_ref column in '{table.source}'")
            return table.power
        if power_mode == "orbit":
            orbit_, _, _, sun = orbit
            return EclipsePower(lambda t: orbit_.state(t)[0], sun, float(v("P_sunlight")[0]),
                                float(v("P_eclipse")[0]), float(v("earth_radius")[0]))
        text = str(v("power_table")[0])
        if text:
            return PowerProfile.from_csv(str(resolve_file(self.resources, "power_table", text))).covers(
                self.start_time, self.stop_time, "power_table", f"power table '{text}'")
        return PowerProfile(np.array(v("power_time")), np.array(v("power_level")))

    def _publish(self, t):
        try:
            if not self.fixed or self.previous is None:  # a regulation target is published once
                beta_r, omega_r, omega_r_dot = self.attitude(t)
                self.previous = continue_sign(beta_r, self.previous)
                self.beta_r[:] = self.previous
                self.omega_r[:] = omega_r
                self.omega_r_dot[:] = omega_r_dot
            self.P_ref[0] = self.power(t)
        except ValueError as exc:
            raise ValueError(f"{self.MODEL}: {exc}") from None
        r_N = self.attitude.position(t) if self.compiled else self.kepler.position(t)
        self.r_N[:] = r_N
        self.eclipse[0] = 1.0 if in_shadow(r_N, self.sun_tuple, self.radius) else 0.0

    def advance(self, current_time, step_size):
        self._publish(current_time + step_size)
