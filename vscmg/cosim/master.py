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

import time as _time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Protocol

import numpy as np

from vscmg.cosim.configuration import (  # noqa: F401 (the master's errors and parsers, imported from here by callers)
    AlgebraicLoopError,
    ConfigurationError,
    InitializationError,
    SystemSetup,
    parse_assignments,
    typed_value,
)
from vscmg.cosim.exchange import (  # noqa: F401
    ACTIVITY_SLOTS,
    TIMING_EVERY,
    Component,
    Exchange,
    activity_code,
    bind,
    decode_activity,
    exchange_timed,
    exchange_untimed,
)
from vscmg.cosim.fmi import FmuError, Slave
from vscmg.cosim.schedule import MODES, Grid, experiment_grid, feedthrough_order, power_lag, visiting_order  # noqa: F401
from vscmg.results.metrics import RunMetrics
from vscmg.results.recording import CHUNK_ROWS, MemoryRecorder, Recorder, Result


class Observer(Protocol):
    """What the master shows every communication point to (the run's metrics)."""

    def update_rows(self, rows: np.ndarray) -> None: ...

    def summary(self) -> tuple[dict, list[str]]: ...


ObserverFactory = Callable[[list[str], float, "int | None", "str | None"], Observer]


class SimulationError(RuntimeError):
    """An FMU failed during the run; ``result`` holds everything recorded until then."""

    def __init__(self, message: str, result: Result):
        super().__init__(message)
        self.result = result


class Master(SystemSetup):
    """Run a system (``SystemSetup``: the SSP, its FMUs and parameters, checked) with a fixed step:
    instantiate, schedule (vscmg.cosim.schedule), exchange (vscmg.cosim.exchange) and record (a Recorder;
    the metrics watch every point)."""

    def __init__(
        self,
        ssp: str | Path = "system.ssp",
        parameter_set: str | None = None,
        overrides: Mapping[str, object] | None = None,
        replace: Mapping[str, str | Path] | None = None,
        observer: ObserverFactory = RunMetrics,
        extract_to: str | Path | None = None,
    ):
        self.components: dict[str, Component] = {}
        self.observer = observer
        """What watches every communication point: ``observer(columns, step, power lag, power command)``
        makes an object with ``update_rows(rows)`` and ``summary() -> (figures, warnings)``, which go
        into the run's meta (``metrics``, ``warnings``); the workbench's is vscmg.results.metrics.RunMetrics."""
        self.activity = np.zeros(ACTIVITY_SLOTS)
        """[time of the current point, activity code of the call under way (activity_code)]; a
        supervisor (vscmg.cosim.supervisor) puts it in memory it shares with the process running this."""
        self._row: np.ndarray | None = None
        self._visiting: list[str] = []
        self._ran = False
        super().__init__(ssp, parameter_set, overrides, replace, extract_to)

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
        lag = power_lag(self.sources, self.components, self.plant, self.power_command, mode)
        metrics = self.observer(columns, grid.step, lag, self.power_command)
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
        native = self._native(exchanges, row)  # the untimed points' calls compiled, or None
        k, stepped = 0, grid.start  # stepped: the time of the last fmi2DoStep (an FMU's time)
        try:
            for k in range(grid.steps + 1):
                t = grid.start + k * h
                activity[0] = t
                timed = k % TIMING_EVERY == 0
                if native is not None and k:
                    native.exchange(stepped, timed)
                elif timed:
                    exchange_timed(exchanges if k else initial, row, self.activity)
                else:
                    exchange_untimed(exchanges, row, activity)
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
                if native is not None:
                    native.step(t, h, timed)
                elif timed:
                    for ex in exchanges:
                        activity[1] = ex.code_step
                        t0 = clock()
                        ex.step(t, h)
                        ex.comp.seconds += clock() - t0
                else:
                    for ex in exchanges:
                        activity[1] = ex.code_step
                        ex.step(t, h)
                stepped = t
                if progress is not None:
                    progress(t + h - grid.start, grid.stop - grid.start)
        except FmuError as exc:
            error = exc
        finally:
            if native is not None:
                native.add_seconds()
                for ex in exchanges:  # the FMUs' time as the Python calls would have left it
                    ex.comp.slave.time = stepped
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

    def _native(self, exchanges: list, row: np.ndarray):
        """The compiled exchange of these bound exchanges (vscmg/cosim/native_exchange.py), or None
        where it is not built or the activity slots are not a float64 array."""
        from vscmg.cosim import native_exchange

        lib = native_exchange.library()
        if lib is None or not isinstance(self.activity, np.ndarray):
            return None
        try:
            return native_exchange.NativeExchange(lib, exchanges, row, self.activity)
        except ValueError:
            return None

    def run_meta(self, grid: Grid, mode: str) -> dict:
        """What a run's metadata says of its set-up (the run adds how it went)."""
        return {
            "ssp": str(self.system.path.resolve()), "parameter_set": self.parameter_set_name, "mode": mode,
            "start_time": grid.start, "stop_time": grid.stop, "step": grid.step,
            "output_interval": grid.every * grid.step, "units": self.unit_count, "overrides": self.overrides,
            "power_command": self.power_command, "structure": self.system.structure,
            "replacements": self.replacements, "components": self.component_sources(),
            "parameters": {f"{c}.{k}": v for c, vals in self.parameters.items() for k, v in vals.items()},
        }

    def _instantiate(self, start_time: float, stop_time: float) -> list[str]:
        """Instantiate and initialise every FMU, resolve the exchange; returns the visiting order.

        An FMU that fails here rejected its parameters or start values: InitializationError.
        """
        sources = self.sources
        for index, (name, path) in enumerate(self.fmu_paths.items()):
            self.activity[1] = activity_code(index, "fmi2Instantiate")
            try:
                slave = Slave(path, instance_name=name, model_description=self.descriptions.get(name))
            except (FmuError, OSError, ValueError) as exc:
                raise InitializationError(initialization_message(name, exc)) from None
            md = slave.model_description
            # an output without a dependencies attribute depends on every input (the FMI default)
            all_inputs = slave.names("input")
            deps = {u.variable.name: all_inputs if u.dependencies is None else [d.name for d in u.dependencies]
                    for u in md.outputs}
            # Real outputs first (exchanged with one getReal), then Integer/Boolean flags (recorded only)
            outputs = [u.variable.name for u in md.outputs if u.variable.type == "Real"]
            comp_flags = [u.variable.name for u in md.outputs if u.variable.type in ("Integer", "Enumeration",
                                                                                      "Boolean")]
            comp = Component(name, slave, path, outputs + comp_flags, len(outputs), deps)
            self.components[name] = comp
            self.activity[1] = activity_code(index, "initialisation")
            try:  # Initialization Mode until every input is set (_start)
                slave.enter_initialization_mode(start_time, stop_time)
                if self.parameters.get(name):
                    slave.set_values(self.parameters[name])
            except FmuError as exc:
                raise InitializationError(initialization_message(name, exc)) from None
        for (dc, di), (sc_, so) in sources.items():
            if so not in self.components[sc_].outputs[:self.components[sc_].n_real]:
                raise ConfigurationError(f"connection {sc_}.{so} -> {dc}.{di}: {sc_}.{so} is not a Real output "
                                         "(only Real signals are exchanged)")
        order = feedthrough_order(self.components, sources)
        self._visiting = visiting_order(order, self.components)
        position = {name: i for i, name in enumerate(self._visiting)}
        for name, comp in self.components.items():
            for inp in comp.slave.names("input"):
                src = sources.get((name, inp))
                if src is None:
                    continue
                (comp.early_inputs if position[src[0]] < position[name] else comp.late_inputs).append((inp, src))
        return order

    def _bind(self, order: list[str], row: np.ndarray, jacobi: bool) -> list[Exchange]:
        """Each component's exchange on ``row``, in the visiting order (see exchange.bind)."""
        self._row = row
        index = {name: i for i, name in enumerate(self.system.components)}
        return bind(self.components, order, self._visiting, row, jacobi, index)

    def close(self) -> None:
        """Free every FMU instance and delete the extracted archive (safe to call again)."""
        for comp in self.components.values():
            comp.slave.close()
        super().close()

    def _start(self, exchanges: list[Exchange], start: float, jacobi: bool) -> None:
        """The exchange at the start time, in Initialization Mode (FMI 2.0: inputs are set before
        fmi2ExitInitializationMode), then every FMU leaves it.  Propagation: once, in the visiting
        order.  Jacobi: to a fixed point, as libcosim and ecos do, so that an output whose initial
        value follows inputs set after it was read (the Plant's power and torques at t0, fed back
        through the PowerSystem) is read again (at most one pass per component).  A failure here
        is an FMU rejecting its parameters or start values: InitializationError."""
        self.activity[0] = start
        try:
            exchange_timed(exchanges, self._row, self.activity)
            for _ in range(len(exchanges) if jacobi else 0):
                before = self._row.copy()
                exchange_timed(exchanges, self._row, self.activity)
                if np.array_equal(before, self._row):
                    break
            for index, name in enumerate(self.components):
                self.activity[1] = activity_code(index, "fmi2ExitInitializationMode")
                self.components[name].slave.exit_initialization_mode()
        except FmuError as exc:
            if exc.call != "fmi2ExitInitializationMode":  # an exchange call: say when it was made
                exc = FmuError(exc.component, f"{exc.call} in Initialization Mode", exc.time, exc.detail)
            raise InitializationError(initialization_message(exc.component, exc)) from None


def initialization_message(component: str, exc: Exception) -> str:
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
