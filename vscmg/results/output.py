"""The output folder of a command: claimed before any work, written atomically, released at the end.

One place decides where a run's files go and makes sure that

* a bad ``--out`` (an existing file, a path under a file, a folder that cannot be
  written) is reported before anything is computed;
* two runs never write into one folder: a default folder ``results/<set>`` is
  claimed with an atomic ``mkdir`` (the second run gets ``<set>-2``), an explicit
  folder with a lock file that names the owning process (a lock left by a process
  that no longer exists is taken over);
* a folder that already holds results is kept unless ``overwrite``, which removes
  the earlier run's files (and only those);
* every file appears complete or not at all (temporary name, then rename), with the
  permissions the umask gives, like any file the user creates;
* a command that stops on bad input leaves nothing behind (``abandon``).
"""

from __future__ import annotations

import errno
import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from vscmg.errors import OutputError

LOCK_NAME = ".vscmg.lock"
RUN_FILES = ("results.csv", "results.mat", "results.npz", "summary.json", "response.png", "power.png", "bus.png")
"""What ``vscmg run`` writes into its folder (``--overwrite`` removes these)."""


LEFTOVERS = (".results.spool", ".results.csv.*.background", ".results.mat.*.background", ".*.part")
"""What a writer killed while writing leaves: the run's spool, the helper's partial CSV and MAT
files (vscmg.results.writer) and the temporary names of write_atomic.  The next command that owns the
folder removes them (no one else can be writing them: it holds the lock)."""



def human_size(size: float) -> str:
    """A size in bytes with the unit that fits it: '512 B', '3.4 MiB', '1.2 GiB'."""
    if abs(size) < 1024:
        return f"{size:.0f} B"
    for unit in ("KiB", "MiB", "GiB"):
        size /= 1024
        if abs(size) < 1024:
            return f"{size:.1f} {unit}"
    return f"{size / 1024:.1f} TiB"


def current_umask() -> int:
    """The process's file-creation mask (read by setting it and back)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _explain(path: Path, exc: OSError) -> str:
    blocker = next((p for p in [path, *path.parents] if p.exists() and not p.is_dir()), None)
    if exc.errno in (errno.ENOTDIR, errno.EEXIST) and blocker is not None:
        return f"cannot create '{path}': '{blocker}' is a file, not a folder"
    if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return f"cannot write to '{path}': {exc.strerror}"
    return f"cannot use '{path}': {exc.strerror or exc}"


def write_atomic(target: Path, writer: Callable[[Path], None]) -> Path:
    """Call ``writer(tmp)`` on a fresh temporary file beside ``target``, then rename it to ``target``
    with mode 0666 & ~umask; the temporary file never survives, whatever happens."""
    target = Path(target)
    fd, name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".part")
    os.close(fd)
    tmp = Path(name)
    try:
        writer(tmp)
        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, target)
    finally:
        if tmp.exists():
            tmp.unlink()
    return target


def check_file_target(path: str | Path, flag: str = "--out", overwrite: bool = False) -> Path:
    """A file to be written: named, not a folder, not an existing file unless ``overwrite``, its
    folder creatable and writable (checked now, before anything is computed or written)."""
    if str(path).strip() == "":
        raise OutputError(f"{flag} '': give a file name")
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{flag} '{path}' is a folder; give a file name")
    if not overwrite and (path.exists() or path.is_symlink()):
        raise OutputError(f"{flag} '{path}' exists; choose another file or pass --overwrite to replace it")
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(_explain(parent, exc)) from None
    if not os.access(parent, os.W_OK):
        raise OutputError(f"cannot write to '{parent}'")
    return path


class OutputFolder:
    """A folder this process owns until ``release`` (or ``abandon``)."""

    def __init__(self, path: Path, created: bool, files: Iterable[str], created_from: Path | None = None):
        self.path = path
        self.created = created
        self.created_from = created_from or path  # the highest folder this claim created
        self.files = tuple(files)
        self._lock = path / LOCK_NAME

    # -- claiming ---------------------------------------------------------------------
    @classmethod
    def claim(cls, requested: str | Path | None, default: str | Path, overwrite: bool = False,
              files: Iterable[str] = RUN_FILES, marker: str = "summary.json") -> OutputFolder:
        """Claim ``requested`` (explicit) or a fresh ``default``, ``default-2``, ... folder.

        ``marker``: the file whose presence means the folder holds earlier results.
        """
        if requested is None:
            return cls._claim_fresh(Path(default), files)
        if str(requested).strip() == "":  # Path('') is the current folder: the project root, say
            raise OutputError("--out '': give a folder name")
        path = Path(requested)
        if path.exists() and not path.is_dir():
            raise OutputError(f"'{path}' is a file, not a folder; choose another --out")
        created = not path.exists()
        missing = [p for p in [path, *path.parents] if not p.exists()]
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(_explain(path, exc)) from None
        folder = cls(path, created, files, missing[-1] if missing else None)
        folder._take_lock()
        folder.remove_leftovers()
        try:
            earlier = [name for name in folder.files if (path / name).exists()]
            if marker and (path / marker).exists() and not overwrite:
                raise OutputError(f"'{path}' already holds results; choose another --out or pass --overwrite")
            if overwrite:
                for name in earlier:
                    (path / name).unlink()
        except BaseException:
            folder.abandon()
            raise
        return folder

    @classmethod
    def _claim_fresh(cls, base: Path, files) -> OutputFolder:
        missing = [p for p in base.parents if not p.exists()]
        try:
            base.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(_explain(base.parent, exc)) from None
        k = 1
        while True:
            path = base if k == 1 else base.with_name(f"{base.name}-{k}")
            try:
                path.mkdir()
            except FileExistsError:
                k += 1
                continue
            except OSError as exc:
                raise OutputError(_explain(path, exc)) from None
            folder = cls(path, True, files, missing[-1] if missing else None)
            folder._take_lock()
            return folder

    def _take_lock(self) -> None:
        for _ in range(3):
            try:
                fd = os.open(self._lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
            except FileExistsError:
                try:
                    pid = int(self._lock.read_text(encoding="utf-8").strip() or 0)
                except (OSError, ValueError):
                    pid = 0
                if pid and _alive(pid) and pid != os.getpid():
                    raise OutputError(f"'{self.path}' is being written by another vscmg run (process {pid}); "
                                      "choose another --out") from None
                try:  # a lock left behind by a process that is gone
                    self._lock.unlink()
                except FileNotFoundError:
                    pass
                continue
            except OSError as exc:
                raise OutputError(_explain(self.path, exc)) from None
            with os.fdopen(fd, "w") as f:
                f.write(f"{os.getpid()}\n")
            return
        raise OutputError(f"'{self.path}': cannot take the lock {LOCK_NAME}")

    def remove_leftovers(self) -> None:
        """Remove what a writer killed in this folder left (LEFTOVERS)."""
        for pattern in LEFTOVERS:
            for leftover in self.path.glob(pattern):
                if leftover.is_file() and leftover.name != LOCK_NAME:
                    leftover.unlink(missing_ok=True)

    def holds(self) -> list[str]:
        """The run files the folder holds now (each complete: they appear by rename)."""
        return [name for name in self.files if (self.path / name).is_file()]

    # -- ending -----------------------------------------------------------------------
    def release(self) -> None:
        """The command is done with the folder."""
        try:
            self._lock.unlink()
        except FileNotFoundError:
            pass

    def abandon(self) -> None:
        """The command stopped before writing anything: remove what it made."""
        self.release()
        if not self.created:
            return
        for folder in [self.path, *self.path.parents]:
            try:
                folder.rmdir()
            except OSError:
                return
            if folder == self.created_from:
                return
