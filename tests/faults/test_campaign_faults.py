"""Faults in the middle of a campaign: a worker killed, the scheduler killed.  Each run is in
the final tables once, and a rerun runs exactly what is missing."""

import csv
import os
import shutil
import signal
import socket
import subprocess
import sys
import time

import psutil
import pytest

pytestmark = pytest.mark.slow

STUDY = ('name = "faults"\nper_run_figures = false\n[base]\nstop = {stop}\n[montecarlo]\nruns = {runs}\n'
         '[[montecarlo.disperse]]\nparameter = "Sensors.seed"\ndistribution = "seed"\n')


def _rows(out):
    with open(out / "summary.csv", newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _cmdline(process) -> str:
    """A process's command line, "" for one that has ended meanwhile (a finished run's child)."""
    try:
        return " ".join(process.cmdline())
    except psutil.Error:
        return ""


def _study(command, system_ssp, out, *args):
    return command.start("study", command.cwd / "faults.toml", "--ssp", system_ssp, "--out", out, "-q", *args)


def test_a_worker_killed_in_a_run_costs_no_run_and_counts_none_twice(command, system_ssp):
    """SIGKILL to a local worker process while it runs: Dask restarts it and runs the task again."""
    (command.cwd / "faults.toml").write_text(STUDY.format(stop=120.0, runs=6))
    out = command.cwd / "out"
    proc = _study(command, system_ssp, out, "--workers", "2")
    deadline = time.time() + 120
    workers = []
    while not workers:  # the spawned worker processes of the local cluster
        assert proc.poll() is None and time.time() < deadline
        workers = [p for p in psutil.Process(proc.pid).children() if "spawn_main" in _cmdline(p)]
        time.sleep(0.2)
    while not list(out.glob("runs/*/run.json")):  # a run finished: the others are under way
        assert proc.poll() is None and time.time() < deadline
        time.sleep(0.1)
    try:
        workers[0].send_signal(signal.SIGKILL)
    except psutil.NoSuchProcess:  # it ended meanwhile: nothing to kill, the outcome is checked the same
        pass
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    rows = _rows(out)
    assert sorted(r["run"] for r in rows) == [f"run-{i}" for i in range(6)] and {r["status"] for r in rows} == {"done"}


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_killed_scheduler_is_one_line_at_once_and_the_rerun_runs_the_rest(command, system_ssp):
    dask = shutil.which("dask", path=os.path.dirname(sys.executable))
    if dask is None:
        pytest.skip("the 'dask' command is not installed")
    (command.cwd / "faults.toml").write_text(STUDY.format(stop=300.0, runs=16))
    out = command.cwd / "out"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "cwd": command.cwd}

    def cluster():
        port = _port()
        scheduler = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                      "--no-dashboard"], **quiet)
        time.sleep(2.0)
        worker = subprocess.Popen([dask, "worker", f"tcp://127.0.0.1:{port}", "--nthreads", "1", "--no-dashboard",
                                   "--local-directory", str(command.cwd / f"w{port}")], **quiet)
        return f"tcp://127.0.0.1:{port}", [scheduler, worker]

    address, procs = cluster()
    try:
        proc = _study(command, system_ssp, out, "--scheduler", address)
        deadline = time.time() + 120
        while len(list(out.glob("runs/*/run.json"))) < 2:
            assert proc.poll() is None and time.time() < deadline, proc.communicate()
            time.sleep(0.1)
        procs[0].kill()
        killed = time.monotonic()
        _, err = proc.communicate(timeout=120)
        assert time.monotonic() - killed < 10.0
        assert proc.returncode == 2
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("vscmg: error: the scheduler went away after "), err
        first = {r["run"] for r in _rows(out) if r["status"] == "done"}
        assert 2 <= len(first) < 16 and "with the cluster back, rerun the same command" in lines[0]
    finally:
        for p in procs:
            p.kill()
            p.wait(timeout=20)
    address, procs = cluster()
    try:
        again = _study(command, system_ssp, out, "--scheduler", address)
        _, err = again.communicate(timeout=600)
        assert again.returncode == 0, err
        rows = _rows(out)
        assert sorted(r["run"] for r in rows) == sorted(f"run-{i:02d}" for i in range(16))
        assert {r["status"] for r in rows} == {"done", "skipped"} or {r["status"] for r in rows} == {"done"}
        assert f"({len(first)} from an earlier run)" in err  # exactly the missing ones ran
    finally:
        for p in procs:
            p.kill()
            p.wait(timeout=20)
