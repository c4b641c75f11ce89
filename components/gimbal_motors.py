"""GimbalMotors FMU: commanded -> delivered gimbal accelerations (SPEC §9).

Models: ideal, gain, geared_dc_motor (vscmg/core/actuators.py).  Direct feedthrough:
the outputs of unit j follow its current command and gimbal rate whenever they are read.
"""

from vscmg_fmu.core.actuators import GIMBAL_MOTORS
from vscmg_fmu.core.errors import ParameterError
from vscmg_fmu.support import MotorSlave


class GimbalMotors(MotorSlave):
    MODEL = "GimbalMotors"
    description = "Gimbal motors of the n VSCMGs: ideal, gain or geared DC motor, with torque and rate limits"
    FAMILY = GIMBAL_MOTORS
    COMMAND, SPEED, DELIVERED, TORQUE, INERTIA, WHAT = ("gamma_ddot_c", "gamma_dot", "gamma_ddot", "u_g_motor", "J_g",
                                                        "gimbal")
    INERTIA_DEFAULT = 0.30
    SPEED_LIMITS = (("gamma_dot_max", "Largest gimbal rate magnitude [rad/s]; 0 = no limit"),)

    def speed_limits(self):
        limit = float(self.io.value("gamma_dot_max")[0])
        if limit < 0.0:
            raise ParameterError("gamma_dot_max", f"must not be negative (0 = no limit); got {limit:g}")
        return (-limit, limit) if limit > 0.0 else (-float("inf"), float("inf"))
