"""Reference FMU: attitude reference (beta_r, omega_r, omega_r_dot) and power profile P_ref.

Mode 'regulation' (SPEC §12.1): a fixed attitude ``beta_r_fixed`` with zero rates.
Power (SPEC §12.3): piecewise linear through ``power_time``/``power_level`` (the
default profile), or through a two-column CSV file (time [s], power [W]) named by
``power_table``.  Outputs depend only on time: after ``do_step(t, h)`` they hold
the values at t + h.
"""

from pathlib import Path

import numpy as np
from pythonfmu import Fmi2Slave
from vscmg_fmu.core.errors import ParameterError
from vscmg_fmu.core.reference import (
    DEFAULT_POWER_LEVELS,
    DEFAULT_POWER_TIMES,
    ConstantAttitudeReference,
    PowerProfile,
)
from vscmg_fmu.support import BODY_AXES, QUATERNION, VariableTable, build_config, labels

MODEL = "Reference"
MODES = ("regulation",)


class Reference(Fmi2Slave):
    author = "VSCMG Workbench"
    description = "Reference attitude, rates and wheel power profile for the VSCMG controller"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = MODEL
        build_config(kwargs.get("resources"), MODEL)  # checks the bundle
        self.resources = kwargs.get("resources")
        io = self.io = VariableTable(self)
        axes, quat = labels(BODY_AXES), labels(QUATERNION)
        points = labels(range(1, len(DEFAULT_POWER_TIMES) + 1))
        io.string("mode", "parameter", "Attitude reference mode: 'regulation' (fixed beta_r_fixed, zero rates)",
                  start="regulation")
        io.real("beta_r_fixed", "parameter", quat, "1", "Regulation target quaternion N->R, element {i}",
                start=np.array([1.0, 0.0, 0.0, 0.0]))
        io.real("power_time", "parameter", points, "s", "Power profile breakpoint {i}: time [s]",
                start=np.array(DEFAULT_POWER_TIMES))
        io.real("power_level", "parameter", points, "W", "Power profile breakpoint {i}: power [W], > 0 charging",
                start=np.array(DEFAULT_POWER_LEVELS))
        io.string("power_table", "parameter", "Optional CSV file (time [s], power [W]) replacing power_time/"
                  "power_level; relative paths are tried from the working directory, then the FMU resources",
                  start="")
        self.beta_r = io.real("beta_r", "output", quat, "1", "Reference attitude quaternion N->R, element {i}")
        self.omega_r = io.real("omega_r", "output", axes, "rad/s", "Reference rate of R relative to N, "
                               "R component {i} [rad/s]")
        self.omega_r_dot = io.real("omega_r_dot", "output", axes, "rad/s2", "Time derivative of omega_r, "
                                   "R component {i} [rad/s^2]")
        self.P_ref = io.real("P_ref", "output", [""], "W", "Reference wheel power [W], > 0 charging the wheels")
        self.start_time = 0.0

    def to_xml(self, model_options=dict()):
        return self.io.complete_model_description(super().to_xml(model_options))

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.start_time = float(start_time)

    def exit_initialization_mode(self):
        v = self.io.value
        try:
            mode = str(v("mode")[0])
            if mode not in MODES:
                raise ParameterError("mode", f"must be one of {', '.join(MODES)}; got '{mode}'")
            self.attitude = ConstantAttitudeReference(np.array(v("beta_r_fixed")), np.zeros(3))
            self.power = self._power_profile(str(v("power_table")[0]))
        except ParameterError as exc:
            if exc.variable == "beta_r":
                exc = ParameterError("beta_r_fixed[0..3]", exc.rule)
            raise exc.in_component(MODEL) from None
        self._publish(self.start_time)

    def _power_profile(self, table: str) -> PowerProfile:
        if not table:
            return PowerProfile(np.array(self.io.value("power_time")), np.array(self.io.value("power_level")))
        candidates = [Path(table)]
        if self.resources and not Path(table).is_absolute():
            candidates.append(Path(self.resources) / table)
        for path in candidates:
            if path.is_file():
                return PowerProfile.from_csv(str(path))
        raise ParameterError("power_table", f"file '{table}' not found (tried {', '.join(map(str, candidates))})")

    def _publish(self, t):
        beta_r, omega_r, omega_r_dot = self.attitude(t)
        self.beta_r[:] = beta_r
        self.omega_r[:] = omega_r
        self.omega_r_dot[:] = omega_r_dot
        self.P_ref[:] = self.power(t)

    def do_step(self, current_time, step_size):
        self._publish(current_time + step_size)
        return True
