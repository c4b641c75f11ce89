"""The FMI adapter layer: what turns a core model into a pythonfmu slave.

Bundled into each FMU as ``vscmg_fmu.fmu`` beside the core (``vscmg_fmu.core``) and the slaves
(``vscmg_fmu.components``); every import here is relative, so the same files run in a checkout,
an install and an FMU.

==================== =============================================================
``variables``        VariableTable: the slave's FMI variables over one flat buffer
``model_description`` units, dependencies, InitialUnknowns pythonfmu does not write
``units``            the unit definitions
``failures``         one-line safe error messages; pythonfmu's double release absorbed
``slave``            WorkbenchSlave (declare / configure / compute / advance), build config
``parameters``       parameter groups shared by several slaves
``motor``, ``plant`` the shared slaves of the motor sets and of the two plants
==================== =============================================================
"""

from .motor import MotorSlave
from .parameters import (
    check_finite,
    declare_family_parameters,
    declare_model_inputs,
    declare_spacecraft,
    family_parameters,
    resolve_file,
    spacecraft_from,
)
from .plant import PlantSlave
from .slave import WorkbenchSlave
from .variables import BODY_AXES, QUATERNION, VariableTable, labels, matrix_labels, unit_labels

__all__ = ["BODY_AXES", "QUATERNION", "MotorSlave", "PlantSlave", "VariableTable", "WorkbenchSlave", "check_finite",
           "declare_family_parameters", "declare_model_inputs", "declare_spacecraft", "family_parameters", "labels",
           "matrix_labels", "resolve_file", "spacecraft_from", "unit_labels"]
