"""The user's cache folder: what the workbench makes once and keeps between runs (the compiled
exchange, vscmg/cosim/native_exchange.py; the unpacked FMUs, vscmg/cosim/extraction.py); and the
temporary folders it makes for one command, which it removes, or a later command does where the
first was killed."""

from __future__ import annotations

import atexit
import os
import re
from pathlib import Path


def cache_folder() -> Path:
    """``$VSCMG_CACHE``, else ``$XDG_CACHE_HOME/vscmg``, else ``~/.cache/vscmg``."""
    if os.environ.get("VSCMG_CACHE"):
        return Path(os.environ["VSCMG_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "vscmg"


TEMPORARY_PREFIX = "vscmg-"
"""Temporary folders the workbench makes are named ``vscmg-<kind>-<pid>-<random>`` in the
system's temporary folder: a later command removes those whose process is gone (a ``kill -9``
leaves them)."""
_OURS = re.compile(r"^vscmg-([a-z0-9_]+)-(\d+)-")
_MADE: list[Path] = []


def temporary_prefix(kind: str) -> str:
    """The name prefix of a temporary folder of this process (``tempfile``'s ``prefix=``)."""
    remove_orphaned_folders()
    return f"{TEMPORARY_PREFIX}{kind}-{os.getpid()}-"


def temporary_folder(kind: str) -> Path:
    """A new temporary folder of this process, removed by :func:`remove_temporary_folders` (at
    the end of the ``vscmg`` command, or at interpreter exit) or by a later command."""
    import tempfile

    path = Path(tempfile.mkdtemp(prefix=temporary_prefix(kind)))
    _MADE.append(path)
    return path


def remove_temporary_folders() -> None:
    """Remove the folders :func:`temporary_folder` made in this process."""
    import shutil

    while _MADE:
        shutil.rmtree(_MADE.pop(), ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # someone else's process: not ours to judge
    return True


_SWEPT = False


def remove_orphaned_folders() -> None:
    """Once per process: remove this user's ``vscmg-<kind>-<pid>-*`` temporary folders whose
    process no longer runs."""
    global _SWEPT
    if _SWEPT:
        return
    _SWEPT = True
    import shutil
    import tempfile

    root = Path(tempfile.gettempdir())
    try:
        entries = list(os.scandir(root))
    except OSError:
        return
    uid = os.getuid() if hasattr(os, "getuid") else None
    for entry in entries:
        match = _OURS.match(entry.name)
        if match is None or int(match.group(2)) == os.getpid():
            continue
        try:
            if not entry.is_dir(follow_symlinks=False) or (uid is not None and entry.stat().st_uid != uid):
                continue
        except OSError:
            continue
        if not _alive(int(match.group(2))):
            shutil.rmtree(entry.path, ignore_errors=True)


def prepare_matplotlib() -> None:
    """Before matplotlib is imported: where its default configuration folder cannot be written
    (a read-only or missing HOME), give it one in the workbench's cache, or a temporary folder of
    this process's, instead of the ``matplotlib-*`` folder it would leave in the temporary folder
    with a warning."""
    if os.environ.get("MPLCONFIGDIR"):
        return
    config = Path(os.environ.get("XDG_CONFIG_HOME") or os.path.join(os.path.expanduser("~"), ".config"))
    if _writable(config / "matplotlib"):
        return
    own = cache_folder() / "matplotlib"
    os.environ["MPLCONFIGDIR"] = str(own if _writable(own) else temporary_folder("matplotlib"))


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(folder, os.W_OK | os.X_OK)


atexit.register(remove_temporary_folders)
