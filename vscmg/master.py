"""Fixed-step co-simulation master for the workbench's SSP (fmpy ``FMU2Slave`` instances).

At each communication point t_k = t0 + k h (never accumulated):

* ``propagate`` (default): components are visited in topological order of the
  declared direct-feedthrough graph (ModelStructure dependencies), so each block's
  outputs at t_k reflect its inputs at t_k.  Commands computed from the
  measurement and reference at t_k are therefore applied over [t_k, t_k + h].
* ``jacobi``: every input is set from the outputs as they were read right after
  the previous step, i.e. without re-evaluating feedthrough at t_k (one step of
  delay per feedthrough block).  The inputs at t0 are consistent (feedthrough
  propagated once), as hosts that step every FMU at once (libcosim, ecos) make them
  in Initialization Mode; fmpy's ``simulate_ssp`` starts its connections at zero.

Then every FMU steps from t_k to t_k + h.  Each FMU gets one batched setReal and
one batched getReal per step; value references are resolved once.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import time as _time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import read_model_description

from .fmi import FmuError, Slave, as_choice
from .metrics import RunMetrics, plant_of
from .recording import CHUNK_ROWS, MemoryRecorder, Recorder
from .ssp import SspError, SystemInfo, check_connections, extract_member, read_parameter_set, read_system

MODES = ("propagate", "jacobi")
MAX_STEPS = 10**9
"""Most communication steps in one run (10^9 steps of the workbench take days)."""
INT32 = (-(2**31), 2**31 - 1)
"""Range of an FMI 2.0 Integer (fmi2Integer is a C int)."""


class ConfigurationError(ValueError):
    """The run cannot start: bad SSP, parameter, replacement or experiment setting."""


class AlgebraicLoopError(ConfigurationError):
    """The direct-feedthrough graph has a cycle."""


class InitializationError(ConfigurationError):
    """An FMU rejected its parameters or start values when it was instantiated or initialised."""


class SimulationError(RuntimeError):
    """An FMU failed during the run; ``result`` holds everything recorded until then."""

    def __init__(self, message: str, result: Result):
        super().__init__(message)
        self.result = result


@dataclass
class Result:
    """Recorded run: a structured array with a ``time`` column and ``Component.variable`` columns."""

    data: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def columns(self) -> tuple[str, ...]:
        return self.data.dtype.names

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    def vector(self, component: str, base: str, indices) -> np.ndarray:
        """Columns ``component.base[i]`` for i in indices, stacked (rows x len(indices))."""
        return np.column_stack([self.data[f"{component}.{base}[{i}]"] for i in indices])


@dataclass
class _Component:
    """One instantiated FMU and what the master exchanges with it."""

    name: str
    slave: Slave
    fmu_path: Path
    outputs: list[str]  # Real outputs first, then Integer/Boolean flags (recorded only)
    n_real: int
    dependencies: dict[str, list[str]]  # output -> inputs it depends on (ModelStructure)
    early_inputs: list[tuple[str, tuple[str, str]]] = field(default_factory=list)  # (input, (src comp, src var))
    late_inputs: list[tuple[str, tuple[str, str]]] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def feedthrough_inputs(self) -> set[str]:
        return {i for inputs in self.dependencies.values() for i in inputs}


ACTIVITY_SLOTS = 2
TIMING_EVERY = 8
"""The FMI calls of every 8th communication point are timed (the time shares per FMU are
estimated from them: a clock around each of the ~21 calls of every point cost ~5 % of a run)."""
CALLS = ("fmi2Instantiate", "initialisation", "fmi2SetReal", "fmi2GetReal", "fmi2DoStep", "fmi2ExitInitializationMode")
"""What a component may be doing when the master records its activity (see Master.activity)."""
CALL_CODES = {name: i for i, name in enumerate(CALLS)}


def activity_code(component_index: int, call: str) -> float:
    """One number for (component, FMI call): the activity slot the master writes before a call."""
    return float(component_index * 8 + CALL_CODES[call])


def decode_activity(code: float) -> tuple[int, str]:
    """(component index, call) of an activity code."""
    index, call = divmod(int(code), 8)
    return index, CALLS[call]


class _Exchange:
    """The bound calls of one component for a run: its outputs are read straight into their
    columns of the master's row; its inputs are gathered from the row and set with one call
    per set (value references and buffers are resolved once, before the first step).

    ``early``: the inputs set before its outputs are read (their sources were read before it:
    propagate mode); ``late``: the inputs set once every output is read (from components read
    after it; in Jacobi mode every input)."""

    def __init__(self, comp: _Component, row: np.ndarray, offset: int, column_of: dict[tuple[str, str], int],
                 jacobi: bool, index: int):
        slave = comp.slave
        self.comp = comp
        self.code_set, self.code_get, self.code_step = (activity_code(index, c) for c in
                                                        ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep"))
        self.read_real = slave.real_reader(slave.value_references(comp.outputs[:comp.n_real]),
                                           row[offset:offset + comp.n_real])
        n_flags = len(comp.outputs) - comp.n_real
        self.flags = np.zeros(n_flags, dtype=np.int32)
        self.read_flags = (slave.integer_reader(slave.value_references(comp.outputs[comp.n_real:]), self.flags)
                           if n_flags else None)
        self.flag_columns = slice(offset + comp.n_real, offset + len(comp.outputs))
        early, late = ([], comp.early_inputs + comp.late_inputs) if jacobi else (comp.early_inputs, comp.late_inputs)
        self.early = self._writer(early, column_of)
        self.late = self._writer(late, column_of)
        self.step = slave.stepper()

    def _writer(self, inputs, column_of):
        if not inputs:
            return None
        columns = np.array([column_of[src] for _, src in inputs], dtype=np.intp)
        buffer = np.zeros(len(inputs))
        write = self.comp.slave.real_writer(self.comp.slave.value_references(i for i, _ in inputs), buffer)
        return columns, buffer, write


def _fmi_version(path: Path) -> str | None:
    """The fmiVersion an FMU's modelDescription.xml declares, or None where it cannot be read."""
    import zipfile

    from .ssp import parse_xml

    try:
        with zipfile.ZipFile(path) as z:
            return parse_xml(z.read("modelDescription.xml"), str(path)).get("fmiVersion")
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def _connector_kind(kind: str) -> str:
    """SSP connector type of an FMI type (an Enumeration travels as an Integer)."""
    return "Integer" if kind == "Enumeration" else kind


def parse_assignments(items: list[str] | None) -> dict[str, str]:
    """``['Controller.k=350', ...]`` -> ``{'Controller.k': '350'}`` with clear errors."""
    result = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigurationError(f"--set '{item}': expected Component.variable=value")
        name, value = item.split("=", 1)
        name = name.strip()
        if "." not in name:
            raise ConfigurationError(f"--set '{item}': expected Component.variable=value")
        result[name] = value.strip()
    return result


def _typed(variable, text, where: str):
    """The value of ``text`` as the FMI type of ``variable``; non-finite Reals and Integers outside
    the C int range are errors (an FMU would wrap or reject them later, less clearly)."""
    kind = variable.type
    invalid = ConfigurationError(f"{where}: '{text}' is not a valid {kind} value")
    if kind == "Real":
        try:
            value = float(text)
        except (TypeError, ValueError):
            raise invalid from None
        if not math.isfinite(value):
            raise ConfigurationError(f"{where}: '{text}' is not a finite Real value")
        return value
    if kind in ("Integer", "Enumeration"):
        try:
            text = as_choice(variable, text)
        except ValueError as exc:
            raise ConfigurationError(f"{where}: {exc}") from None
        try:
            f = float(text)
            value = int(f)
        except (TypeError, ValueError, OverflowError):
            raise invalid from None
        if f != value:
            raise invalid
        if not INT32[0] <= value <= INT32[1]:
            raise ConfigurationError(f"{where}: {text} is outside the range of an FMI Integer "
                                     f"({INT32[0]} .. {INT32[1]})")
        return value
    if kind == "Boolean":
        lowered = str(text).strip().lower()
        if lowered not in ("true", "false", "1", "0"):
            raise invalid
        return lowered in ("true", "1")
    return str(text)


@dataclass(frozen=True)
class Grid:
    """The communication grid of a run: t_k = start + k step, k = 0 .. steps; rows every ``every``."""

    start: float
    stop: float
    step: float
    steps: int
    every: int

    @property
    def rows(self) -> int:
        """Recorded rows: every ``every``-th point and the final point."""
        return self.steps // self.every + 1 + (1 if self.steps % self.every else 0)


def experiment_grid(start: float, stop: float | None, step: float | None,
                    output_interval: float | None = None) -> Grid:
    """Check the experiment settings (one place for every front end) and return the grid."""
    def number(name, value):
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ConfigurationError(f"{name} must be a number of seconds, got {value!r}") from None
        if not math.isfinite(value):
            raise ConfigurationError(f"{name} must be finite, got {value:g}")
        return value

    if stop is None or step is None:
        raise ConfigurationError("stop time and step must be given (the SSP has no defaults)")
    start, stop, step = number("start time", start), number("stop time", stop), number("step", step)
    if step <= 0.0:
        raise ConfigurationError(f"step must be positive, got {step:g}")
    if stop <= start:
        raise ConfigurationError(f"stop time {stop:g} must be after the start time {start:g}")
    ratio = (stop - start) / step
    if ratio > MAX_STEPS:
        raise ConfigurationError(f"a step of {step:g} s from {start:g} to {stop:g} s is {ratio:.3g} communication "
                                 f"steps; at most {MAX_STEPS:.0e} are supported")
    steps = int(round(ratio))
    if abs(start + steps * step - stop) > 1e-9 * max(1.0, abs(stop)):
        raise ConfigurationError(f"stop time {stop:g} is not a whole number of steps of {step:g}")
    if start + step == start or stop - step == stop:
        raise ConfigurationError(f"step {step:g} s is below the resolution of the times {start:g} .. {stop:g} s")
    every = 1
    if output_interval is not None:
        interval = number("output interval", output_interval)
        every = int(round(interval / step)) if interval > 0 else 0
        if every < 1 or abs(every * step - interval) > 1e-9 * interval:
            raise ConfigurationError(
                f"output interval {interval:g} must be a positive multiple of the step {step:g}")
    return Grid(start, stop, step, steps, every)


class Master:
    """Load an SSP, apply a parameter set and overrides, and run it with a fixed step."""

    def __init__(
        self,
        ssp: str | Path = "system.ssp",
        parameter_set: str | None = None,
        overrides: Mapping[str, object] | None = None,
        replace: Mapping[str, str | Path] | None = None,
    ):
        self.components: dict[str, _Component] = {}
        self.activity = np.zeros(ACTIVITY_SLOTS)
        """[time of the current point, activity code of the call under way (activity_code)]; a
        supervisor (vscmg.supervisor) puts it in memory it shares with the process running this."""
        self._row: np.ndarray | None = None
        self._visiting: list[str] = []
        self._ran = False
        self._workdir: Path | None = None
        try:
            self.system: SystemInfo = read_system(ssp, parameter_set)
        except SspError as exc:
            raise ConfigurationError(str(exc)) from None
        self.parameter_set_name = parameter_set or self.system.default_parameter_set
        self.overrides = {str(k): v for k, v in (overrides or {}).items()}
        self.replacements = {name: str(Path(p).resolve()) for name, p in (replace or {}).items()}
        # (destination component, input) -> (source component, output), one entry per connection
        self._sources = {(dc, di): (sc_, so) for sc_, so, dc, di in self.system.connections}
        self._workdir = Path(tempfile.mkdtemp(prefix="vscmg_ssp_"))
        try:
            fmu_paths = {}
            for name, info in self.system.components.items():
                if name in (replace or {}):
                    continue
                try:
                    fmu_paths[name] = extract_member(self.system.path, info.source, self._workdir)
                except SspError as exc:
                    raise ConfigurationError(str(exc)) from None
            self.descriptions = {name: self._describe(name, path) for name, path in fmu_paths.items()}
            for name, path in (replace or {}).items():
                fmu_paths[name] = self._check_replacement(name, Path(path))
            self.fmu_paths = {name: fmu_paths[name] for name in self.system.components}
            variables = {name: {v.name: v.causality for v in md.modelVariables}
                         for name, md in self.descriptions.items()}
            try:
                check_connections(self.system.path, self.system.components, self.system.connections, variables)
            except SspError as exc:
                raise ConfigurationError(str(exc)) from None
            self.parameters = self._collect_parameters(self.overrides)
        except BaseException:
            self.close()
            raise

    @property
    def workdir(self) -> Path:
        """The folder the system's FMUs are extracted into (removed by ``close``)."""
        return self._workdir

    def _describe(self, name: str, path: Path, origin: str | None = None):
        """The modelDescription of component ``name``'s FMU, or a ConfigurationError naming it."""
        where = origin or f"component {name} ('{self.system.components[name].source}' in '{self.system.path}')"
        version = _fmi_version(path)
        if version not in (None, "2.0"):
            raise ConfigurationError(f"{where}: an FMI {version} FMU; the workbench runs FMI 2.0 co-simulation FMUs "
                                     "(not FMI 1.0 or 3.0)")
        try:
            md = read_model_description(str(path), validate=False)
        except Exception as exc:  # fmpy raises several types for a corrupt archive
            raise ConfigurationError(f"{where}: not a readable FMU ({type(exc).__name__}: {exc})") from None
        if md.coSimulation is None:
            raise ConfigurationError(f"{where}: the FMU does not support co-simulation")
        return md

    # -- configuration checks ----------------------------------------------------------
    def _check_replacement(self, name: str, path: Path) -> Path:
        if name not in self.system.components:
            raise ConfigurationError(
                f"--replace {name}=...: the system has no component '{name}' "
                f"(components: {', '.join(self.system.components)})")
        if not path.is_file():
            raise ConfigurationError(f"--replace {name}={path}: file not found")
        md = self._describe(name, path, f"--replace {name}={path}")
        variables = {v.name: v for v in md.modelVariables}
        expected_types = {c: _connector_kind(t) for c, (_, t) in self.system.components[name].connectors.items()}
        problems = []
        # what the diagram uses: every connected connector (parameters are checked when a set or
        # --set binds them, so a replacement need not have parameters nobody sets)
        used = {c for a, ca, b, cb in self.system.connections for comp, c in ((a, ca), (b, cb)) if comp == name}
        connectors = sorted((item for item in self.system.components[name].connectors.items() if item[0] in used),
                            key=lambda item: item[0])
        for connector, (kind, _) in connectors:
            v = variables.get(connector)
            if v is None:
                problems.append(f"missing {kind} '{connector}'")
                continue
            if v.causality != kind:
                problems.append(f"'{connector}' is {v.causality}, the system needs {kind}")
            want = expected_types.get(connector)
            if want and _connector_kind(v.type) != want:
                problems.append(f"'{connector}' is {v.type}, the system needs {want}")
        if problems:
            shown = "; ".join(problems[:8]) + (f"; and {len(problems) - 8} more" if len(problems) > 8 else "")
            raise ConfigurationError(f"--replace {name}={path}: incompatible with component {name}: {shown}")
        self.descriptions[name] = md
        return path

    def _collect_parameters(self, overrides) -> dict[str, dict[str, object]]:
        variables = {name: {v.name: v for v in md.modelVariables} for name, md in self.descriptions.items()}
        values: dict[str, dict[str, object]] = {name: {} for name in self.system.components}

        def assign(full: str, text, origin: str, allowed=("parameter",)):
            comp, _, var = full.partition(".")
            if comp not in variables:
                raise ConfigurationError(f"{origin} '{full}': no component '{comp}' "
                                         f"(components: {', '.join(variables)})")
            v = variables[comp].get(var)
            if v is None:
                raise ConfigurationError(f"{origin} '{full}': {comp} has no variable '{var}'")
            if v.causality not in allowed:
                raise ConfigurationError(f"{origin} '{full}': {comp}.{var} is an {v.causality}, not a parameter")
            values[comp][var] = _typed(v, text, f"{origin} '{full}'")

        if self.parameter_set_name is not None:
            try:
                entries = read_parameter_set(self.system, self.parameter_set_name)
            except SspError as exc:
                raise ConfigurationError(str(exc)) from None
            for full, _, text in entries:
                assign(full, text, f"parameter set '{self.parameter_set_name}'")
        for full, text in overrides.items():
            assign(full, text, "--set")
        return values

    @property
    def unit_count(self) -> int | None:
        """Number of VSCMG units of the plant (from its gamma outputs), if there is a plant."""
        md = self.descriptions.get(self.plant) if self.plant else None
        if md is None:
            return None
        return sum(1 for v in md.modelVariables if v.causality == "output" and v.name.startswith("gamma["))

    # -- graph ---------------------------------------------------------------------
    def _schedule(self) -> list[str]:
        """Component order for propagation; raises AlgebraicLoopError on a feedthrough cycle."""
        sources = self._sources
        # variable-level graph: (comp, output) -> outputs depending on it through a connection
        deps: dict[tuple[str, str], set[tuple[str, str]]] = {}
        for name, comp in self.components.items():
            for out, inputs in comp.dependencies.items():
                node = (name, out)
                deps.setdefault(node, set())
                for i in inputs:
                    if (name, i) in sources:
                        deps[node].add(sources[(name, i)])
        self._check_cycles(deps)
        edges = {name: set() for name in self.components}
        for (dc, di), (sc_, _) in sources.items():
            if di in self.components[dc].feedthrough_inputs and sc_ != dc:
                edges[dc].add(sc_)
        order, done, active = [], set(), []

        def visit(n):
            if n in done:
                return
            if n in active:
                cycle = active[active.index(n):] + [n]
                raise AlgebraicLoopError(
                    "components form a direct-feedthrough cycle that this master cannot order: "
                    + " -> ".join(cycle))
            active.append(n)
            for m in sorted(edges[n]):
                visit(m)
            active.pop()
            done.add(n)
            order.append(n)

        for name in self.components:
            visit(name)
        return order

    @staticmethod
    def _check_cycles(deps):
        state: dict[tuple[str, str], int] = {}
        stack: list[tuple[str, str]] = []

        def dfs(node):
            state[node] = 1
            stack.append(node)
            for nxt in deps.get(node, ()):
                if state.get(nxt) == 1:
                    loop = stack[stack.index(nxt):] + [nxt]
                    comps = sorted({c for c, _ in loop})
                    raise AlgebraicLoopError(
                        f"algebraic loop through {', '.join(comps)}: "
                        + " -> ".join(f"{c}.{v}" for c, v in reversed(loop)))
                if state.get(nxt) is None:
                    dfs(nxt)
            stack.pop()
            state[node] = 2

        for node in list(deps):
            if state.get(node) is None:
                dfs(node)

    # -- run -----------------------------------------------------------------------
    def run(
        self,
        stop_time: float | None = None,
        step: float | None = None,
        start_time: float = 0.0,
        output_interval: float | None = None,
        mode: str = "propagate",
        progress: Callable[[float, float], None] | None = None,
        recorder: Recorder | None = None,
        should_stop: Callable[[], bool] | None = None,
    ) -> Result:
        """Simulate; returns the Result or raises SimulationError carrying the partial Result.

        ``recorder`` receives the recorded rows (default: in memory); ``should_stop`` is polled
        at every communication point: when it returns true the run records that point and
        stops, with ``meta["interrupted"] = True``.  Input problems (settings, parameters an
        FMU rejects at initialisation) raise ConfigurationError before any step.
        """
        try:
            grid = self.grid(stop_time, step, start_time, output_interval)
            if mode not in MODES:
                raise ConfigurationError(f"mode must be one of {', '.join(MODES)}, got '{mode}'")
            if self._ran:
                raise ConfigurationError("a Master runs once (its FMUs are freed afterwards); create a new one")
            self._ran = True
            return self._run(grid, mode, progress, recorder or MemoryRecorder(), should_stop)
        finally:
            self.close()

    def grid(self, stop_time: float | None = None, step: float | None = None, start_time: float = 0.0,
             output_interval: float | None = None) -> Grid:
        """The checked communication grid of a run; stop time, step and (where it is a multiple of
        the step) the output interval default to the SSP's."""
        step = self.system.step if step is None else step
        if output_interval is None and self.system.output_interval and step:
            ratio = self.system.output_interval / float(step)
            if round(ratio) >= 1 and abs(ratio - round(ratio)) < 1e-9 * ratio:
                output_interval = self.system.output_interval
        return experiment_grid(start_time, self.system.stop_time if stop_time is None else stop_time, step,
                               output_interval)

    def _run(self, grid: Grid, mode: str, progress, recorder: Recorder, should_stop) -> Result:
        wall0 = _time.perf_counter()
        order = self._instantiate(grid.start, grid.stop)
        columns = ["time"] + [f"{name}.{out}" for name in order for out in self.components[name].outputs]
        row = np.zeros(len(columns))  # time, then every component's outputs: what the FMUs read into
        exchanges = self._bind(order, row, jacobi=mode == "jacobi")
        # the same slots as a memoryview: an element store costs half of numpy's, ~45 a point
        self._activity_slots = self.activity.data if isinstance(self.activity, np.ndarray) else self.activity
        initial = self._bind(order, row, jacobi=False) if mode == "jacobi" else exchanges  # consistent at t0
        self._start(initial, grid.start, jacobi=mode == "jacobi")
        try:
            recorder.open(columns, grid.rows)
        except (MemoryError, OSError) as exc:
            raise ConfigurationError(str(exc)) from None
        lag = self._power_lag(mode)
        metrics = RunMetrics(columns, grid.step, lag, self.power_command)
        # every communication point goes through ``points`` (the metrics see all of them); the
        # recorded ones (every ``every``-th, the last, an interrupted one) go on to the recorder
        points = np.empty((min(CHUNK_ROWS, grid.steps + 1), len(columns)))
        recorded = np.zeros(len(points), dtype=bool)
        filled = 0

        streaming = recorder.streaming  # each recorded row handed over at once (it survives a crash)

        def flush():
            if filled:
                metrics.update_rows(points[:filled])
                if not streaming:
                    recorder.append(points[:filled][recorded[:filled]])

        error: FmuError | None = None
        interrupted = False
        t, h, clock, activity = grid.start, grid.step, _time.perf_counter, self._activity_slots
        k = 0
        try:
            for k in range(grid.steps + 1):
                t = grid.start + k * h
                activity[0] = t
                timed = k % TIMING_EVERY == 0
                if timed:
                    self._exchange(exchanges if k else initial)
                else:
                    self._exchange_untimed(exchanges)
                row[0] = t
                points[filled] = row
                interrupted = should_stop is not None and should_stop()
                last = k == grid.steps or interrupted
                recorded[filled] = last or k % grid.every == 0
                if streaming and recorded[filled]:
                    recorder.append(points[filled:filled + 1])
                filled += 1
                if filled == len(points):
                    flush()
                    filled = 0
                if last:
                    break
                if timed:
                    for ex in exchanges:
                        activity[1] = ex.code_step
                        t0 = clock()
                        ex.step(t, h)
                        ex.comp.seconds += clock() - t0
                else:
                    for ex in exchanges:
                        activity[1] = ex.code_step
                        ex.step(t, h)
                if progress is not None:
                    progress(t + h - grid.start, grid.stop - grid.start)
        except FmuError as exc:
            error = exc
        finally:
            flush()
            wall = _time.perf_counter() - wall0
            timed_points = k // TIMING_EVERY + 1  # the points 0, TIMING_EVERY, ... up to k
            scale = (k + 1) / timed_points
            timings = {name: c.seconds * scale for name, c in self.components.items()}
            self.close()
        data = recorder.close()
        figures, warnings = metrics.summary()
        meta = self.run_meta(grid, mode)
        meta.update({
            "steps_done": k, "wall_time_s": wall, "fmu_time_s": timings, "master_time_s": wall - sum(timings.values()),
            "completed": error is None and not interrupted, "interrupted": interrupted,
            "end_time": t if error is None else error.time, "metrics": figures, "warnings": warnings,
        })
        result = Result(data, meta)
        if error is not None:
            meta["error"] = str(error)
            raise SimulationError(str(error), result)
        return result

    def run_meta(self, grid: Grid, mode: str) -> dict:
        """What a run's metadata says of its set-up (the run adds how it went)."""
        return {
            "ssp": str(self.system.path.resolve()), "parameter_set": self.parameter_set_name, "mode": mode,
            "start_time": grid.start, "stop_time": grid.stop, "step": grid.step,
            "output_interval": grid.every * grid.step, "units": self.unit_count, "overrides": self.overrides,
            "power_command": self.power_command, "structure": self.system.structure,
            "replacements": self.replacements, "components": self._component_sources(),
            "parameters": {f"{c}.{k}": v for c, vals in self.parameters.items() for k, v in vals.items()},
        }

    def _component_sources(self) -> dict[str, str]:
        """Where each component's FMU comes from, as paths that still exist after the run."""
        archive = self.system.path.resolve()
        return {name: self.replacements.get(name, f"{archive}!/{self.system.components[name].source}")
                for name in self.system.components}

    @property
    def plant(self) -> str | None:
        """The component playing the plant (``metrics.plant_of`` over the components' outputs), or None."""
        return plant_of((f"{name}.{v.name}" for name, md in self.descriptions.items() for v in md.modelVariables
                         if v.causality == "output"), default=None)

    @property
    def power_command(self) -> str | None:
        """``Component.output`` that drives the Controller's P_ref (the power the wheels are to
        track: Reference.P_ref, or PowerSystem.P_ref in the power-bus system), or None."""
        for name, md in self.descriptions.items():
            if md.modelName == "Controller" and (name, "P_ref") in self._sources:
                return ".".join(self._sources[(name, "P_ref")])
        return None

    def _power_lag(self, mode: str) -> int | None:
        """Steps between the power command and the plant's P_W it commands (see vscmg.metrics), or None."""
        plant = self.plant
        if self.power_command is None or plant not in self.components:
            return None
        start = tuple(self.power_command.split(".", 1))
        best: dict[tuple[str, str], int] = {start: 0}
        frontier = [start]
        while frontier:
            node = frontier.pop(0)
            for (dc, di), src in self._sources.items():
                if src != node:
                    continue
                if dc == plant:
                    return 1 + best[node]
                extra = 1 if mode == "jacobi" else 0
                for out, inputs in self.components[dc].dependencies.items():
                    nxt = (dc, out)
                    if di in inputs and nxt not in best:
                        best[nxt] = best[node] + extra
                        frontier.append(nxt)
        return None

    def _instantiate(self, start_time: float, stop_time: float) -> list[str]:
        """Instantiate and initialise every FMU, resolve the exchange; returns the visiting order.

        An FMU that fails here rejected its parameters or start values: InitializationError.
        """
        sources = self._sources
        for index, (name, path) in enumerate(self.fmu_paths.items()):
            self.activity[1] = activity_code(index, "fmi2Instantiate")
            try:
                slave = Slave(path, instance_name=name, model_description=self.descriptions.get(name))
            except (FmuError, OSError, ValueError) as exc:
                raise InitializationError(_initialization_message(name, exc)) from None
            md = slave.model_description
            # an output without a dependencies attribute depends on every input (the FMI default)
            all_inputs = slave.names("input")
            deps = {u.variable.name: all_inputs if u.dependencies is None else [d.name for d in u.dependencies]
                    for u in md.outputs}
            # Real outputs first (exchanged with one getReal), then Integer/Boolean flags (recorded only)
            outputs = [u.variable.name for u in md.outputs if u.variable.type == "Real"]
            comp_flags = [u.variable.name for u in md.outputs if u.variable.type in ("Integer", "Enumeration",
                                                                                      "Boolean")]
            comp = _Component(name, slave, path, outputs + comp_flags, len(outputs), deps)
            self.components[name] = comp
            self.activity[1] = activity_code(index, "initialisation")
            try:  # Initialization Mode until every input is set (_start)
                slave.enter_initialization_mode(start_time, stop_time)
                if self.parameters.get(name):
                    slave.set_values(self.parameters[name])
            except FmuError as exc:
                raise InitializationError(_initialization_message(name, exc)) from None
        for (dc, di), (sc_, so) in sources.items():
            if so not in self.components[sc_].outputs[:self.components[sc_].n_real]:
                raise ConfigurationError(f"connection {sc_}.{so} -> {dc}.{di}: {sc_}.{so} is not a Real output "
                                         "(only Real signals are exchanged)")
        order = self._schedule()
        self._visiting = self._visiting_order(order)
        position = {name: i for i, name in enumerate(self._visiting)}
        for name, comp in self.components.items():
            for inp in comp.slave.names("input"):
                src = sources.get((name, inp))
                if src is None:
                    continue
                (comp.early_inputs if position[src[0]] < position[name] else comp.late_inputs).append((inp, src))
        return order

    def _visiting_order(self, order: list[str]) -> list[str]:
        """The order the components are visited in at each point: those without direct
        feedthrough first (their outputs at t_k depend on no input, so they can be read before
        any input is set), then the others in ``order``.  Every input whose source is visited
        earlier is set with the block's other early inputs in one call; the Plant, visited
        first, gets all of its inputs in the late pass: one call per block either way."""
        free = [name for name in order if not self.components[name].feedthrough_inputs]
        return free + [name for name in order if name not in free]

    def _bind(self, order: list[str], row: np.ndarray, jacobi: bool) -> list[_Exchange]:
        """Each component's exchange on ``row`` (columns: time, then the outputs in ``order``),
        in the visiting order."""
        column_of, offset, offsets = {}, 1, {}
        for name in order:
            comp = self.components[name]
            offsets[name] = offset
            for i, out in enumerate(comp.outputs):
                column_of[(name, out)] = offset + i
            offset += len(comp.outputs)
        self._row = row
        index = {name: i for i, name in enumerate(self.system.components)}
        return [_Exchange(self.components[name], row, offsets[name], column_of, jacobi, index[name])
                for name in self._visiting]

    @staticmethod
    def _read(ex: _Exchange, row: np.ndarray, clock=_time.perf_counter) -> None:
        """The component's outputs into their columns of ``row`` (its time: the FMI calls)."""
        t0 = clock()
        ex.read_real()
        if ex.read_flags is not None:
            ex.read_flags()
            ex.comp.seconds += clock() - t0
            row[ex.flag_columns] = ex.flags
        else:
            ex.comp.seconds += clock() - t0

    @staticmethod
    def _write(ex: _Exchange, writer, row: np.ndarray, clock=_time.perf_counter) -> None:
        """One of the component's input sets from ``row`` (gathered, then set with one call)."""
        columns, buffer, write = writer
        row.take(columns, out=buffer)
        t0 = clock()
        write()
        ex.comp.seconds += clock() - t0

    def _start(self, exchanges: list[_Exchange], start: float, jacobi: bool) -> None:
        """The exchange at the start time, in Initialization Mode (FMI 2.0: inputs are set before
        fmi2ExitInitializationMode), then every FMU leaves it.  Propagation: once, in the visiting
        order.  Jacobi: to a fixed point, as libcosim and ecos do, so that an output whose initial
        value follows inputs set after it was read (the Plant's power and torques at t0, fed back
        through the PowerSystem) is read again (at most one pass per component).  A failure here
        is an FMU rejecting its parameters or start values: InitializationError."""
        self.activity[0] = start
        try:
            self._exchange(exchanges)
            for _ in range(len(exchanges) if jacobi else 0):
                before = self._row.copy()
                self._exchange(exchanges)
                if np.array_equal(before, self._row):
                    break
            for index, name in enumerate(self.components):
                self.activity[1] = activity_code(index, "fmi2ExitInitializationMode")
                self.components[name].slave.exit_initialization_mode()
        except FmuError as exc:
            if exc.call != "fmi2ExitInitializationMode":  # an exchange call: say when it was made
                exc = FmuError(exc.component, f"{exc.call} in Initialization Mode", exc.time, exc.detail)
            raise InitializationError(_initialization_message(exc.component, exc)) from None

    def _exchange(self, exchanges: list[_Exchange]) -> None:
        """One communication point: each component's early inputs, then its outputs, in the
        visiting order; then every late input (see _Exchange and the module docstring); each
        component's FMI calls timed."""
        row, read, write, activity = self._row, self._read, self._write, self.activity
        for ex in exchanges:
            if ex.early is not None:
                activity[1] = ex.code_set
                write(ex, ex.early, row)
            activity[1] = ex.code_get
            read(ex, row)
        for ex in exchanges:
            if ex.late is not None:
                activity[1] = ex.code_set
                write(ex, ex.late, row)

    def _exchange_untimed(self, exchanges: list[_Exchange]) -> None:
        """The same exchange without the clock (the points between two timed ones)."""
        row, activity = self._row, self._activity_slots
        for ex in exchanges:
            early = ex.early
            if early is not None:
                activity[1] = ex.code_set
                row.take(early[0], out=early[1])
                early[2]()
            activity[1] = ex.code_get
            ex.read_real()
            if ex.read_flags is not None:
                ex.read_flags()
                row[ex.flag_columns] = ex.flags
        for ex in exchanges:
            late = ex.late
            if late is not None:
                activity[1] = ex.code_set
                row.take(late[0], out=late[1])
                late[2]()

    def close(self) -> None:
        """Free every FMU instance and delete the extracted archive (safe to call again)."""
        for comp in self.components.values():
            comp.slave.close()
        if self._workdir is not None:
            shutil.rmtree(self._workdir, ignore_errors=True)
            self._workdir = None

    def __del__(self):
        workdir = getattr(self, "_workdir", None)
        if workdir is not None and os.path.isdir(workdir):
            shutil.rmtree(workdir, ignore_errors=True)


def _initialization_message(component: str, exc: Exception) -> str:
    """One line for an FMU that failed while it was set up: the FMU's own words, named once."""
    detail = exc.detail if isinstance(exc, FmuError) else str(exc)
    call = f" ({exc.call})" if isinstance(exc, FmuError) else ""
    detail = " ".join(detail.split())  # one line
    if detail.startswith(component + ": "):
        detail = detail[len(component) + 2:]
    return f"{component} rejected its set-up{call}: {detail}"


def run(
    ssp: str | Path = "system.ssp",
    parameters: str | None = None,
    set: Mapping[str, object] | list[str] | None = None,  # noqa: A002 - mirrors the CLI flag
    stop: float | None = None,
    step: float | None = None,
    replace: Mapping[str, str | Path] | None = None,
    output_interval: float | None = None,
    mode: str = "propagate",
    progress: Callable[[float, float], None] | None = None,
) -> Result:
    """Run the system once and return the Result (raises SimulationError with partial results)."""
    overrides = parse_assignments(set) if isinstance(set, list) else dict(set or {})
    master = Master(ssp, parameters, overrides, replace)
    return master.run(stop_time=stop, step=step, output_interval=output_interval, mode=mode, progress=progress)
