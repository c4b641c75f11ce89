"""The slaves: one pythonfmu slave per FMU, each a thin adapter onto the core.

This folder is the package ``vscmg.components`` (pyproject.toml maps it there), so a slave
imports the core and the FMI layer relatively (``from ..core.dynamics import ...``,
``from ..fmu import PlantSlave``) and runs the same way in a checkout, in an install and inside
its FMU, where the build bundles it as ``vscmg_fmu.components``.  A block named ``WheelMotors``
is the class ``WheelMotors`` of the module ``wheel_motors.py`` (:func:`slave_module`).
"""

import re


def slave_module(model: str) -> str:
    """The module of the slave of FMU ``model``: ``WheelMotors`` -> ``wheel_motors``."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", model).lower()
