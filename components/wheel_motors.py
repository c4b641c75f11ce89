"""WheelMotors FMU: commanded -> delivered wheel accelerations (SPEC §9).

Direct feedthrough: the outputs of unit j follow its current command (and speed,
when speed limits are set) whenever they are read.
"""

import numpy as np
from pythonfmu import Fmi2Slave
from vscmg_fmu.core.errors import ParameterError
from vscmg_fmu.support import MotorSignals, VariableTable, build_config, declare_motor, motor_from

MODEL = "WheelMotors"
SIGNALS = MotorSignals(command="Omega_dot_c", speed="Omega", delivered="Omega_dot", torque="u_s_motor",
                       inertia="I_Ws", what="wheel")


class WheelMotors(Fmi2Slave):
    author = "VSCMG Workbench"
    description = "Wheel motors of the n VSCMGs: ideal or gain model with torque and speed limits"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = MODEL
        n = int(build_config(kwargs.get("resources"), MODEL)["n"])
        self.io = VariableTable(self, configure=self._configure, compute=self._compute)
        declare_motor(self.io, n, SIGNALS, 0.70, (
            ("Omega_min", "Lowest wheel speed [rad/s]; limits apply when Omega_max > Omega_min (0, 0 = none)"),
            ("Omega_max", "Highest wheel speed [rad/s]; limits apply when Omega_max > Omega_min (0, 0 = none)"),
        ))

    def to_xml(self, model_options=dict()):
        return self.io.complete_model_description(super().to_xml(model_options))

    def exit_initialization_mode(self):
        self.io.params_stale = True
        self.io.refresh()

    def _configure(self):
        v = self.io.value
        try:
            low, high = float(v("Omega_min")[0]), float(v("Omega_max")[0])
            if (low, high) != (0.0, 0.0) and not high > low:
                raise ParameterError("Omega_max", f"must exceed Omega_min ({low:g}); got {high:g}")
            self.motor = motor_from(self.io, SIGNALS, low, high)
        except ParameterError as exc:
            raise exc.in_component(MODEL) from None

    def _compute(self):
        v = self.io.value
        accel, torque = self.motor.deliver(np.asarray(v(SIGNALS.command)), np.asarray(v(SIGNALS.speed)))
        v(SIGNALS.delivered)[:] = accel
        v(SIGNALS.torque)[:] = torque

    def do_step(self, current_time, step_size):
        return True
