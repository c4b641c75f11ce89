"""Fixed-step co-simulation master for the workbench's SSP (fmpy ``FMU2Slave`` instances).

At each communication point t_k = t0 + k h (never accumulated):

* ``propagate`` (default): components are visited in topological order of the
  declared direct-feedthrough graph (ModelStructure dependencies), so each block's
  outputs at t_k reflect its inputs at t_k.  Commands computed from the
  measurement and reference at t_k are therefore applied over [t_k, t_k + h].
* ``jacobi``: every input is set from the outputs as they were read right after
  the previous step, i.e. without re-evaluating feedthrough at t_k (one step of
  delay per feedthrough block, like fmpy's ``simulate_ssp``).

Then every FMU steps from t_k to t_k + h.  Each FMU gets one batched setReal and
one batched getReal per step; value references are resolved once.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time as _time
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import read_model_description

from .fmi import FmuError, Slave
from .ssp import SspError, SystemInfo, read_parameter_set, read_system

MODES = ("propagate", "jacobi")


class ConfigurationError(ValueError):
    """The run cannot start: bad SSP, parameter, replacement or experiment setting."""


class AlgebraicLoopError(ConfigurationError):
    """The direct-feedthrough graph has a cycle."""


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
    output_vrs: list[int] = field(default_factory=list)  # the Real outputs
    flag_vrs: list[int] = field(default_factory=list)
    index: dict[str, int] = field(default_factory=dict)  # output -> position in the values read
    early_inputs: list[tuple[str, tuple[str, str]]] = field(default_factory=list)  # (input, (src comp, src var))
    late_inputs: list[tuple[str, tuple[str, str]]] = field(default_factory=list)
    early_vrs: list[int] = field(default_factory=list)
    late_vrs: list[int] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def feedthrough_inputs(self) -> set[str]:
        return {i for inputs in self.dependencies.values() for i in inputs}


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
    kind = variable.type
    try:
        if kind == "Real":
            return float(text)
        if kind in ("Integer", "Enumeration"):
            f = float(text)
            if f != int(f):
                raise ValueError
            return int(f)
        if kind == "Boolean":
            lowered = str(text).strip().lower()
            if lowered not in ("true", "false", "1", "0"):
                raise ValueError
            return lowered in ("true", "1")
        return str(text)
    except ValueError:
        raise ConfigurationError(f"{where}: '{text}' is not a valid {kind} value") from None


class Master:
    """Load an SSP, apply a parameter set and overrides, and run it with a fixed step."""

    def __init__(
        self,
        ssp: str | Path = "system.ssp",
        parameter_set: str | None = None,
        overrides: Mapping[str, object] | None = None,
        replace: Mapping[str, str | Path] | None = None,
    ):
        try:
            self.system: SystemInfo = read_system(ssp)
        except SspError as exc:
            raise ConfigurationError(str(exc)) from None
        self.parameter_set_name = parameter_set or self.system.default_parameter_set
        # (destination component, input) -> (source component, output), one entry per connection
        self._sources = {(dc, di): (sc_, so) for sc_, so, dc, di in self.system.connections}
        self._workdir = Path(tempfile.mkdtemp(prefix="vscmg_ssp_"))
        self.components: dict[str, _Component] = {}
        self._ran = False
        try:
            with zipfile.ZipFile(self.system.path) as z:
                z.extractall(self._workdir)
            fmu_paths = {name: self._workdir / info.source for name, info in self.system.components.items()}
            for name, path in (replace or {}).items():
                fmu_paths[name] = self._check_replacement(name, Path(path))
            self.parameters = self._collect_parameters(fmu_paths, overrides or {})
            self.fmu_paths = fmu_paths
        except BaseException:
            shutil.rmtree(self._workdir, ignore_errors=True)
            raise

    # -- configuration checks ----------------------------------------------------------
    def _check_replacement(self, name: str, path: Path) -> Path:
        if name not in self.system.components:
            raise ConfigurationError(
                f"--replace {name}=...: the system has no component '{name}' "
                f"(components: {', '.join(self.system.components)})")
        if not path.is_file():
            raise ConfigurationError(f"--replace {name}={path}: file not found")
        try:
            md = read_model_description(str(path), validate=False)
        except Exception as exc:
            raise ConfigurationError(f"--replace {name}={path}: not a readable FMU ({exc})") from None
        if md.coSimulation is None:
            raise ConfigurationError(f"--replace {name}={path}: the FMU does not support co-simulation")
        variables = {v.name: v for v in md.modelVariables}
        expected_types = self._declared_types(name)
        problems = []
        connectors = sorted(self.system.components[name].connectors.items(),
                            key=lambda item: item[1][0] == "parameter")  # signals first, then parameters
        for connector, (kind, _) in connectors:
            v = variables.get(connector)
            if v is None:
                problems.append(f"missing {kind} '{connector}'")
                continue
            if v.causality != kind:
                problems.append(f"'{connector}' is {v.causality}, the system needs {kind}")
            want = expected_types.get(connector)
            if want and v.type != want:
                problems.append(f"'{connector}' is {v.type}, the system needs {want}")
        if problems:
            shown = "; ".join(problems[:8]) + (f"; and {len(problems) - 8} more" if len(problems) > 8 else "")
            raise ConfigurationError(f"--replace {name}={path}: incompatible with component {name}: {shown}")
        return path

    def _declared_types(self, name: str) -> dict[str, str]:
        """Connector types of the original FMU of ``name`` (the SSD's ssc:* types match them)."""
        md = read_model_description(str(self._workdir / self.system.components[name].source), validate=False)
        return {v.name: v.type for v in md.modelVariables}

    def _collect_parameters(self, fmu_paths, overrides) -> dict[str, dict[str, object]]:
        descriptions = {name: read_model_description(str(p), validate=False) for name, p in fmu_paths.items()}
        variables = {name: {v.name: v for v in md.modelVariables} for name, md in descriptions.items()}
        values: dict[str, dict[str, object]] = {name: {} for name in fmu_paths}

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
    ) -> Result:
        """Simulate; returns the Result or raises SimulationError carrying the partial Result."""
        stop_time = self.system.stop_time if stop_time is None else float(stop_time)
        step = self.system.step if step is None else float(step)
        if stop_time is None or step is None:
            raise ConfigurationError("stop time and step must be given (the SSP has no defaults)")
        if not np.isfinite(step) or step <= 0.0:
            raise ConfigurationError(f"step must be positive, got {step:g}")
        if not np.isfinite(stop_time) or stop_time <= start_time:
            raise ConfigurationError(f"stop time {stop_time:g} must be after the start time {start_time:g}")
        if mode not in MODES:
            raise ConfigurationError(f"mode must be one of {', '.join(MODES)}, got '{mode}'")
        n_steps = int(round((stop_time - start_time) / step))
        if abs(start_time + n_steps * step - stop_time) > 1e-9 * max(1.0, abs(stop_time)):
            raise ConfigurationError(f"stop time {stop_time:g} is not a whole number of steps of {step:g}")
        every = 1
        if output_interval is not None:
            every = int(round(output_interval / step))
            if every < 1 or abs(every * step - output_interval) > 1e-9 * output_interval:
                raise ConfigurationError(
                    f"output interval {output_interval:g} must be a positive multiple of the step {step:g}")
        if self._ran:
            raise ConfigurationError("a Master runs once (its FMUs are freed afterwards); create a new one")
        self._ran = True
        wall0 = _time.perf_counter()
        try:
            order = self._instantiate(start_time, stop_time)
        except BaseException:
            self.close()
            raise
        columns = ["time"] + [f"{name}.{out}" for name in order for out in self.components[name].outputs]
        rows = n_steps // every + 1
        table = np.full((rows, len(columns)), np.nan)
        values = {name: [] for name in self.components}
        recorded = 0
        error: FmuError | None = None
        t = start_time
        try:
            for k in range(n_steps + 1):
                t = start_time + k * step
                if mode == "propagate":
                    self._propagate(order, values)
                else:
                    self._jacobi(order, values)
                if k % every == 0:
                    row = table[recorded]
                    row[0] = t
                    col = 1
                    for name in order:
                        v = values[name]
                        row[col:col + len(v)] = v
                        col += len(v)
                    recorded += 1
                if k == n_steps:
                    break
                for name in order:
                    comp = self.components[name]
                    t0 = _time.perf_counter()
                    comp.slave.do_step(t, step)
                    comp.seconds += _time.perf_counter() - t0
                if progress is not None:
                    progress(t + step - start_time, stop_time - start_time)
        except FmuError as exc:
            error = exc
        finally:
            wall = _time.perf_counter() - wall0
            timings = {name: c.seconds for name, c in self.components.items()}
            self.close()
        dtype = np.dtype([(c, np.float64) for c in columns])
        data = np.rec.fromarrays(table[:recorded].T, dtype=dtype).view(np.ndarray)
        meta = {
            "ssp": str(self.system.path), "parameter_set": self.parameter_set_name, "mode": mode,
            "start_time": start_time, "stop_time": stop_time, "step": step, "output_interval": every * step,
            "components": {name: str(c.fmu_path) for name, c in self.components.items()},
            "wall_time_s": wall, "fmu_time_s": timings, "master_time_s": wall - sum(timings.values()),
            "completed": error is None, "end_time": t if error is None else error.time,
            "parameters": {f"{c}.{k}": v for c, vals in self.parameters.items() for k, v in vals.items()},
        }
        result = Result(data, meta)
        if error is not None:
            meta["error"] = str(error)
            raise SimulationError(str(error), result)
        return result

    def _instantiate(self, start_time: float, stop_time: float) -> list[str]:
        """Instantiate and initialise every FMU, resolve the exchange; returns the visiting order."""
        sources = self._sources
        for name, path in self.fmu_paths.items():
            slave = Slave(path, instance_name=name)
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
            slave.initialize(start_time, stop_time, self.parameters.get(name))
        for (dc, di), (sc_, so) in sources.items():
            if so not in self.components[sc_].outputs:
                raise ConfigurationError(f"connection {sc_}.{so} -> {dc}.{di}: {sc_} has no output '{so}'")
        order = self._schedule()
        position = {name: i for i, name in enumerate(order)}
        for name, comp in self.components.items():
            for inp in comp.slave.names("input"):
                src = sources.get((name, inp))
                if src is None:
                    continue
                (comp.early_inputs if position[src[0]] < position[name] else comp.late_inputs).append((inp, src))
            comp.early_vrs = comp.slave.value_references(i for i, _ in comp.early_inputs)
            comp.late_vrs = comp.slave.value_references(i for i, _ in comp.late_inputs)
            comp.output_vrs = comp.slave.value_references(comp.outputs[:comp.n_real])
            comp.flag_vrs = comp.slave.value_references(comp.outputs[comp.n_real:])
            comp.index = {out: i for i, out in enumerate(comp.outputs)}
        return order

    def _read(self, comp: _Component, values) -> None:
        t0 = _time.perf_counter()
        v = comp.slave.get_real(comp.output_vrs) if comp.output_vrs else []
        if comp.flag_vrs:
            v = list(v) + [float(x) for x in comp.slave.get_integer(comp.flag_vrs)]
        values[comp.name] = v
        comp.seconds += _time.perf_counter() - t0

    def _write(self, comp: _Component, vrs, inputs, values) -> None:
        if not vrs:
            return
        data = [values[src][self.components[src].index[out]] for _, (src, out) in inputs]
        t0 = _time.perf_counter()
        comp.slave.set_real(vrs, data)
        comp.seconds += _time.perf_counter() - t0

    def _propagate(self, order, values) -> None:
        for name in order:
            comp = self.components[name]
            self._write(comp, comp.early_vrs, comp.early_inputs, values)
            self._read(comp, values)
        for name in order:
            comp = self.components[name]
            self._write(comp, comp.late_vrs, comp.late_inputs, values)

    def _jacobi(self, order, values) -> None:
        for name in order:
            self._read(self.components[name], values)
        for name in order:
            comp = self.components[name]
            vrs = comp.early_vrs + comp.late_vrs
            self._write(comp, vrs, comp.early_inputs + comp.late_inputs, values)

    def close(self) -> None:
        """Free every FMU instance and delete the extracted archive."""
        for comp in self.components.values():
            comp.slave.close()
        shutil.rmtree(self._workdir, ignore_errors=True)

    def __del__(self):
        if os.path.isdir(getattr(self, "_workdir", "")):
            shutil.rmtree(self._workdir, ignore_errors=True)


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
