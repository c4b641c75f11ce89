"""GimbalMotors FMU: commanded -> delivered gimbal accelerations (SPEC §9).

Direct feedthrough: the outputs of unit j follow its current command (and gimbal
rate, when a rate limit is set) whenever they are read.
"""

import numpy as np
from pythonfmu import Fmi2Slave
from vscmg_fmu.core.errors import ParameterError
from vscmg_fmu.support import MotorSignals, VariableTable, build_config, declare_motor, motor_from

MODEL = "GimbalMotors"
SIGNALS = MotorSignals(command="gamma_ddot_c", speed="gamma_dot", delivered="gamma_ddot", torque="u_g_motor",
                       inertia="J_g", what="gimbal")


class GimbalMotors(Fmi2Slave):
    author = "VSCMG Workbench"
    description = "Gimbal motors of the n VSCMGs: ideal or gain model with torque and rate limits"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = MODEL
        n = int(build_config(kwargs.get("resources"), MODEL)["n"])
        self.io = VariableTable(self, configure=self._configure, compute=self._compute)
        declare_motor(self.io, n, SIGNALS, 0.30, (
            ("gamma_dot_max", "Largest gimbal rate magnitude [rad/s]; 0 = no limit"),
        ))

    def to_xml(self, model_options=dict()):
        return self.io.complete_model_description(super().to_xml(model_options))

    def exit_initialization_mode(self):
        self.io.params_stale = True
        self.io.refresh()

    def _configure(self):
        try:
            limit = float(self.io.value("gamma_dot_max")[0])
            if limit < 0.0:
                raise ParameterError("gamma_dot_max", f"must not be negative (0 = no limit); got {limit:g}")
            self.motor = motor_from(self.io, SIGNALS, -limit, limit)
        except ParameterError as exc:
            raise exc.in_component(MODEL) from None

    def _compute(self):
        v = self.io.value
        accel, torque = self.motor.deliver(np.asarray(v(SIGNALS.command)), np.asarray(v(SIGNALS.speed)))
        v(SIGNALS.delivered)[:] = accel
        v(SIGNALS.torque)[:] = torque

    def do_step(self, current_time, step_size):
        return True
