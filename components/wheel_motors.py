"""WheelMotors FMU: commanded -> delivered wheel accelerations (docs/model.md §9), or, with
``drive = servo``, a wheel-acceleration servo giving the TorquePlant its wheel torques (docs/model.md §16).

Models: ideal, gain, dc_motor (vscmg/core/actuators.py); the servo is vscmg/core/drives.py.
Direct feedthrough: the outputs of unit j follow its own inputs whenever they are read.
"""

from ..core.actuators import WHEEL_MOTORS
from ..core.errors import ParameterError
from ..fmu import MotorSlave


class WheelMotors(MotorSlave):
    MODEL = "WheelMotors"
    description = "Wheel motors of the n VSCMGs: ideal, gain or DC motor, with torque and speed limits"
    FAMILY = WHEEL_MOTORS
    COMMAND, SPEED, DELIVERED, TORQUE, INERTIA, WHAT = "Omega_dot_c", "Omega", "Omega_dot", "u_s_motor", "I_Ws", "wheel"
    LOAD = "u_s_load"
    RATE_GAIN = ("speed_gain", "Servo: wheel-speed loop gain K [1/s] on the speed reference integrated from the "
                 "commands (0 = computed torque only; stable for K h < 2)")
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
