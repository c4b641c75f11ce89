"""A large library imported once per process without the cyclic garbage collector scanning it.

Importing matplotlib makes ~48 000 long-lived objects the collector tracks (classes,
functions, their generated docstrings; counted with ``gc.get_objects``) and triggers
collections of every generation meanwhile; each later collection of the oldest generation
scans them all again, also while a figure is drawn.  Pausing the collector during the import
and freezing what exists afterwards (``gc.freeze``: moved to a permanent generation that
collections skip, as the ``gc`` documentation suggests for long-lived processes and before a
fork) removes both costs.
"""

from __future__ import annotations

import gc
import importlib
import sys
from types import ModuleType


def import_frozen(name: str) -> ModuleType:
    """``importlib.import_module(name)``; the first time in a process with the cyclic collector
    paused, then every object that exists frozen (never collected again; an import's objects
    live as long as the process anyway): neither the import nor later drawing then scans
    matplotlib's objects again (README, Speed, has the figures)."""
    module = sys.modules.get(name)
    if module is not None:
        return module
    enabled = gc.isenabled()
    gc.disable()
    try:
        return importlib.import_module(name)
    finally:
        gc.freeze()
        if enabled:
            gc.enable()
