"""Runs that share an output folder: one gets it, the other a clear error or its own folder, never a silent loss."""

import json
import time

import pytest


def _wait(procs):
    return [(p.wait(timeout=300), p.stdout.read(), p.stderr.read()) for p in procs]


def test_two_runs_into_one_explicit_folder(system_ssp, command):
    first = command.start("run", system_ssp, "--stop", "50", "--no-plots", "--out", "shared")
    while not (command.cwd / "shared" / ".vscmg.lock").exists():
        assert first.poll() is None
        time.sleep(0.01)
    second = command.start("run", system_ssp, "--stop", "20", "--no-plots", "--out", "shared")
    (code1, _, err1), (code2, _, err2) = _wait([first, second])
    assert code1 == 0, err1
    assert code2 == 2 and len(err2.strip().splitlines()) == 1, err2
    assert "is being written by another vscmg run (process" in err2 or "already holds results" in err2
    summary = json.loads((command.cwd / "shared" / "summary.json").read_text())
    assert summary["completed"] and summary["end_time_s"] == 50.0  # the first run's results are intact
    assert command.leftovers() == []


def test_two_runs_into_the_default_folder_get_one_each(system_ssp, command):
    procs = [command.start("run", system_ssp, "--stop", "10", "--no-plots") for _ in range(2)]
    for code, _, err in _wait(procs):
        assert code == 0, err
    folders = sorted(p.name for p in (command.cwd / "results").iterdir())
    assert folders == ["regulation-controller1", "regulation-controller1-2"]
    for name in folders:
        assert json.loads((command.cwd / "results" / name / "summary.json").read_text())["completed"]
        assert not (command.cwd / "results" / name / ".vscmg.lock").exists()


def test_a_lock_left_by_a_dead_process_is_taken_over(system_ssp, command):
    out = command.cwd / "stale"
    out.mkdir()
    (out / ".vscmg.lock").write_text("999999999\n")  # no such process
    done = command.run("run", system_ssp, "--stop", "1", "--no-plots", "--out", "stale")
    assert done.returncode == 0, done.stderr
    assert not (out / ".vscmg.lock").exists()


@pytest.mark.slow
def test_overwrite_removes_the_earlier_runs_files(system_ssp, command):
    assert command.run("run", system_ssp, "--stop", "2", "--out", "o").returncode == 0
    assert (command.cwd / "o" / "response.png").exists()
    (command.cwd / "o" / "notes.txt").write_text("mine")
    again = command.run("run", system_ssp, "--stop", "1", "--no-plots", "--out", "o")
    assert again.returncode == 2 and "already holds results" in again.stderr
    done = command.run("run", system_ssp, "--stop", "1", "--no-plots", "--out", "o", "--overwrite")
    assert done.returncode == 0, done.stderr
    names = sorted(p.name for p in (command.cwd / "o").iterdir())
    assert names == ["notes.txt", "results.csv", "results.mat", "results.npz", "summary.json"]
