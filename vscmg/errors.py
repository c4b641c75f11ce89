"""Every error the workbench raises on purpose, under one root, :class:`WorkbenchError`
(defined with the core's, which FMUs carry: vscmg.core.errors).  ``except WorkbenchError`` catches
each of them and nothing a bug raises; each keeps its builtin base (``ValueError`` for bad input,
``RuntimeError`` for a failure while running) for callers that catch those."""

from __future__ import annotations

from vscmg.core.errors import ParameterError, WorkbenchError

__all__ = ["WorkbenchError", "ParameterError", "ConfigurationError", "AlgebraicLoopError", "InitializationError",
           "SspError", "StudyError", "CampaignError", "OutputError", "BuildError", "PatchError"]


class ConfigurationError(WorkbenchError, ValueError):
    """The run cannot start: bad SSP, parameter, replacement or experiment setting."""


class AlgebraicLoopError(ConfigurationError):
    """The direct-feedthrough graph has a cycle."""


class InitializationError(ConfigurationError):
    """An FMU rejected its parameters or start values when it was instantiated or initialised."""


class SspError(WorkbenchError, ValueError):
    """The SSP file is missing, corrupt or not what the workbench expects."""


class StudyError(WorkbenchError, ValueError):
    """A study file is missing or breaks a rule; the message names the file and the entry."""


class CampaignError(WorkbenchError, ValueError):
    """The campaign cannot start: a wrong scheduler address, a bad worker count."""


class OutputError(WorkbenchError, ValueError):
    """The output folder cannot be used; the message names it and why."""


class BuildError(WorkbenchError, RuntimeError):
    """A build that cannot be made as asked (the message names the FMU or the option)."""


class PatchError(WorkbenchError, ValueError):
    """The library is not the ELF layout this patch understands."""


class Interrupted(WorkbenchError):
    """The user interrupted a command (SIGINT, SIGTERM) at a point where it writes nothing."""
