"""One run, set up, supervised or not, and recorded: what ``vscmg run``, a campaign's worker and
the Python API (:func:`run`) all go through.

A supervised run has its FMUs in a forked child process (vscmg.cosim.supervisor): an FMU that
crashes or hangs costs that run only, never the caller's process (a Jupyter kernel, a worker).
Where the platform cannot fork, the run is in this process.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from vscmg.cosim import supervisor
from vscmg.cosim.configuration import parse_assignments, parse_replacements
from vscmg.cosim.master import Master, SimulationError
from vscmg.errors import ConfigurationError
from vscmg.results.recording import MemoryRecorder, Recorder, Result, SpoolRecorder
from vscmg.results.view import RunResult
from vscmg.user_cache import temporary_prefix


def simulate(master: Master, recorder: Recorder, *, supervised: bool = True, step_timeout: float | None = None,
             on_columns: Callable[[list[str]], None] | None = None,
             **settings) -> tuple[Result, SimulationError | None]:
    """Run ``master`` once into ``recorder``; returns the Result and the SimulationError it ended
    with (None when it did not fail; the Result then holds the rows up to the failure).

    ``settings``: Master.run's (stop_time, step, start_time, output_interval, mode, rates, progress,
    should_stop).  ``supervised`` (where the platform can fork; the recorder must then be a
    SpoolRecorder, whose rows survive the child): the FMUs in a child process; ``step_timeout``:
    seconds one FMI call may take there.  ``on_columns(columns)``: once the recording is open.
    ConfigurationError before any step for bad input."""
    try:
        if supervised and supervisor.available():
            if not isinstance(recorder, SpoolRecorder):
                raise TypeError("a supervised run records into a SpoolRecorder")
            return supervisor.run_supervised(master, recorder, step_timeout=step_timeout, on_columns=on_columns,
                                             **settings), None
        if on_columns is not None and isinstance(recorder, SpoolRecorder):
            recorder.on_open = lambda columns, path: on_columns(columns)
        return master.run(recorder=recorder, **settings), None
    except SimulationError as exc:
        return exc.result, exc


def run(
    ssp: str | Path = "system.ssp",
    parameters: str | None = None,
    set: Mapping[str, object] | list[str] | None = None,  # noqa: A002 - mirrors the CLI flag
    stop: float | None = None,
    step: float | None = None,
    replace: Mapping[str, str | Path] | None = None,
    output_interval: float | None = None,
    mode: str | None = None,
    progress: Callable[[float, float], None] | None = None,
    supervised: bool = True,
    step_timeout: float | None = None,
    rates: Mapping[str, float] | None = None,
    real_time: float | None = None,
) -> Result:
    """Run the system once and return the Result in memory; raises SimulationError carrying the
    partial Result when an FMU fails, ConfigurationError for bad input.

    ``supervised`` (the default, as ``vscmg run``): the FMUs run in a child process, so one that
    crashes raises SimulationError here instead of ending this process; False runs them in this
    one (a debugger sees into the FMUs).  ``rates``: component -> communication step [s] over the
    parameter set's; ``mode``: the master's algorithm (vscmg.ALGORITHMS; None: ``multirate``
    where a component steps slower than ``step``, else ``propagate``); ``real_time``: the points
    paced to the wall clock at that factor (``meta["real_time"]``: overruns and jitter)."""
    if isinstance(set, (list, tuple)) and all(isinstance(item, str) for item in set):
        overrides = parse_assignments(list(set))
    elif set is None or isinstance(set, Mapping):
        overrides = dict(set or {})
    else:
        raise ConfigurationError(f"set= takes a mapping {{'Controller.k': 350}} or strings ['Controller.k=350'], "
                                 f"got {type(set).__name__} {set!r:.80}")
    if not isinstance(ssp, (str, os.PathLike)):
        raise ConfigurationError(f"ssp= takes the path of an SSP archive, got {type(ssp).__name__} {ssp!r:.60}")
    if isinstance(replace, (list, tuple)) and all(isinstance(item, str) and "=" in item for item in replace):
        replace = parse_replacements(list(replace))
    if replace is not None and not isinstance(replace, Mapping):
        raise ConfigurationError(f"replace= takes a mapping {{'Controller': 'my.fmu'}} or strings "
                                 f"['Controller=my.fmu'], got {type(replace).__name__} {replace!r:.80}")
    if rates is not None and not isinstance(rates, Mapping):
        raise ConfigurationError(f"rates= takes a mapping {{'Controller': 0.1}} (component: step [s]), got "
                                 f"{type(rates).__name__} {rates!r:.80}")
    master = Master(ssp, parameters, overrides, replace)
    settings = {"stop_time": stop, "step": step, "output_interval": output_interval, "mode": mode,
                "progress": progress, "rates": rates, "real_time": real_time}
    if not (supervised and supervisor.available()):
        try:
            result = master.run(**settings)
            return RunResult(result.data, result.meta)
        finally:
            master.close()
    with tempfile.TemporaryDirectory(prefix=temporary_prefix("run")) as tmp:
        recorder = SpoolRecorder(Path(tmp) / "results.spool", max_bytes=MemoryRecorder.MAX_BYTES)  # read back whole
        try:
            result, failed = simulate(master, recorder, step_timeout=step_timeout, **settings)
            result = RunResult(np.array(result.data), result.meta)  # in memory: the spool goes with the folder
        finally:
            master.close()
            recorder.discard()
    if failed is not None:
        raise SimulationError(str(failed), result)
    return result
