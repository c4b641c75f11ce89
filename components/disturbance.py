"""Disturbance FMU: external torque tau_d(t) in B (SPEC §11: none, constant, sinusoidal).

Outputs depend only on time: after ``do_step(t, h)`` they hold tau_d(t + h).
"""

from pythonfmu import Fmi2Slave
from vscmg_fmu.core.disturbances import MODELS, Disturbance as DisturbanceModel
from vscmg_fmu.core.errors import ParameterError
from vscmg_fmu.support import BODY_AXES, build_config, VariableTable, labels

MODEL = "Disturbance"


class Disturbance(Fmi2Slave):
    author = "VSCMG Workbench"
    description = "External disturbance torque on the spacecraft: none, constant or sinusoidal per axis"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = MODEL
        build_config(kwargs.get("resources"), MODEL)  # checks the bundle
        io = self.io = VariableTable(self)
        axes = labels(BODY_AXES)
        io.choice("model", "Disturbance model: none, constant (tau_d = offset) or sinusoidal "
                  "(offset + amplitude sin(2 pi frequency t + phase))", MODELS, start="none")
        io.real("offset", "parameter", axes, "N.m", "Constant torque, B component {i} [N m]")
        io.real("amplitude", "parameter", axes, "N.m", "Sinusoid amplitude, B component {i} [N m]")
        io.real("frequency", "parameter", axes, "Hz", "Sinusoid frequency, B axis {i} [Hz]")
        io.real("phase", "parameter", axes, "rad", "Sinusoid phase, B axis {i} [rad]")
        self.tau_d = io.real("tau_d", "output", axes, "N.m", "Disturbance torque, B component {i} [N m]")
        self.start_time = 0.0

    def to_xml(self, model_options=dict()):
        return self.io.complete_model_description(super().to_xml(model_options))

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.start_time = float(start_time)

    def exit_initialization_mode(self):
        v = self.io.value
        try:
            self.model = DisturbanceModel(model=self.io.chosen("model"), offset=v("offset"), amplitude=v("amplitude"),
                                          frequency=v("frequency"), phase=v("phase"))
        except ParameterError as exc:
            raise exc.in_component(MODEL) from None
        self.tau_d[:] = self.model.torque(self.start_time)

    def do_step(self, current_time, step_size):
        self.tau_d[:] = self.model.torque(current_time + step_size)
        return True
