"""WheelMotors FMU: commanded -> delivered wheel accelerations (SPEC §9).

Models: ideal, gain, dc_motor (vscmg/core/actuators.py).  Direct feedthrough: the
outputs of unit j follow its current command and wheel speed whenever they are read.
"""

from vscmg_fmu.core.actuators import WHEEL_MOTORS
from vscmg_fmu.core.errors import ParameterError
from vscmg_fmu.support import MotorSlave


class WheelMotors(MotorSlave):
    MODEL = "WheelMotors"
    description = "Wheel motors of the n VSCMGs: ideal, gain or DC motor, with torque and speed limits"
    FAMILY = WHEEL_MOTORS
    COMMAND, SPEED, DELIVERED, TORQUE, INERTIA, WHAT = "Omega_dot_c", "Omega", "Omega_dot", "u_s_motor", "I_Ws", "wheel"
    INERTIA_DEFAULT = 0.70
    SPEED_LIMITS = (
        ("Omega_min", "Lowest wheel speed [rad/s]; limits apply when Omega_max > Omega_min (0, 0 = none)"),
        ("Omega_max", "Highest wheel speed [rad/s]; limits apply when Omega_max > Omega_min (0, 0 = none)"),
    )

    def speed_limits(self):
        low, high = float(self.io.value("Omega_min")[0]), float(self.io.value("Omega_max")[0])
        if (low, high) == (0.0, 0.0):
            return -float("inf"), float("inf")
        if not high > low:
            raise ParameterError("Omega_max", f"must exceed Omega_min ({low:g}); got {high:g}")
        return low, high
