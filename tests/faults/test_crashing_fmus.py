"""A replacement FMU that segfaults, never returns or calls exit() inside fmi2DoStep at t >= 5 s
(the C example with its fault injection, built here): ``vscmg run`` keeps every row computed
before, says where it happened, removes its temporary folders and leaves no process behind; a
study records that run as failed with the same reason and completes the others."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest

ROOT = Path(__file__).resolve().parents[2]
KINDS = {"segfault": 1, "hang": 2, "exit": 3}
REASONS = {"segfault": "Disturbance crashed (SIGSEGV) in fmi2DoStep at t = 5 s",
           "hang": "Disturbance did not return from fmi2DoStep within 2 s (--step-timeout) at t = 5 s",
           "exit": "Disturbance ended the process (exit status 3) in fmi2DoStep at t = 5 s"}


@pytest.fixture(scope="module")
def faulty(tmp_path_factory) -> dict[str, Path]:
    if shutil.which("cc") is None:
        pytest.skip("no C compiler 'cc' to build the faulty native FMUs")
    sys.path.insert(0, str(ROOT / "examples" / "native_disturbance"))
    try:
        import build
    finally:
        sys.path.pop(0)
    base = tmp_path_factory.mktemp("faulty-native")
    return {kind: build.build(base / f"{kind}.fmu", 4, "cc", ("FAULT_AT=5.0", f"FAULT_KIND={code}"))
            for kind, code in KINDS.items()}


def processes_mentioning(text: str) -> list[int]:
    found = []
    for p in psutil.process_iter(["cmdline"]):
        try:
            if any(text in part for part in (p.info["cmdline"] or [])):
                found.append(p.pid)
        except psutil.Error:
            pass
    return found


def assert_partial_run(out: Path, reason: str) -> None:
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False and summary["error"] == reason
    assert summary["rows"] == 51 and summary["end_time_s"] == 5.0  # t = 0 .. 5 s, every row kept
    data = np.load(out / "results.npz")["data"]
    np.testing.assert_allclose(data["time"], np.arange(51) * 0.1, atol=1e-12)
    assert len((out / "results.csv").read_text().splitlines()) == 52
    assert sorted(p.name for p in out.iterdir()) == ["results.csv", "results.mat", "results.npz", "summary.json"]


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_vscmg_run_survives_the_fmu(command, system_ssp, faulty, kind):
    out = command.cwd / f"out-{kind}"
    extra = ["--step-timeout", "2"] if kind == "hang" else []
    done = command.run("run", system_ssp, "--stop", "20", "--replace", f"Disturbance={faulty[kind]}", "--out", out,
                       "--no-plots", *extra, timeout=120)
    assert done.returncode == 1, done.stderr
    assert done.stderr.splitlines() == [f"vscmg: error: {REASONS[kind]} (results up to t = 5 s written to {out}, "
                                        "marked incomplete)"]
    assert_partial_run(out, REASONS[kind])
    assert command.leftovers() == []
    assert processes_mentioning(str(out)) == []


@pytest.mark.slow
def test_ctrl_c_ends_a_hung_fmu_and_keeps_the_rows(command, system_ssp, faulty):
    out = command.cwd / "out-interrupted"
    proc = subprocess.Popen([sys.executable, "-m", "vscmg", "run", str(system_ssp), "--stop", "20", "--replace",
                             f"Disturbance={faulty['hang']}", "--out", str(out), "--no-plots"], cwd=command.cwd,
                            env=command.env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    spool, size, still = out / ".results.spool", -1, 0
    deadline = time.time() + 60
    while still < 5 and time.time() < deadline:  # until the rows stop coming: it hangs at t = 5 s
        now = spool.stat().st_size if spool.is_file() else 0
        still = still + 1 if now == size and now > 0 else 0
        size = now
        time.sleep(0.1)
    assert still >= 5, "the run never got to the hang"
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # a Ctrl-C in its terminal
    _, err = proc.communicate(timeout=60)
    ended = time.monotonic() - t0
    assert proc.returncode == 130, err
    assert ended < 5.0, ended  # about 1.3 s here: 1 s of grace for the stuck call, then the files
    assert err.splitlines()[0] == "vscmg: warning: Disturbance did not return from fmi2DoStep at t = 5 s; the " \
                                  "run was stopped there"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["completed"] is False and summary["rows"] == 51
    assert command.leftovers() == [] and processes_mentioning(str(out)) == []


@pytest.mark.slow
def test_a_study_records_the_broken_runs_and_completes_the_others(command, system_ssp, faulty):
    study = command.cwd / "faults.toml"
    variants = "".join(f'[[variant]]\nname = "{kind}"\nreplace = {{ "Disturbance" = "{path}" }}\n'
                       for kind, path in faulty.items())
    study.write_text(f'name = "faults"\nper_run_figures = false\n[base]\nstop = 10.0\nstep_timeout = 2.0\n'
                     f'[[variant]]\nname = "fine"\n{variants}[[variant]]\nname = "fine-too"\n')
    out = command.cwd / "study"
    done = command.run("study", study, "--ssp", system_ssp, "--out", out, "--workers", "2", "--quiet", timeout=600)
    assert done.returncode == 1, done.stderr  # some runs failed
    status = {}
    for name in ("fine", "fine-too", *KINDS):
        info = json.loads((out / "runs" / name / "run.json").read_text())
        status[name] = (info["status"], info["error"])
    assert status["fine"] == ("done", None) and status["fine-too"] == ("done", None)
    for kind in KINDS:
        assert status[kind] == ("failed", REASONS[kind]), status[kind]
        assert json.loads((out / "runs" / kind / "summary.json").read_text())["rows"] == 51
    assert "2 of 5 runs finished" in done.stderr
    for kind in KINDS:  # the terminal says why, grouped by reason, naming the runs
        assert f"vscmg: 1 run(s) failed: {REASONS[kind]} ({kind})" in done.stderr, done.stderr
    # what stays on purpose: the workers' cache of shipped files and Dask's scratch space
    assert set(command.leftovers()) <= {f"vscmg-worker-{os.getuid()}", "dask-scratch-space"}
    assert processes_mentioning(str(out)) == []
