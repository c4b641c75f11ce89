"""Sensors FMU: true plant state -> measured state (SPEC §10; 'ideal' model).

Direct feedthrough: each measured element follows the same element of the true
state whenever it is read.
"""

from pythonfmu import Fmi2Slave
from vscmg_fmu.core import sensors
from vscmg_fmu.core.errors import ParameterError
from vscmg_fmu.core.scenarios import table_5_1_initial_state
from vscmg_fmu.support import BODY_AXES, QUATERNION, VariableTable, build_config, labels, unit_labels

MODEL = "Sensors"
CHANNELS = ("beta", "omega", "gamma", "gamma_dot", "Omega")


class Sensors(Fmi2Slave):
    author = "VSCMG Workbench"
    description = "Attitude, rate, gimbal-encoder and wheel-tachometer sensors (ideal)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = MODEL
        n = int(build_config(kwargs.get("resources"), MODEL)["n"])
        io = self.io = VariableTable(self, configure=self._configure, compute=self._compute)
        units, axes, quat = unit_labels(n), labels(BODY_AXES), labels(QUATERNION)
        init = table_5_1_initial_state(n)
        io.choice("model", "Sensor model: ideal (measurement = true state)", sensors.MODELS, start="ideal")
        spec = {
            "beta": (quat, "1", "attitude quaternion N->B, element {i} (scalar first)", None),
            "omega": (axes, "rad/s", "body rate relative to N, B component {i} [rad/s]", None),
            "gamma": (units, "rad", "gimbal angle of unit {i} [rad]", "deg"),
            "gamma_dot": (units, "rad/s", "gimbal rate of unit {i} [rad/s]", None),
            "Omega": (units, "rad/s", "wheel speed of unit {i} [rad/s]", "rpm"),
        }
        for name in CHANNELS:
            lab, unit, text, disp = spec[name]
            io.real(name, "input", lab, unit, "True " + text, start=getattr(init, name), display_unit=disp)
        for name in CHANNELS:
            lab, unit, text, disp = spec[name]
            io.real(name + "_m", "output", lab, unit, "Measured " + text, display_unit=disp,
                    element_deps=lambda i, name=name: [(name, i)])

    def to_xml(self, model_options=dict()):
        return self.io.complete_model_description(super().to_xml(model_options))

    def exit_initialization_mode(self):
        self.io.params_stale = True
        self.io.refresh()

    def _configure(self):
        try:
            self.model = sensors.check_model(self.io.chosen("model"))
        except ParameterError as exc:
            raise exc.in_component(MODEL) from None

    def _compute(self):
        v = self.io.value
        measured = sensors.measure(self.model, *(v(name) for name in CHANNELS))
        for name, value in zip(CHANNELS, measured, strict=False):
            v(name + "_m")[:] = value

    def do_step(self, current_time, step_size):
        return True
