"""Plant FMU: rigid spacecraft with n VSCMGs (docs/model.md §4-6).

Inputs (gimbal and wheel accelerations, tau_d) are held over each ``do_step`` and the exact
dynamics are integrated with Dormand-Prince 5(4) sub-steps under error control (compiled
where ``kernels.c`` was built, the Python kernels otherwise; see ``vscmg/core/native.py``).
No output depends on the current inputs: the state outputs are the state at the current
time, and the acceleration-level diagnostics (omega_dot, P_W, u_s, u_g, P_shaft) are
evaluated at the current state with the inputs held over the step that just ended (before
the first step: the inputs' values at initialisation).  The slave is
``vscmg/fmu/plant.py, PlantSlave``, which the TorquePlant shares.
"""

from ..fmu import PlantSlave


class Plant(PlantSlave):
    MODEL = "Plant"
    description = "Rigid spacecraft with n VSCMGs: exact nonlinear dynamics (Richie 2001, ch. 3)"
