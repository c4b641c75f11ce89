"""VSCMG Workbench: spacecraft attitude control and flywheel energy storage with VSCMGs.

The public Python API, importable from here (each loaded on first use, so ``import vscmg`` stays
cheap)::

    from vscmg import run, summarize, Campaign, load_study

* :func:`run` (vscmg.cosim.service): one run of ``system.ssp``, supervised, as a :class:`Result`;
* :func:`summarize`, :func:`load_result` (vscmg.results.files): a run's key figures, a run folder read back;
* :class:`Master` (vscmg.cosim.master) and the algorithms' registry ``ALGORITHMS`` (vscmg.cosim.algorithms);
* :class:`Campaign` and :func:`load_study` (vscmg.campaigns): studies on local or Dask workers;
* :class:`WorkbenchError` (vscmg.errors): the root of every error the workbench raises on purpose.

The packages, lowest ring first (a package imports only from its own ring and those below):
``core`` (physics and control, no FMI) < ``fmu`` (the FMI layer of the slaves) < ``components``
(the slaves) < the helpers here (``errors``, ``roles``, ``imports``, ``pipes``, ``user_cache``) <
``results`` < ``cosim`` (SSP reading, the master and its algorithms) < ``system`` (the
workbench's system and its build) < ``campaigns`` < ``cli``.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_API = {
    "run": "vscmg.cosim.service",
    "simulate": "vscmg.cosim.service",
    "Master": "vscmg.cosim.master",
    "SimulationError": "vscmg.cosim.master",
    "Result": "vscmg.results.recording",
    "summarize": "vscmg.results.files",
    "load_result": "vscmg.results.files",
    "Campaign": "vscmg.campaigns.campaign",
    "load_study": "vscmg.campaigns.study",
    "WorkbenchError": "vscmg.errors",
    "ConfigurationError": "vscmg.errors",
    "Roles": "vscmg.roles",
}
__all__ = ["__version__", "ALGORITHMS", *_API]


def __getattr__(name: str):
    if name == "ALGORITHMS":
        return importlib.import_module("vscmg.cosim.algorithms").REGISTRY
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'vscmg' has no attribute '{name}'")
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return sorted(__all__)
