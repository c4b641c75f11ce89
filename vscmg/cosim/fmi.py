"""A thin, name-based wrapper around one FMI 2.0 co-simulation instance (fmpy).

It resolves variable names to value references, applies typed start values,
captures the FMU's log so that a failing call raises :class:`FmuError` naming the
component, the FMI call, the simulation time and the FMU's own message, and owns
the folder the FMU was unpacked to (unless it is a cache entry, vscmg/cosim/extraction.py).
"""

from __future__ import annotations

import ctypes
import re
import shutil
from collections.abc import Callable, Iterable, Mapping
from ctypes import byref
from pathlib import Path

import numpy as np
from fmpy import platform as fmpy_platform
from fmpy import read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from vscmg.cosim.extraction import unpacked
from vscmg.cosim.pythonfmu_fixes import free_after_failure
from vscmg.errors import WorkbenchError

# fmpy's logger proxy (which formats variadic messages) keeps one callback per process, so
# all instances share one logger that routes each message by its instance name.
_LOG_ROUTES: dict[str, list[tuple[int, str]]] = {}
_CALLBACKS: fmi2CallbackFunctions | None = None


def _route_log(_env, instance, status, _category, message) -> None:
    name = (instance or b"").decode("utf-8", "replace")
    target = _LOG_ROUTES.get(name)
    if target is not None:
        target.append((int(status), (message or b"").decode("utf-8", "replace")))


def _shared_callbacks() -> fmi2CallbackFunctions:
    global _CALLBACKS
    if _CALLBACKS is None:
        from fmpy import calloc, free

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(_route_log)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(byref(callbacks))
        except Exception:  # the proxy only formats variadic messages; plain ones still arrive
            pass
        _CALLBACKS = callbacks
    return _CALLBACKS


_INNER_MESSAGE = re.compile(r"""\n\w+\((['"])(.*)\1\)\s*$""", re.S)


_CHOICES = re.compile(r"Choices: ((?:-?\d+ = [A-Za-z_][\w-]*(?:, )?)+)\s*$")


def choices(variable) -> dict[str, int]:
    """Name -> code of an Integer selector whose description ends ``Choices: 1 = ideal, 2 = gain``."""
    match = _CHOICES.search(variable.description or "") if variable.type in ("Integer", "Enumeration") else None
    if not match:
        return {}
    pairs = [item.split(" = ") for item in match.group(1).split(", ")]
    return {name: int(code) for code, name in pairs}


def as_choice(variable, value):
    """``value`` for an Integer selector: a code as it is, or a choice's name mapped to its code."""
    options = choices(variable)
    if not options or not isinstance(value, str) or value.strip().lstrip("-").isdigit():
        return value
    name = value.strip()
    if name not in options:
        listing = ", ".join(f"{code} = {n}" for n, code in options.items())
        raise ValueError(f"'{value}' is not one of {listing}")
    return options[name]


class FmuError(WorkbenchError, RuntimeError):
    """An FMU call failed; ``component``, ``call``, ``time`` and the FMU's ``detail``."""

    def __init__(self, component: str, call: str, time: float | None, detail: str):
        self.component, self.call, self.time, self.detail = component, call, time, detail
        when = f" at t = {time:.9g} s" if time is not None else ""
        super().__init__(f"{component}: {call} failed{when}: {detail}")


def _clean(message: str) -> str:
    """The Python exception text inside a pythonfmu 'Fatal py exception' log line."""
    match = _INNER_MESSAGE.search(message)
    text = match.group(2) if match else message
    return text.replace("\\'", "'").replace('\\"', '"').strip()


def _needed_here(name: str) -> bool:
    return not name.startswith("binaries/") or name.startswith(f"binaries/{fmpy_platform}/")


class Slave:
    """One instance of an FMI 2.0 co-simulation FMU, addressed by variable names."""

    def __init__(self, path: str | Path, instance_name: str | None = None, model_description=None):
        """``model_description``: the FMU's, when the caller has read it already."""
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"FMU '{self.path}' does not exist")
        try:
            self.model_description = model_description or read_model_description(str(self.path), validate=False)
        except Exception as exc:  # fmpy raises several types for a corrupt archive
            raise ValueError(f"FMU '{self.path}' cannot be read: {exc}") from None
        md = self.model_description
        if md.coSimulation is None:
            raise ValueError(f"FMU '{self.path}' ({md.modelName}) does not support co-simulation")
        self.name = instance_name or md.modelName
        self.variables = {v.name: v for v in md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        # this platform's binaries, the resources and the description (not other platforms' binaries);
        # the workbench's own FMUs from the user's cache (unpacked once per content), others afresh
        self._unzip_dir, self._lease = unpacked(self.path, _needed_here, fmpy_platform)
        self._callbacks = self._make_callbacks()
        self._fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=self._unzip_dir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=self.name,
        )
        try:
            self._fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception as exc:
            detail = self._last_message() or str(exc)
            _LOG_ROUTES.pop(self.name, None)
            self._fmu.freeLibrary()
            self._remove_unpacked()
            raise FmuError(self.name, "fmi2Instantiate", None, detail) from None
        self.time: float | None = None
        self._failed = False
        self.freeable_after_failure = free_after_failure(Path(self._unzip_dir))

    # -- logging -----------------------------------------------------------------
    def _make_callbacks(self) -> fmi2CallbackFunctions:
        _LOG_ROUTES[self.name] = self.messages
        return _shared_callbacks()

    def _last_message(self) -> str:
        for status, text in reversed(self.messages):
            if status >= 3:
                return _clean(text)
        return ""

    def _call(self, call: str, fn, *args):
        try:
            return fn(*args)
        except Exception as exc:
            # FMI 2.0: after fmi2Error/fmi2Fatal the instance may not be called again
            # (pythonfmu reports every Python exception as fatal and frees its objects).
            self._failed = True
            detail = self._last_message() or str(exc)
            raise FmuError(self.name, call, self.time, detail) from None

    # -- variables ---------------------------------------------------------------
    def variable(self, name: str):
        """The fmpy ScalarVariable ``name``; KeyError names the FMU and the variable."""
        try:
            return self.variables[name]
        except KeyError:
            raise KeyError(f"{self.name} has no variable '{name}'") from None

    def value_references(self, names: Iterable[str]) -> list[int]:
        return [self.variable(n).valueReference for n in names]

    def names(self, causality: str) -> list[str]:
        """Variable names of one causality, in modelDescription order."""
        return [v.name for v in self.model_description.modelVariables if v.causality == causality]

    def set_values(self, values: Mapping[str, float | int | bool | str]) -> None:
        """Set variables of any type by name (parameters, inputs)."""
        by_type: dict[str, tuple[list[int], list]] = {}
        for name, value in values.items():
            var = self.variable(name)
            vrs, vals = by_type.setdefault(var.type, ([], []))
            vrs.append(var.valueReference)
            vals.append(as_choice(var, value))
        setters = {"Real": self._fmu.setReal, "Integer": self._fmu.setInteger,
                   "Boolean": self._fmu.setBoolean, "String": self._fmu.setString}
        for kind, (vrs, vals) in by_type.items():
            if kind == "Real":
                vals = [float(v) for v in vals]
            elif kind in ("Integer", "Enumeration"):
                kind, vals = "Integer", [int(v) for v in vals]
            elif kind == "Boolean":
                vals = [bool(v) for v in vals]
            else:
                vals = [str(v) for v in vals]
            self._call(f"fmi2Set{kind}", setters[kind], vrs, vals)

    def get_values(self, names: Iterable[str]) -> dict[str, float | int | bool | str]:
        """Read variables of any type by name."""
        result = {}
        getters = {"Real": self._fmu.getReal, "Integer": self._fmu.getInteger,
                   "Enumeration": self._fmu.getInteger, "Boolean": self._fmu.getBoolean,
                   "String": self._fmu.getString}
        for name in names:
            var = self.variable(name)
            value = self._call(f"fmi2Get{var.type}", getters[var.type], [var.valueReference])[0]
            result[name] = value.decode() if isinstance(value, bytes) else value
        return result

    def get_real(self, vrs: list[int]) -> list[float]:
        return self._call("fmi2GetReal", self._fmu.getReal, vrs)

    # -- the exchange of a run: value references and buffers bound once ----------------
    def real_reader(self, vrs: list[int], target: np.ndarray) -> Callable[[], None]:
        """A call that reads the Real variables ``vrs`` into ``target`` (contiguous float64)."""
        return self._bound("fmi2GetReal", vrs, target, np.float64)

    def integer_reader(self, vrs: list[int], target: np.ndarray) -> Callable[[], None]:
        """A call that reads the Integer variables ``vrs`` into ``target`` (contiguous int32)."""
        return self._bound("fmi2GetInteger", vrs, target, np.int32)

    def real_writer(self, vrs: list[int], source: np.ndarray) -> Callable[[], None]:
        """A call that sets the Real variables ``vrs`` from ``source`` (contiguous float64)."""
        return self._bound("fmi2SetReal", vrs, source, np.float64)

    def stepper(self) -> Callable[[float, float], None]:
        """A call ``step(t, h)`` = fmi2DoStep(t, h, noSetFMUStatePriorToCurrentPoint = true)."""
        fn = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)(
            self.function_address("fmi2DoStep"))
        component = self._fmu.component

        def step(t: float, h: float) -> None:
            self.time = t
            if fn(component, t, h, 1) > 1:
                self._raise_failure("fmi2DoStep")

        return step

    def _bound(self, call: str, vrs: list[int], buffer: np.ndarray, dtype) -> Callable[[], None]:
        if buffer.dtype != dtype or not buffer.flags.c_contiguous or len(buffer) != len(vrs):
            raise ValueError(f"{self.name}: {call} needs a contiguous {np.dtype(dtype).name} buffer of {len(vrs)}")
        n = len(vrs)
        refs = (ctypes.c_uint * n)(*vrs)
        fn = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p)(
            self.function_address(call))
        component, address, data = self._fmu.component, ctypes.addressof(refs), buffer.ctypes.data

        def exchange() -> None:
            if fn(component, address, n, data) > 1:
                self._raise_failure(call)

        exchange.keep = (refs, buffer)  # the arrays live as long as the call
        return exchange

    def function_address(self, call: str) -> int:
        """Address of the FMU's function ``call`` (e.g. "fmi2DoStep"), for the bound calls and a
        compiled caller (vscmg/cosim/native_exchange.py); ``handle`` is the instance to pass it."""
        return ctypes.cast(getattr(self._fmu.dll, call), ctypes.c_void_p).value

    @property
    def handle(self) -> int:
        """The fmi2Component of this instance."""
        return self._fmu.component

    def fail(self, call: str, time: float | None) -> None:
        """Raise the FmuError of ``call`` having failed at ``time`` (a compiled caller's report)."""
        self.time = time
        self._raise_failure(call)

    def _raise_failure(self, call: str):
        self._failed = True
        raise FmuError(self.name, call, self.time, self._last_message() or f"{call} returned an error status")

    # -- life cycle ----------------------------------------------------------------
    def initialize(self, start_time: float, stop_time: float | None = None,
                   parameters: Mapping[str, float | int | bool | str] | None = None) -> None:
        """setupExperiment, enter init, apply parameters/start values, exit init."""
        self.enter_initialization_mode(start_time, stop_time)
        if parameters:
            self.set_values(parameters)
        self.exit_initialization_mode()

    def enter_initialization_mode(self, start_time: float, stop_time: float | None = None) -> None:
        """fmi2SetupExperiment, then fmi2EnterInitializationMode (outputs may be read from here on)."""
        self.time = start_time
        self._call("fmi2SetupExperiment", self._fmu.setupExperiment, None, start_time, stop_time)
        self._call("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)

    def exit_initialization_mode(self) -> None:
        self._call("fmi2ExitInitializationMode", self._fmu.exitInitializationMode)

    def do_step(self, time: float, step: float) -> None:
        self.time = time
        self._call("fmi2DoStep", self._fmu.doStep, time, step)

    def close(self) -> None:
        """Terminate (unless a call failed), free the instance and delete its unpacked folder (not a cache entry).

        An instance whose call failed gets only fmi2FreeInstance.  The workbench's FMUs can be
        freed after a failure (they keep the objects pythonfmu would release twice and say so in
        their build configuration; see docs/fmu-exit.md); any other FMU is left allocated after a
        failure, as plain pythonfmu 0.7.0 FMUs crash their host when freed then.
        """
        if self._fmu is None:
            return
        try:
            if not self._failed:
                self._fmu.terminate()
                self._fmu.freeInstance()
            elif self.freeable_after_failure:
                self._fmu.freeInstance()
        except Exception:
            pass
        self._fmu = None
        if _LOG_ROUTES.get(self.name) is self.messages:
            del _LOG_ROUTES[self.name]
        self._remove_unpacked()

    @property
    def from_cache(self) -> bool:
        """Whether the FMU runs from an entry of the user's cache (shared, leased) rather than
        from a folder of its own."""
        return self._lease is not None

    def _remove_unpacked(self) -> None:
        """The instance's own unpacked folder is removed; a cache entry stays for the next (its
        lease released)."""
        if self._lease is not None:
            self._lease.release()
        else:
            shutil.rmtree(self._unzip_dir, ignore_errors=True)

    def __enter__(self) -> Slave:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
