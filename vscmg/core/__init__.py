"""Pure-numpy physics and control core of the VSCMG Workbench (no FMI here).

Modules mirror the thesis' block diagram: ``spacecraft`` (geometry, mass
properties), ``dynamics`` (plant equations), ``integrator`` (Dormand-Prince 5(4)
with error control), ``control`` (controllers I and II), ``steering`` (velocity
steering + power tracking), ``controller`` (the Controller block), ``actuators``,
``sensors``, ``disturbances``, ``reference`` (regulation, tables, power profiles),
``orbit`` and ``pointing`` (the Iridium 25578 tracking reference), ``scenarios``
(Table 5.1), ``closed_loop`` (the whole loop without FMI) and ``linalg3``;
``native`` binds the compiled forms of the hot kernels (``kernels.c``) where they
were built.  Only relative imports are used, so the package can be bundled into
FMUs under another name.
"""

from .errors import ParameterError

__all__ = ["ParameterError"]
