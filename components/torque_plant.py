"""TorquePlant FMU: the Plant's spacecraft driven by motor torques (docs/model.md §16).

The same parameters, state, integrator and outputs as the Plant (``vscmg/fmu/plant.py, PlantSlave``),
but the inputs are the wheel and gimbal motor torques ``u_s``, ``u_g`` [N m], held over each
step, and the plant finds the accelerations they produce (``dynamics.torque_accelerations``):
the gimbal motors now feel the gyroscopic reaction of the spinning wheels.  Outputs add those
accelerations and the load torques ``u_g_load``, ``u_s_load`` (what holds each axis at zero
acceleration: the feed-forward of a computed-torque drive), all at the current state with the
torques held over the step that just ended; none depends on the current inputs.
"""

from ..core.dynamics import advance_torque, torque_diagnostics
from ..core.scenarios import SERVO_STEP, SERVO_STOP_TIME
from ..fmu import PlantSlave

MODEL = "TorquePlant"


class TorquePlant(PlantSlave):
    MODEL = MODEL
    DEFAULT_EXPERIMENT = (SERVO_STOP_TIME, SERVO_STEP)
    """(stop time, step) [s] a host runs when told nothing else: the servo drives' 1 kHz (its
    nutation modes up to ~126 rad/s under torques held over a step; docs/model.md §16)."""
    description = ("Rigid spacecraft with n VSCMGs driven by wheel and gimbal motor torques: exact nonlinear "
                   "dynamics (Richie 2001, ch. 3; docs/model.md §16)")
    INPUTS = (
        ("u_s", "N.m", "Wheel motor torque of unit {i} about its spin axis [N m], held over each step"),
        ("u_g", "N.m", "Gimbal motor torque of unit {i} about its gimbal axis [N m], held over each step"),
    )
    TORQUE_OUTPUTS = (
        ("u_s_load", None, "N.m", "Wheel load torque of unit {i}: the spin-axis torque for zero wheel acceleration "
         "at the current state [N m] (inputs of the last step)", None),
        ("u_g_load", None, "N.m", "Gimbal load torque of unit {i}: the gimbal-axis torque for zero gimbal "
         "acceleration at the current state, gyroscopic reaction included [N m] (inputs of the last step)", None),
    )
    ACCELERATION_OUTPUTS = (
        ("gamma_ddot", None, "rad/s2", "Gimbal acceleration of unit {i} the torques produce [rad/s^2] (inputs of the "
         "last step)", None),
        ("Omega_dot", None, "rad/s2", "Wheel acceleration of unit {i} relative to its gimbal the torques produce "
         "[rad/s^2] (inputs of the last step)", None),
    )
    TORQUE_INPUT = True
    step_function = staticmethod(advance_torque)
    diagnostics_function = staticmethod(torque_diagnostics)
