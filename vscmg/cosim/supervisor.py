"""A run whose FMUs may crash or hang: the co-simulation in a child process, supervised.

Users swap in FMUs they did not write (``--replace``), and an FMU runs in the process that
loads it: a segmentation fault, an ``exit()`` or a call that never returns would take the
whole run with it.  :func:`run_supervised` forks the process after the Master has read and
checked the system (before any FMU is loaded) and lets the child run it:

* the child writes every recorded row to the spool file as it is recorded (one unbuffered
  write, vscmg.results.recording.SpoolRecorder), so rows survive its death;
* before each FMI call it writes the current time and (component, call) into memory shared
  with this process (``Master.activity``), so this process can say where it died or hangs;
* this process waits, forwards an interrupt (the child stops at its next communication
  point, or is killed when it does not get there within ``INTERRUPT_GRACE`` seconds), kills a
  child that stays in one call longer than ``step_timeout``, and turns whatever happened into
  the same outcomes an in-process run has: a Result, a SimulationError carrying the partial
  Result (``completed: false`` and the error, e.g. ``Disturbance crashed (SIGSEGV) in
  fmi2DoStep at t = 5 s``), or a ConfigurationError when no row was computed.

Every temporary folder of the child (the FMUs' extracted copies) is inside the Master's
working folder, which this process removes.  POSIX only (``fork``).
"""

from __future__ import annotations

import mmap
import os
import select
import signal
import tempfile
import time
from collections.abc import Callable, Mapping

import numpy as np

from vscmg.cosim.exchange import decode_activity
from vscmg.cosim.master import Master, Result, SimulationError
from vscmg.errors import AlgebraicLoopError, ConfigurationError, InitializationError
from vscmg.pipes import receive, send
from vscmg.results.recording import SpoolRecorder

INTERRUPT_GRACE = 1.0
"""Seconds a child gets to reach its next communication point after an interrupt."""
POLL = 0.05
"""How often the supervisor looks at the child [s]."""
STOP_SLOT = 2
"""Slot of the shared activity array that asks the child to stop (1.0)."""
STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)
"""Signals that end a child as an interruption when this process was told to stop too."""


def _stopped(should_stop, wait: float = 0.5) -> bool:
    """Whether ``should_stop`` says so within ``wait`` seconds (a signal to the process group reaches
    the child and this process at once; this one's handler may run a moment later)."""
    deadline = time.monotonic() + wait
    while True:
        if should_stop():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.01)


def available() -> bool:
    return hasattr(os, "fork")


def _die_with_parent() -> None:
    """Linux: this process is killed when the supervisor dies (a kill -9 of it leaves no orphan
    running the FMUs); elsewhere nothing."""
    import ctypes

    try:
        # the process' own symbols, libc's among them (find_library would run ldconfig)
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _child(master: Master, recorder: SpoolRecorder, outbox: int, shared: np.ndarray, run_kwargs: dict) -> None:
    """What the forked process does: run the master, say how it ended, leave without teardown."""
    try:
        _die_with_parent()
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the supervisor decides what an interrupt stops
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        scratch = master.setup.scratch / "fmus"
        scratch.mkdir(exist_ok=True)
        tempfile.tempdir = str(scratch)  # every extracted FMU below the folder the supervisor removes
        master.activity = shared[:STOP_SLOT]
        recorder.on_open = lambda columns, path: send(outbox, ("columns", list(columns)))
        try:
            result = master.run(recorder=recorder, should_stop=lambda: shared[STOP_SLOT] != 0.0, **run_kwargs)
            send(outbox, ("done", result.meta))
        except SimulationError as exc:
            send(outbox, ("failed", str(exc), exc.result.meta))
        except ConfigurationError as exc:
            send(outbox, ("configuration", str(exc), type(exc).__name__))
        except OSError as exc:  # recording the rows: a full disk
            send(outbox, ("broken", f"cannot record the rows in '{exc.filename or recorder.path}': "
                                    f"{exc.strerror or exc}"))
        except BaseException as exc:  # noqa: BLE001 - reported; the supervisor builds the outcome
            send(outbox, ("broken", f"{type(exc).__name__}: {exc}"))
    finally:
        os._exit(0)


def run_supervised(master: Master, recorder: SpoolRecorder, *, stop_time: float | None = None,
                   step: float | None = None, start_time: float = 0.0, output_interval: float | None = None,
                   mode: str | None = None, progress: Callable[[float, float], None] | None = None,
                   should_stop: Callable[[], bool] | None = None, step_timeout: float | None = None,
                   on_columns: Callable[[list[str]], None] | None = None,
                   rates: Mapping[str, float] | None = None, real_time: float | None = None,
                   on_overrun: Callable[[float, float], None] | None = None) -> Result:
    """``master.run`` in a supervised child process (see the module docstring); the same outcomes.

    ``on_columns(columns)`` is called here once the child has opened the recording (a reader
    of the spool file may start).  ``step_timeout``: seconds one FMI call may take."""
    if step_timeout is not None and not step_timeout > 0.0:
        raise ConfigurationError(f"--step-timeout must be a positive number of seconds, got {step_timeout:g}")
    grid = master.grid(stop_time, step, start_time, output_interval)
    mode = master.resolve(grid.step, mode, rates)  # here too: the meta of a child that dies says it
    run_kwargs = {"stop_time": stop_time, "step": step, "start_time": start_time, "output_interval": output_interval,
                  "mode": mode, "progress": progress, "rates": rates, "real_time": real_time,
                  "on_overrun": on_overrun}
    memory = mmap.mmap(-1, 8 * (STOP_SLOT + 1))  # shared with the child (MAP_SHARED)
    shared = np.frombuffer(memory, dtype=np.float64)
    shared[:] = [grid.start, -1.0, 0.0]
    inbox, outbox = os.pipe()
    wall0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:
        os.close(inbox)
        _child(master, recorder, outbox, shared, run_kwargs)
    os.close(outbox)
    try:
        return _supervise(master, recorder, pid, inbox, shared, grid, mode, should_stop, step_timeout, on_columns,
                          wall0)
    finally:  # (the shared memory goes with its last view)
        os.close(inbox)
        master.close()  # the FMUs' extracted copies with the Master's working folder


def _supervise(master, recorder, pid, inbox, shared, grid, mode, should_stop, step_timeout, on_columns, wall0):
    columns: list[str] | None = None
    final = None
    status = None
    stop_asked = killed = None
    last_activity, last_change = (shared[0], shared[1]), time.monotonic()

    def take(message) -> bool:
        """Note one message of the child; False at the end of the pipe."""
        nonlocal columns, final
        if message is None:
            return False
        if message[0] == "columns":
            columns = message[1]
            if on_columns is not None:
                on_columns(columns)
        else:
            final = message
        return True

    open_pipe = True
    while status is None:
        if open_pipe and select.select([inbox], [], [], POLL)[0]:
            open_pipe = take(receive(inbox))
        elif not open_pipe:
            time.sleep(POLL)
        done, code = os.waitpid(pid, os.WNOHANG)
        if done:
            status = code
            break
        now = time.monotonic()
        if stop_asked is None and should_stop is not None and should_stop():
            shared[STOP_SLOT] = 1.0
            stop_asked = now
        if killed is None and stop_asked is not None and now - stop_asked > INTERRUPT_GRACE:
            killed = "interrupt"
        activity = (shared[0], shared[1])
        if activity != last_activity:
            last_activity, last_change = activity, now
        elif killed is None and step_timeout is not None and now - last_change > step_timeout and final is None:
            killed = "timeout"
        if killed is not None:
            os.kill(pid, signal.SIGKILL)
            _, status = os.waitpid(pid, 0)
    while open_pipe:  # what the child said before it ended
        open_pipe = take(receive(inbox))
    if (killed is None and final is None and os.WIFSIGNALED(status) and os.WTERMSIG(status) in STOP_SIGNALS
            and should_stop is not None and _stopped(should_stop)):
        # the signal came to the whole process group (timeout, systemd, docker stop, scancel, the
        # terminal): this process was told to stop as well, so it is an interruption, not a crash
        killed = "interrupt"
    wall = time.perf_counter() - wall0
    if final is not None and final[0] == "configuration":  # the child's error class, as it raised it
        kinds = {cls.__name__: cls for cls in (InitializationError, AlgebraicLoopError)}
        kind = kinds.get(final[2], ConfigurationError)
        raise kind(final[1])
    data = recorder.table(columns) if columns is not None else None
    if final is not None and final[0] == "done":
        return Result(data, final[1])
    if final is not None and final[0] == "failed":
        raise SimulationError(final[1], Result(data, final[2]))
    # the child died, hung, or broke: say where, from what it shared
    t, code = float(shared[0]), float(shared[1])
    where = "the master"
    call = "its own code"
    if code >= 0:
        index, call = decode_activity(code)
        where = list(master.setup.system.components)[index]
    if final is not None:  # a Python error of the master itself, or the disk
        message = f"at t = {t:g} s: {final[1]}"
    elif killed == "timeout":
        message = f"{where} did not return from {call} within {step_timeout:g} s (--step-timeout) at t = {t:g} s"
    elif killed == "interrupt" and os.WIFSIGNALED(status) and os.WTERMSIG(status) in STOP_SIGNALS:
        message = (f"stopped by {signal.Signals(os.WTERMSIG(status)).name} at t = {t:g} s, {where} in {call}; "
                   "the rows up to then are kept")
    elif killed == "interrupt":
        message = f"{where} did not return from {call} at t = {t:g} s; the run was stopped there"
    elif os.WIFSIGNALED(status):
        message = f"{where} crashed ({signal.Signals(os.WTERMSIG(status)).name}) in {call} at t = {t:g} s"
    else:
        message = f"{where} ended the process (exit status {os.WEXITSTATUS(status)}) in {call} at t = {t:g} s"
    if data is None or len(data) == 0:
        raise ConfigurationError(message)
    meta = master.run_meta(grid, mode)
    meta.update({"completed": False, "interrupted": killed == "interrupt", "end_time": float(data["time"][-1]),
                 "wall_time_s": wall, "warnings": []})
    if killed == "interrupt":
        meta["warnings"] = [message]
        return Result(data, meta)
    meta["error"] = message
    raise SimulationError(message, Result(data, meta))
