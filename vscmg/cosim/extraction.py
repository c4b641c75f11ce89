"""Where an FMU instance finds its unpacked files: the workbench's own FMUs once per content.

An FMI host unpacks an FMU before it loads it.  Unpacking the workbench's seven FMUs (about a
hundred files each: the slave's Python package with its bytecode and the binary) at every run
is a good part of a short campaign run (README, Speed).  The FMUs the workbench builds never write into
their folder (their sources and bytecode are read-only resources, as FMI 2.0 wants them), so
:func:`unpacked` keeps each one unpacked in the user's cache (``$VSCMG_CACHE``, else
``$XDG_CACHE_HOME/vscmg``, else ``~/.cache/vscmg``) under ``fmus/<model>-<SHA-256 of the
archive>-<platform>`` and every later instance, in any process, loads it from there: a changed
FMU is another archive, hence another folder.  Any other FMU (a user's ``--replace``) is
unpacked afresh for each instance into a temporary folder its instance removes, as before.

An entry is made in a folder of its own and renamed into place with a ``.complete`` marker
inside, so a process killed half-way leaves no entry another would use; two processes that
unpack the same FMU at once both succeed (one rename wins).  At most :data:`CACHE_ENTRIES`
entries and :data:`CACHE_BYTES` are kept (the least recently used go first; an FMU larger than
:data:`CACHE_ENTRY_BYTES` is not kept), but never one in use: an instance holds a
shared lock on its entry's marker (:class:`Lease`, released when the instance closes or its
process ends) and pruning removes only entries whose marker it can lock exclusively; an
instance that finds its entry removed between finding and locking it unpacks it again.
``VSCMG_FMU_CACHE=0``, or a cache that
cannot be written, unpacks every FMU afresh.  (A host interpreter of another Python version than
the build's compiles the FMU's sources once and writes that bytecode beside them, as Python does
anywhere, atomically: the only write into an entry.)
"""

from __future__ import annotations

import hashlib
import io
import os
import shutil
import tempfile
import time
import zipfile
from collections.abc import Callable
from pathlib import Path

from fmpy import extract

from vscmg.user_cache import cache_folder, temporary_prefix

try:
    import fcntl
except ImportError:  # not POSIX: entries are not locked (pruning may then remove one in use)
    fcntl = None

WORKBENCH_MARK = "resources/vscmg_fmu/build_config.json"
"""The member only FMUs built by the workbench carry (vscmg.system.build)."""
CACHE_ENTRIES = 64
"""Unpacked FMUs kept in the cache (nine builds of the seven-FMU system and a few more)."""
CACHE_ENTRY_BYTES = 256 * 2**20
"""Largest FMU (the uncompressed size of the members it unpacks) kept in the cache; a larger one is
unpacked afresh for its instance, into a temporary folder the instance removes."""
CACHE_BYTES = 2 * 2**30
"""Most bytes the cache keeps, over all entries (the least recently used go first)."""
COMPLETE = ".complete"
STALE_S = 3600.0
"""A half-made entry older than this is a killed process's and is removed."""


def enabled() -> bool:
    return os.environ.get("VSCMG_FMU_CACHE", "1") != "0"


class Lease:
    """A shared lock on a cache entry's marker: the entry is in use and is not pruned."""

    def __init__(self, file: io.BufferedReader | None):
        self._file = file

    def release(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def _lease(marker: Path) -> Lease | None:
    """A lease on the entry of ``marker``, or None when the entry is gone (or going)."""
    try:
        file = open(marker, "rb")  # noqa: SIM115 - held open for the lease's life
    except FileNotFoundError:
        return None
    if fcntl is None:
        return Lease(file)
    try:
        fcntl.flock(file.fileno(), fcntl.LOCK_SH)  # waits while a pruner removes the entry
        if os.fstat(file.fileno()).st_ino == os.stat(marker).st_ino:
            return Lease(file)
    except OSError:  # removed meanwhile
        pass
    file.close()
    return None


def unpacked(path: Path, include: Callable[[str], bool], platform: str) -> tuple[str, Lease | None]:
    """(folder, lease): the folder holding ``path``'s members that ``include`` accepts.  With a
    lease the folder is a cache entry: leave it and release the lease when done with it;
    without, the caller removes the folder."""
    if enabled():
        try:
            cached = _cached(Path(path), include, platform)
        except OSError:  # an unwritable or full cache: unpacked afresh
            cached = None
        if cached is not None:
            folder, lease = cached
            return str(folder), lease
    # a folder named by this process: removed by its instance, or by a later command after a kill -9
    return extract(str(path), unzipdir=tempfile.mkdtemp(prefix=temporary_prefix("fmu")), include=include), None


def _cached(path: Path, include: Callable[[str], bool], platform: str) -> tuple[Path, Lease] | None:
    with zipfile.ZipFile(path) as archive:
        if WORKBENCH_MARK not in archive.namelist():
            return None  # read no further: another tool's FMU may be large
        size = sum(info.file_size for info in archive.infolist() if include(info.filename))
    if size > CACHE_ENTRY_BYTES:
        return None
    with open(path, "rb") as file:
        digest = hashlib.file_digest(file, "sha256").hexdigest()[:32]
    root = cache_folder() / "fmus"
    folder = root / f"{path.stem}-{digest}-{platform}"
    marker = folder / COMPLETE
    if marker.is_file():
        lease = _lease(marker)
        if lease is not None:
            os.utime(marker)  # recently used: pruned last
            return folder, lease
    root.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=root))
    try:
        extract(str(path), unzipdir=str(scratch), include=include)
        (scratch / COMPLETE).write_text(str(size), encoding="ascii")  # the entry's size, for _prune
        try:
            os.rename(scratch, folder)
        except OSError:  # another process made it first (or a folder without marker is in the way)
            if not marker.is_file():
                raise
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    lease = _lease(marker)
    if lease is None:  # pruned by another process in the moment since: unpack afresh instead
        raise FileNotFoundError(marker)
    _prune(root, keep=folder)
    return folder, lease


def _prune(root: Path, keep: Path) -> None:
    """Remove the least recently used entries beyond CACHE_ENTRIES and stale half-made ones."""
    now = time.time()
    entries = []
    for entry in root.iterdir():
        try:
            if entry.name.startswith("."):
                if now - entry.stat().st_mtime > STALE_S:
                    shutil.rmtree(entry, ignore_errors=True)
            elif entry != keep:
                marker = entry / COMPLETE
                text = marker.read_text(encoding="ascii").strip()
                entries.append((marker.stat().st_mtime, int(text) if text.isdigit() else 0, entry))
        except OSError:  # gone meanwhile, or no marker: not an entry of ours
            continue
    entries.sort(reverse=True)  # most recently used first: kept while the bounds allow
    try:
        text = (keep / COMPLETE).read_text(encoding="ascii").strip()
        total = int(text) if text.isdigit() else 0
    except OSError:
        total = 0
    for count, (_, size, entry) in enumerate(entries, start=2):
        total += size
        if count > CACHE_ENTRIES or total > CACHE_BYTES:
            _remove_unused(entry)


def _remove_unused(entry: Path) -> None:
    """Remove ``entry`` unless an instance holds a lease on it."""
    try:
        file = open(entry / COMPLETE, "rb")  # noqa: SIM115
    except OSError:
        return
    with file:
        if fcntl is not None:
            try:
                fcntl.flock(file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:  # in use
                return
        shutil.rmtree(entry, ignore_errors=True)
