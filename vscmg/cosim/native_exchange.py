"""The master's per-point exchange and steps, compiled (native_exchange.c): one foreign call
per communication point for the exchange and one for the steps, instead of one per FMI call
(about 21 for the default system, each through ctypes and Python) and the Python loop around
them (README, Speed, has the figures).

The compiled loop makes the same FMI calls with the same value references and buffers in the
same order as vscmg/cosim/exchange.py (results are bit-identical) and writes the same activity codes
before each call (a supervisor names the call a crash or hang happened in); at the timed points
(every TIMING_EVERY-th) it times each component's calls.  The first point and Initialization
Mode stay in Python.  The library is compiled once
per source into the user's cache folder (``$VSCMG_CACHE``, else ``$XDG_CACHE_HOME/vscmg``, else
``~/.cache/vscmg``) with the C compiler vscmg/core/native.py finds; without a compiler, with an
unwritable cache, with ``VSCMG_NATIVE=0`` (no compiled code at all) or ``VSCMG_NATIVE_EXCHANGE=0``
(the FMUs keep their compiled kernels) the master uses the Python exchange.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import sysconfig
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from vscmg.user_cache import cache_folder

SOURCE = Path(__file__).with_name("native_exchange.c")
CALLS = {1: "fmi2SetReal", 2: "fmi2GetReal", 3: "fmi2GetInteger", 4: "fmi2DoStep"}
"""The call named by the low three bits of a failure code (native_exchange.c: FAILED)."""

_VP, _SIZE, _DIFF = ctypes.c_void_p, ctypes.c_size_t, ctypes.c_ssize_t


class _Inputs(ctypes.Structure):
    _fields_ = [("columns", _VP), ("vrs", _VP), ("buffer", _VP), ("n", _SIZE)]


class _Unit(ctypes.Structure):
    _fields_ = [("component", _VP), ("set_real", _VP), ("get_real", _VP), ("get_integer", _VP), ("do_step", _VP),
                ("early", _Inputs), ("late", _Inputs),
                ("output_vrs", _VP), ("n_outputs", _SIZE), ("output_offset", _DIFF),
                ("flag_vrs", _VP), ("n_flags", _SIZE), ("flag_offset", _DIFF), ("flags", _VP),
                ("code_set", ctypes.c_double), ("code_get", ctypes.c_double), ("code_step", ctypes.c_double)]


def library_path() -> Path:
    """The library's file for this source and this platform."""
    digest = hashlib.sha256(SOURCE.read_bytes()).hexdigest()[:16]
    suffix = sysconfig.get_config_var("SHLIB_SUFFIX") or ".so"
    return cache_folder() / f"native_exchange-{digest}-{sysconfig.get_platform()}{suffix}"


def build() -> Path | None:
    """Compile the library into the cache (once per source); None where that is not possible."""
    from vscmg.core.native import compilers

    try:
        target = library_path()
        if target.is_file():
            return target
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError:  # no source (a broken install) or no cache folder
        return None
    for cc in compilers():
        try:
            with tempfile.TemporaryDirectory(prefix=".build-", dir=target.parent) as tmp:
                out = Path(tmp) / target.name
                proc = subprocess.run([cc, "-O2", "-std=c99", "-fPIC", "-shared", "-o", str(out), str(SOURCE)],
                                      capture_output=True, text=True)
                if proc.returncode == 0 and out.is_file():
                    os.replace(out, target)  # atomic: concurrent builds (campaign workers) agree
                    return target
        except OSError:
            return None
    return None


_LOADED: dict[str, ctypes.CDLL | None] = {}


def library() -> ctypes.CDLL | None:
    """The compiled exchange (built on first use), or None (see the module docstring)."""
    if "0" in (os.environ.get("VSCMG_NATIVE", "1").strip(), os.environ.get("VSCMG_NATIVE_EXCHANGE", "1").strip()):
        return None
    key = str(SOURCE)
    if key not in _LOADED:
        path = build()
        lib = None
        if path is not None:
            try:
                lib = ctypes.CDLL(str(path))
                lib.vscmg_exchange.argtypes = [_VP, _SIZE, _VP, _VP, _VP]
                lib.vscmg_step.argtypes = [_VP, _SIZE, ctypes.c_double, ctypes.c_double, _VP, _VP]
                lib.vscmg_exchange.restype = lib.vscmg_step.restype = ctypes.c_int
            except (OSError, AttributeError):
                lib = None
        _LOADED[key] = lib
    return _LOADED[key]


class NativeExchange:
    """The untimed exchange and steps of a run's bound exchanges (vscmg.cosim.exchange.Exchange) on
    ``row``, writing the activity codes into ``activity`` (float64, contiguous)."""

    def __init__(self, lib: ctypes.CDLL, exchanges: Sequence, row: np.ndarray, activity: np.ndarray):
        if row.dtype != np.float64 or not row.flags.c_contiguous:
            raise ValueError("the master's row must be contiguous float64")
        if activity.dtype != np.float64 or not activity.flags.c_contiguous or len(activity) < 2:
            raise ValueError("the activity slots must be contiguous float64")
        self._exchanges = list(exchanges)
        units = (_Unit * len(self._exchanges))()
        keep: list = [row, activity]
        base = row.ctypes.data
        for unit, ex in zip(units, self._exchanges, strict=True):
            slave = ex.comp.slave
            unit.component = slave.handle
            for field, call in (("set_real", "fmi2SetReal"), ("get_real", "fmi2GetReal"),
                                ("get_integer", "fmi2GetInteger"), ("do_step", "fmi2DoStep")):
                setattr(unit, field, slave.function_address(call))
            for field, writer in (("early", ex.early), ("late", ex.late)):
                if writer is None:
                    continue
                columns, buffer, write = writer
                refs = write.keep[0]
                columns = np.ascontiguousarray(columns, dtype=np.intp)
                keep += [columns, buffer, refs]
                inputs = _Inputs(columns.ctypes.data, ctypes.addressof(refs), buffer.ctypes.data, len(columns))
                setattr(unit, field, inputs)
            refs, target = ex.read_real.keep
            keep += [refs, target]
            unit.output_vrs, unit.n_outputs = ctypes.addressof(refs), len(target)
            unit.output_offset = (target.ctypes.data - base) // 8 if len(target) else 0
            if ex.read_flags is not None:
                refs, flags = ex.read_flags.keep
                keep += [refs, flags]
                unit.flag_vrs, unit.n_flags, unit.flags = ctypes.addressof(refs), len(flags), flags.ctypes.data
                unit.flag_offset = ex.flag_columns.start
            unit.code_set, unit.code_get, unit.code_step = ex.code_set, ex.code_get, ex.code_step
        self.seconds = np.zeros(len(units))
        """Seconds each component's calls took at the timed points so far."""
        self._keep = (units, keep)
        self._args = (ctypes.addressof(units), len(units))
        self._row, self._activity, self._seconds = base, activity.ctypes.data, self.seconds.ctypes.data
        self._exchange, self._step = lib.vscmg_exchange, lib.vscmg_step

    def exchange(self, time: float | None, timed: bool = False) -> None:
        """One communication point's exchange (``timed``: into ``seconds``); FmuError (at ``time``,
        the last step's) on a failure."""
        units, count = self._args
        code = self._exchange(units, count, self._row, self._activity, self._seconds if timed else None)
        if code:
            self._fail(code, time)

    def step(self, t: float, h: float, timed: bool = False) -> None:
        """fmi2DoStep(t, h) of every component in the visiting order."""
        units, count = self._args
        code = self._step(units, count, t, h, self._activity, self._seconds if timed else None)
        if code:
            self._fail(code, t)

    def add_seconds(self) -> None:
        """Add the timed seconds to each component's ``seconds`` (and start counting afresh)."""
        for ex, seconds in zip(self._exchanges, self.seconds.tolist(), strict=True):
            ex.comp.seconds += seconds
        self.seconds[:] = 0.0

    def _fail(self, code: int, time: float | None) -> None:
        index, call = divmod(code, 8)
        self._exchanges[index - 1].comp.slave.fail(CALLS[call], time)
