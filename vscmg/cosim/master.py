"""Fixed-step co-simulation master for the workbench's SSP (fmpy ``FMU2Slave`` instances).

At each communication point t_k = t0 + k h (never accumulated) the run's algorithm
(vscmg.cosim.algorithms: ``propagate``, the default, or ``jacobi``) decides which inputs come from
which time and which components step; the master instantiates, binds the exchange (one batched
setReal per input set and one getReal per component, value references resolved once), loops over
the points, and hands every point to an observer (the metrics) and the recorded ones to a Recorder.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Protocol

import numpy as np

from vscmg.cosim import algorithms
from vscmg.cosim.algorithms.base import propagating_split
from vscmg.cosim.configuration import SystemSetup
from vscmg.cosim.exchange import ACTIVITY_SLOTS, TIMING_EVERY, Component, Exchange, activity_code, bind, exchange, step
from vscmg.cosim.fmi import FmuError, Slave
from vscmg.cosim.pacing import Pacer
from vscmg.cosim.schedule import Grid, experiment_grid, feedthrough_order, power_lag, visiting_order
from vscmg.errors import ConfigurationError, InitializationError, WorkbenchError
from vscmg.results.metrics import RunMetrics
from vscmg.results.recording import CHUNK_ROWS, MemoryRecorder, Recorder, Result
from vscmg.roles import Roles


class Observer(Protocol):
    """What the master shows every communication point to (the run's metrics)."""

    def update_rows(self, rows: np.ndarray) -> None: ...

    def summary(self) -> tuple[dict, list[str]]: ...


ObserverFactory = Callable[[list[str], float, "int | None", Roles], Observer]


class SimulationError(WorkbenchError, RuntimeError):
    """An FMU failed during the run; ``result`` holds everything recorded until then."""

    def __init__(self, message: str, result: Result):
        super().__init__(message)
        self.result = result


class Master:
    """Run a system with a fixed step: its set-up (``setup``, a SystemSetup: the SSP, its FMUs and
    parameters, checked), then instantiate, schedule (vscmg.cosim.schedule), exchange as the
    algorithm says (vscmg.cosim.algorithms) and record (a Recorder; the observer watches every
    point)."""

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
        """What watches every communication point: ``observer(columns, step, power lag, roles)``
        makes an object with ``update_rows(rows)`` and ``summary() -> (figures, warnings)``, which go
        into the run's meta (``metrics``, ``warnings``); the workbench's is vscmg.results.metrics.RunMetrics."""
        self.activity = np.zeros(ACTIVITY_SLOTS)
        """[time of the current point, activity code of the call under way (activity_code)]; a
        supervisor (vscmg.cosim.supervisor) puts it in memory it shares with the process running this."""
        self._visiting: list[str] = []
        self._ran = False
        self._multiples: dict[str, int] = {}
        self.setup = SystemSetup(ssp, parameter_set, overrides, replace, extract_to)

    def run(
        self,
        stop_time: float | None = None,
        step: float | None = None,
        start_time: float = 0.0,
        output_interval: float | None = None,
        mode: str | None = None,
        progress: Callable[[float, float], None] | None = None,
        recorder: Recorder | None = None,
        should_stop: Callable[[], bool] | None = None,
        rates: Mapping[str, float] | None = None,
        real_time: float | None = None,
        on_overrun: Callable[[float, float], None] | None = None,
    ) -> Result:
        """Simulate; returns the Result or raises SimulationError carrying the partial Result.

        ``rates``: component -> communication step [s], over the parameter set's (a multiple of
        the step; the others step at the step).  ``real_time``: pace the points to the wall clock
        at that factor of real time (vscmg.cosim.pacing; ``meta["real_time"]`` says how it kept
        up), ``on_overrun(t, lateness)`` called at the first point that is late.  ``mode``: the algorithm's name
        (vscmg.cosim.algorithms.REGISTRY; None: ``multirate`` where a component steps slower than
        the step, else ``propagate``); ``recorder`` receives the
        recorded rows (default: in memory); ``should_stop`` is polled at every communication point:
        when it returns true the run records that point and stops, with ``meta["interrupted"] =
        True``.  Input problems (settings, parameters an FMU rejects at initialisation) raise
        ConfigurationError before any step.
        """
        try:
            grid = self.grid(stop_time, step, start_time, output_interval)
            mode = self.resolve(grid.step, mode, rates)
            algorithm = algorithms.algorithm(mode)
            if self._ran:
                raise ConfigurationError("a Master runs once (its FMUs are freed afterwards); create a new one")
            self._ran = True
            pacer = None if real_time is None else Pacer(real_time, grid.steps + 1, on_overrun)
            return self._run(grid, algorithm, progress, recorder or MemoryRecorder(), should_stop, pacer)
        finally:
            self.close()

    def resolve(self, step: float, mode: str | None, rates: Mapping[str, float] | None) -> str:
        """The run's algorithm name (None: ``multirate`` where a component steps slower than the
        step, else ``propagate``), with each component's multiple of the step kept for the run."""
        self._multiples = self.multiples(step, rates)
        if mode is None:
            slower = any(m != 1 for m in self._multiples.values())
            mode = algorithms.MultiRate.name if slower else algorithms.DEFAULT
        algorithms.algorithm(mode)  # a known name
        return mode

    def multiples(self, step: float, rates: Mapping[str, float] | None = None) -> dict[str, int]:
        """Each component's communication step as a whole multiple of ``step``: the parameter set's
        rates with ``rates`` over them; ConfigurationError naming the component otherwise."""
        given = {**self.setup.rates, **dict(rates or {})}
        out = {name: 1 for name in self.setup.system.components}
        for name, value in given.items():
            if name not in out:
                raise ConfigurationError(f"rate of '{name}': the system has no component '{name}' (components: "
                                         f"{', '.join(out)})")
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ConfigurationError(f"rate of {name}: {value!r} is not a number of seconds") from None
            ratio = value / step if math.isfinite(value) and value > 0.0 else 0.0
            m = round(ratio)
            if m < 1 or abs(ratio - m) > 1e-9 * ratio:
                own = self.setup.system.step
                origin = ("--rate" if name in (rates or {}) else f"parameter set '{self.setup.parameter_set_name}'")
                hint = (f"; the set's own step is {own:g} s: leave --step out, or give one that divides "
                        f"{value:g} s" if origin != "--rate" and own and own != step else "")
                raise ConfigurationError(f"rate of {name} ({origin}): a communication step of {value:g} s is not a "
                                         f"whole multiple of the run's step {step:g} s{hint}")
            out[name] = m
        return out

    def grid(self, stop_time: float | None = None, step: float | None = None, start_time: float = 0.0,
             output_interval: float | None = None) -> Grid:
        """The checked communication grid of a run; stop time, step and (where it is a multiple of
        the step) the output interval default to the SSP's."""
        system = self.setup.system
        step = system.step if step is None else step
        if output_interval is None and system.output_interval and step:
            ratio = system.output_interval / float(step)
            if round(ratio) >= 1 and abs(ratio - round(ratio)) < 1e-9 * ratio:
                output_interval = system.output_interval
        return experiment_grid(start_time, system.stop_time if stop_time is None else stop_time, step,
                               output_interval)

    def _run(self, grid: Grid, algorithm: algorithms.Algorithm, progress, recorder: Recorder, should_stop,
             pacer: Pacer | None = None) -> Result:
        wall0 = _time.perf_counter()
        setup = self.setup
        order = self._instantiate(grid.start, grid.stop)
        columns = ["time"] + [f"{name}.{out}" for name in order for out in self.components[name].outputs]
        row = np.zeros(len(columns))  # time, then every component's outputs: what the FMUs read into
        self.activity[0] = grid.start
        point = PointExchange(self, order, row, algorithm)
        algorithm.prepare([ex.comp.name for ex in point.exchanges], self._multiples, grid.steps)
        self._start(point, algorithm, grid.start)
        try:
            recorder.open(columns, grid.rows)
        except (MemoryError, OSError) as exc:
            raise ConfigurationError(str(exc)) from None
        lag = power_lag(setup.sources, self.components, setup.plant, setup.power_command, algorithm.feedthrough_delay)
        metrics = self.observer(columns, grid.step, lag, setup.roles)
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
        t, h, activity = grid.start, grid.step, point.activity
        k = 0
        try:
            for k in range(grid.steps + 1):
                t = grid.start + k * h
                if pacer is not None:
                    pacer.wait(t)
                activity[0] = t
                timed = k % TIMING_EVERY == 0
                algorithm.exchange(point, k, timed)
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
                algorithm.advance(point, k, t, h, timed)
                if progress is not None:
                    progress(t + h - grid.start, grid.stop - grid.start)
        except FmuError as exc:
            error = exc
        finally:
            point.finish()
            flush()
            wall = _time.perf_counter() - wall0
            shares = dict(zip((ex.comp.name for ex in point.exchanges), point.shares(), strict=True))
            timings = {name: c.seconds * shares.get(name, 0.0) for name, c in self.components.items()}
            self.close()
        data = recorder.close()
        figures, warnings = metrics.summary()
        meta = self.run_meta(grid, algorithm.name)
        meta.update({
            "steps_done": k, "wall_time_s": wall, "fmu_time_s": timings, "master_time_s": wall - sum(timings.values()),
            "completed": error is None and not interrupted, "interrupted": interrupted,
            "end_time": t if error is None else error.time, "metrics": figures, "warnings": warnings,
            "power_lag": lag,
        })
        if pacer is not None:
            meta["real_time"] = pacer.summary()
        result = Result(data, meta)
        if error is not None:
            meta["error"] = str(error)
            raise SimulationError(str(error), result)
        return result

    def run_meta(self, grid: Grid, mode: str) -> dict:
        """What a run's metadata says of its set-up (the run adds how it went)."""
        setup = self.setup
        return {
            "ssp": str(setup.system.path.resolve()), "parameter_set": setup.parameter_set_name, "mode": mode,
            "start_time": grid.start, "stop_time": grid.stop, "step": grid.step,
            "output_interval": grid.every * grid.step, "units": setup.unit_count, "overrides": setup.overrides,
            "power_command": setup.power_command, "structure": setup.system.structure,
            "replacements": setup.replacements, "components": setup.component_sources(),
            "parameters": {f"{c}.{k}": v for c, vals in setup.parameters.items() for k, v in vals.items()},
            "roles": setup.roles.to_dict(),
            "feedthrough_delay": algorithms.algorithm(mode).feedthrough_delay,
            "rates": {name: m * grid.step for name, m in self._multiples.items() if m != 1},
            "signals": {"time": {"unit": "s", "description": "Simulation time [s]"},
                        **{f"{name}.{v.name}": {"unit": v.unit or "", "description": v.description or ""}
                           for name, md in setup.descriptions.items() for v in md.modelVariables
                           if v.causality == "output"}},
        }

    def _instantiate(self, start_time: float, stop_time: float) -> list[str]:
        """Instantiate and initialise every FMU, resolve the exchange; returns the feedthrough order.

        An FMU that fails here rejected its parameters or start values: InitializationError.
        """
        setup = self.setup
        sources = setup.sources
        for index, (name, path) in enumerate(setup.fmu_paths.items()):
            self.activity[1] = activity_code(index, "fmi2Instantiate")
            try:
                slave = Slave(path, instance_name=name, model_description=setup.descriptions.get(name))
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
                if setup.parameters.get(name):
                    slave.set_values(setup.parameters[name])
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

    def bind(self, order: list[str], row: np.ndarray, split) -> list[Exchange]:
        """Each component's exchange on ``row``, in the visiting order (see exchange.bind)."""
        index = {name: i for i, name in enumerate(self.setup.system.components)}
        return bind(self.components, order, self._visiting, row, split, index)

    def close(self) -> None:
        """Free every FMU instance and delete the extracted archive (safe to call again)."""
        for comp in self.components.values():
            comp.slave.close()
        self.setup.close()

    def _start(self, point: PointExchange, algorithm: algorithms.Algorithm, start: float) -> None:
        """The exchange at the start time in Initialization Mode (FMI 2.0: inputs are set before
        fmi2ExitInitializationMode), as the algorithm says, then every FMU leaves it.  A failure
        here is an FMU rejecting its parameters or start values: InitializationError."""
        self.activity[0] = start
        try:
            algorithm.start(point.exchange_first, point.row.copy, len(self.components))
            for index, name in enumerate(self.components):
                self.activity[1] = activity_code(index, "fmi2ExitInitializationMode")
                self.components[name].slave.exit_initialization_mode()
        except FmuError as exc:
            if exc.call != "fmi2ExitInitializationMode":  # an exchange call: say when it was made
                exc = FmuError(exc.component, f"{exc.call} in Initialization Mode", exc.time, exc.detail)
            raise InitializationError(initialization_message(exc.component, exc)) from None


class PointExchange:
    """The exchange and steps of one run's communication points on the master's ``row``: bound
    once as the algorithm splits the inputs; the first point (and Initialization Mode) with the
    consistent split where the algorithm asks for one, and in Python; the others through the
    compiled exchange (vscmg/cosim/native_exchange.py) where it is built, else in Python; every
    TIMING_EVERY-th point timed.  A subset of the components (``due``: indices in the visiting
    order) exchanges or steps where the algorithm says so; each subset is bound once."""

    def __init__(self, master: Master, order: list[str], row: np.ndarray, algorithm: algorithms.Algorithm):
        self.row = row
        self.activity = master.activity.data if isinstance(master.activity, np.ndarray) else master.activity
        """The activity slots as a memoryview (an element store costs half of numpy's)."""
        self._master_activity = master.activity
        self.exchanges = master.bind(order, row, algorithm.split)
        own_split = type(algorithm).split is not algorithms.Algorithm.split
        consistent = algorithm.consistent_start() and own_split
        self.first = master.bind(order, row, propagating_split) if consistent else self.exchanges
        self._lib = self._library()
        self.native = self._native(self.exchanges)
        self._subsets: dict[tuple[int, ...], tuple[list[Exchange], object]] = {}
        self.stepped = float(master.activity[0])  # the time of the last fmi2DoStep (an FMU's time)
        self._stepped_at = [self.stepped] * len(self.exchanges)  # each component's, where subsets step
        self.points: dict[tuple[int, ...] | None, list[int]] = {}
        """Subset (None: all) -> [points it exchanged at, timed ones]: each component's share of the
        timed points, to scale its measured seconds to the run."""

    def _library(self):
        from vscmg.cosim import native_exchange

        if not isinstance(self._master_activity, np.ndarray):
            return None
        return native_exchange.library()

    def _native(self, exchanges):
        from vscmg.cosim import native_exchange

        if self._lib is None:
            return None
        try:
            return native_exchange.NativeExchange(self._lib, exchanges, self.row, self._master_activity)
        except ValueError:
            return None

    def _subset(self, due: tuple[int, ...]):
        found = self._subsets.get(due)
        if found is None:
            exchanges = [self.exchanges[i] for i in due]
            found = self._subsets[due] = (exchanges, self._native(exchanges) if self.native is not None else None)
        return found

    def exchange_first(self) -> None:
        """The exchange of the start point (timed, in Python)."""
        exchange(self.first, self.row, self._master_activity, _time.perf_counter)

    def exchange(self, first: bool, timed: bool, due: tuple[int, ...] | None = None) -> None:
        counts = self.points.get(due)
        if counts is None:
            counts = self.points[due] = [0, 0]
        counts[0] += 1
        counts[1] += timed
        if first:
            self.exchange_first()
            return
        if due is None:
            exchanges, native = self.exchanges, self.native
        else:
            exchanges, native = self._subset(due)
        if native is not None:
            native.exchange(self.stepped, timed)
        else:
            exchange(exchanges, self.row, self.activity, _time.perf_counter if timed else None)

    def step(self, t: float, h: float, timed: bool, due: tuple[int, ...] | None = None) -> None:
        if due is None:
            if self.native is not None:
                self.native.step(t, h, timed)
            else:
                step(self.exchanges, t, h, self.activity, _time.perf_counter if timed else None)
        else:
            exchanges, native = self._subset(due)
            if native is not None:
                native.step(t, h, timed)
            else:
                step(exchanges, t, h, self.activity, _time.perf_counter if timed else None)
            for i in due:
                self._stepped_at[i] = t
        self.stepped = t

    def shares(self) -> list[float]:
        """Per component (visiting order): the points it exchanged at over the timed ones among them."""
        calls = [0] * len(self.exchanges)
        timed = [0] * len(self.exchanges)
        for due, (n, n_timed) in self.points.items():
            for i in range(len(self.exchanges)) if due is None else due:
                calls[i] += n
                timed[i] += n_timed
        return [c / t if t else 0.0 for c, t in zip(calls, timed, strict=True)]

    def finish(self) -> None:
        """After the last point: the compiled exchanges' timings added, and every FMU's time as
        the Python calls would have left it."""
        if self.native is None:
            return
        for native in [self.native] + [n for _, n in self._subsets.values() if n is not None]:
            native.add_seconds()
        for i, ex in enumerate(self.exchanges):  # where subsets stepped, each its own last step
            ex.comp.slave.time = self._stepped_at[i] if self._subsets else self.stepped


def initialization_message(component: str, exc: Exception) -> str:
    """One line for an FMU that failed while it was set up: the FMU's own words, named once."""
    detail = exc.detail if isinstance(exc, FmuError) else str(exc)
    call = f" ({exc.call})" if isinstance(exc, FmuError) else ""
    detail = " ".join(detail.split())  # one line
    if detail.startswith(component + ": "):
        detail = detail[len(component) + 2:]
    return f"{component} rejected its set-up{call}: {detail}"
