"""The user's cache folder: what the workbench makes once and keeps between runs (the compiled
exchange, vscmg/cosim/native_exchange.py; the unpacked FMUs, vscmg/cosim/extraction.py)."""

from __future__ import annotations

import os
from pathlib import Path


def cache_folder() -> Path:
    """``$VSCMG_CACHE``, else ``$XDG_CACHE_HOME/vscmg``, else ``~/.cache/vscmg``."""
    if os.environ.get("VSCMG_CACHE"):
        return Path(os.environ["VSCMG_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "vscmg"
