"""Ctrl-C or SIGTERM during a run: stop at the current communication point, write what was computed, exit 130."""

import json
import random
import signal
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

REPETITIONS = 12


def _interrupt_once(system_ssp, command, index: int, delay: float, sig: int) -> None:
    out = command.cwd / f"run{index}"
    proc = command.start("run", system_ssp, "--stop", "300", "--no-plots", "--out", out.name)
    lock = out / ".vscmg.lock"
    deadline = time.monotonic() + 120
    while not lock.exists():  # the output folder is claimed just before the FMUs are instantiated
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the run never claimed its output folder"
        time.sleep(0.01)
    time.sleep(delay)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, (index, delay, stderr)
    assert "vscmg: interrupted" in stderr and "Traceback" not in stderr, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["completed"] is False, summary
    data = np.load(out / "results.npz")["data"]
    assert len(data) == summary["rows"] >= 1
    assert data["time"][-1] == summary["end_time_s"] < 300.0
    np.testing.assert_allclose(np.diff(data["time"]), 0.1, atol=1e-9)  # every point up to the interrupt
    assert np.all(np.isfinite(data["Plant.beta[0]"]))
    csv_rows = (out / "results.csv").read_text().count("\n") - 1
    assert csv_rows == len(data)
    assert sorted(p.name for p in out.iterdir()) == ["results.csv", "results.mat", "results.npz", "summary.json"]


def test_interrupts_at_random_times_always_leave_a_complete_partial_result(system_ssp, command):
    rng = random.Random(20261213)
    plan = [(i, rng.uniform(0.0, 3.0), signal.SIGTERM if i % 4 == 3 else signal.SIGINT) for i in range(REPETITIONS)]
    with ThreadPoolExecutor(max_workers=2) as pool:
        for future in [pool.submit(_interrupt_once, system_ssp, command, *p) for p in plan]:
            future.result()
    assert command.leftovers() == []
