"""GimbalMotors FMU: commanded -> delivered gimbal accelerations (docs/model.md §9), or, with
``drive = servo``, a gimbal-rate servo giving the TorquePlant its gimbal torques (docs/model.md §16).

Models: ideal, gain, geared_dc_motor (vscmg/core/actuators.py); the servo is vscmg/core/drives.py.
Direct feedthrough: the outputs of unit j follow its own inputs whenever they are read.
"""

from ..core.actuators import GIMBAL_MOTORS
from ..core.errors import ParameterError
from ..fmu import MotorSlave


class GimbalMotors(MotorSlave):
    MODEL = "GimbalMotors"
    description = "Gimbal motors of the n VSCMGs: ideal, gain or geared DC motor, with torque and rate limits"
    FAMILY = GIMBAL_MOTORS
    COMMAND, SPEED, DELIVERED, TORQUE, INERTIA, WHAT = ("gamma_ddot_c", "gamma_dot", "gamma_ddot", "u_g_motor", "J_g",
                                                        "gimbal")
    LOAD = "u_g_load"
    RATE_INPUT = ("gamma_dot_d", "Servo: desired gimbal rate of unit {i} from the steering law [rad/s]")
    RATE_GAIN = ("rate_gain", "Servo: gimbal-rate loop gain K [1/s] on gamma_dot_d - gamma_dot (0 = computed torque "
                 "only; stable for K h < 2)")
    INERTIA_DEFAULT = 0.30
    SPEED_LIMITS = (("gamma_dot_max", "Largest gimbal rate magnitude [rad/s]; 0 = no limit"),)

    def speed_limits(self):
        limit = float(self.io.value("gamma_dot_max")[0])
        if limit < 0.0:
            raise ParameterError("gamma_dot_max", f"must not be negative (0 = no limit); got {limit:g}")
        return (-limit, limit) if limit > 0.0 else (-float("inf"), float("inf"))
