"""Ctrl-C or SIGTERM during a run: stop at the current communication point, write what was computed, exit 130."""

import json
import random
import signal
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

REPETITIONS = 12
STOP = 1000.0


def _interrupt_once(system_ssp, command, index: int, delay: float, sig: int) -> bool:
    """Interrupt one run after ``delay``; True if the signal landed in the simulation (a partial
    result), False if it came while the complete result was being written."""
    out = command.cwd / f"run{index}"
    proc = command.start("run", system_ssp, "--stop", str(STOP), "--no-plots", "--out", out.name)
    lock = out / ".vscmg.lock"
    deadline = time.monotonic() + 120
    while not lock.exists():  # the output folder is claimed just before the FMUs are instantiated
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the run never claimed its output folder"
        time.sleep(0.01)
    time.sleep(delay)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    if proc.returncode == 0:
        return False  # the run had finished before the signal
    assert proc.returncode == 130, (index, delay, stderr)
    assert "vscmg: interrupted" in stderr and "Traceback" not in stderr, stderr
    summary = json.loads((out / "summary.json").read_text())
    data = np.load(out / "results.npz")["data"]
    assert len(data) == summary["rows"] >= 1
    partial = summary["interrupted"]
    if partial:
        assert summary["completed"] is False, summary
        assert data["time"][-1] == summary["end_time_s"] < STOP
    else:  # after the last point: the run is complete and says so
        assert summary["completed"] is True and "while writing" in stderr, (summary, stderr)
        assert data["time"][-1] == summary["end_time_s"] == STOP
    np.testing.assert_allclose(np.diff(data["time"]), 0.1, atol=1e-9)  # every point up to the interrupt
    assert np.all(np.isfinite(data["Plant.beta[0]"]))
    csv_rows = (out / "results.csv").read_text().count("\n") - 1
    assert csv_rows == len(data)
    assert sorted(p.name for p in out.iterdir()) == ["results.csv", "results.mat", "results.npz", "summary.json"]
    return partial


@pytest.mark.slow
def test_interrupts_at_random_times_always_leave_a_complete_partial_result(system_ssp, command):
    rng = random.Random(20261213)
    plan = [(i, rng.uniform(0.0, 2.0), signal.SIGTERM if i % 4 == 3 else signal.SIGINT) for i in range(REPETITIONS)]
    with ThreadPoolExecutor(max_workers=2) as pool:
        partial = [future.result() for future in [pool.submit(_interrupt_once, system_ssp, command, *p) for p in plan]]
    assert command.leftovers() == []
    assert any(partial), "no signal landed inside a simulation: the runs are too short for this test"


def _children(pid: int) -> list[int]:
    """The direct children of ``pid`` (Linux /proc)."""
    path = f"/proc/{pid}/task/{pid}/children"
    try:
        with open(path) as f:
            return [int(c) for c in f.read().split()]
    except FileNotFoundError:
        return []


def _alive(pid: int) -> bool:
    """Running (a zombie, dead but not yet reaped by its new parent, counts as gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_a_run_killed_outright_leaves_no_simulation_running(system_ssp, command):
    """kill -9 of ``vscmg run`` gives it no chance to stop its children: the simulation process
    (and the writer's helper) must die with it, not run on as orphans."""
    import os
    import sys

    import pytest

    if not sys.platform.startswith("linux"):
        pytest.skip("PR_SET_PDEATHSIG and /proc are Linux's")
    proc = command.start("run", system_ssp, "--stop", "1e6", "--no-plots", "--out", "killed")
    deadline = time.monotonic() + 120
    while len(_children(proc.pid)) < 2:  # the writer's helper and the simulation
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the run never started its processes"
        time.sleep(0.01)
    time.sleep(0.5)  # into the simulation
    children = _children(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    deadline = time.monotonic() + 30
    while any(_alive(c) for c in children) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [c for c in children if _alive(c)], "processes of the killed run still running"


def test_sigterm_to_the_process_group_is_an_interruption_not_a_crash(system_ssp, command):
    """What timeout, systemd, docker stop, scancel and Kubernetes send: SIGTERM to every process of
    the group, the supervised child included.  The child dies of it, and because this command was
    told to stop too, that is an interruption: exit 130, the rows kept, no 'crashed'; the time as
    the user would write it."""
    import os
    import subprocess
    import sys

    out = command.cwd / "grouped"
    # paced at 20 x real time: the 1000 s run takes 50 s, so the signal lands inside it
    proc = subprocess.Popen([sys.executable, "-m", "vscmg", "run", str(system_ssp), "--stop", "1000", "--real-time",
                             "20", "--no-plots", "--out", out.name], cwd=command.cwd, text=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=command.env(), start_new_session=True)
    deadline = time.monotonic() + 120
    while not (out / ".results.spool").exists() or (out / ".results.spool").stat().st_size < 10_000:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the run never started recording"
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGTERM)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "crashed" not in stderr and "Traceback" not in stderr, stderr
    assert "vscmg: interrupted (SIGTERM) at t = " in stderr, stderr
    end = stderr.split("at t = ", 1)[1].split(" s", 1)[0]
    assert len(end) <= 8, end  # 274.4, not 274.40000000000003
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["completed"] is False
    assert 0.0 < summary["end_time_s"] < STOP and summary["rows"] >= 2
