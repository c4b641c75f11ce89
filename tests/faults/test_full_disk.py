"""A full disk and a kill -9 while writing: one line that says what was written, what was not and
how much space it needed; a folder whose files are each complete; leftovers of a killed run
removed by the next run into its folder (or --overwrite)."""

import json
import os
import re
import signal
import subprocess
import time

import psutil
import pytest


@pytest.fixture
def small_disk(tmp_path):
    """A tmpfs of 2 MiB (root only: mounting needs it)."""
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    mount = tmp_path / "small"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)], capture_output=True,
                          text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=False)


def test_a_spool_that_cannot_fit_is_refused_before_the_run(command, system_ssp, small_disk):
    done = command.run("run", system_ssp, "--out", small_disk / "run", "--no-plots")
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and re.search(r"the run would spool \d+\.\d MiB of results to '.*', which has "
                                         r"\d+\.\d (KiB|MiB) free; free some space", lines[0]), lines
    assert list(small_disk.iterdir()) == []


def test_a_disk_that_fills_while_writing_is_one_line_and_a_folder_that_says_so(command, system_ssp, small_disk):
    out = small_disk / "run"
    done = command.run("run", system_ssp, "--stop", "100", "--out", out)
    assert done.returncode == 1, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    line = lines[0]
    assert line.startswith(f"vscmg: error: cannot write the results into '{out}': No space left on device; written: ")
    assert "not written: " in line and "they need about " in line and " free)" in line
    present = sorted(p.name for p in out.iterdir())
    assert not [p for p in present if p.startswith(".")], present  # no temporary file, no spool, no lock
    summary = json.loads((out / "summary.json").read_text())
    assert sorted(summary["files_written"]) == sorted(set(present) - {"summary.json"})
    assert summary["files_not_written"] and summary["write_error"] == "No space left on device"
    assert command.leftovers() == []


@pytest.mark.slow
def test_leftovers_of_a_killed_run_are_removed_by_the_next_run(command, system_ssp):
    out = command.cwd / "run"
    proc = command.start("run", system_ssp, "--stop", "1000", "--out", out)
    deadline = time.time() + 120
    while not list(out.glob(".results.csv.*.background")) or not (out / ".results.spool").is_file():
        assert proc.poll() is None and time.time() < deadline
        time.sleep(0.05)
    time.sleep(0.5)  # the run and its CSV helper are writing
    for pid in [proc.pid, *(c.pid for c in psutil.Process(proc.pid).children(recursive=True))]:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    proc.communicate()
    left = sorted(p.name for p in out.iterdir())
    assert ".results.spool" in left and any(n.endswith(".background") for n in left), left
    assert [n for n in command.leftovers() if n.startswith("vscmg-ssp-")], command.leftovers()
    again = command.run("run", system_ssp, "--stop", "5", "--out", out, "--no-plots")
    assert again.returncode == 0, again.stderr
    assert command.leftovers() == []  # the killed run's extracted FMUs went with the next command
    assert sorted(p.name for p in out.iterdir()) == ["results.csv", "results.mat", "results.npz", "summary.json"]
    # and --overwrite removes them too
    (out / ".results.mat.999999.background").write_text("partial")
    (out / ".results.npz.x1y2.part").write_text("partial")
    third = command.run("run", system_ssp, "--stop", "5", "--out", out, "--no-plots", "--overwrite")
    assert third.returncode == 0, third.stderr
    assert sorted(p.name for p in out.iterdir()) == ["results.csv", "results.mat", "results.npz", "summary.json"]


@pytest.mark.slow
def test_a_campaign_on_a_full_disk_gives_the_reason_once_for_all_its_runs(command, system_ssp, small_disk):
    """It printed '0 of 6 runs finished, 6 failed' and each run only 'OSError: [Errno 28]'."""
    study = command.cwd / "six.toml"
    study.write_text('name = "six"\noutputs = ["npz", "csv"]\n[base]\nstop = 120.0\n[[variant]]\nname = "a"\n'
                     '[montecarlo]\nruns = 4\n[[montecarlo.disperse]]\nparameter = "Sensors.seed"\n'
                     'distribution = "seed"\n')
    done = command.run("study", study, "--ssp", system_ssp, "--out", small_disk / "six", "-j", "1", "-q")
    assert done.returncode in (1, 2), done.stderr  # runs failed, or the study's own files could not be written
    assert "Traceback" not in done.stderr and "Errno" not in done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) <= 2, lines
    assert "no space left on the disk of" in lines[-1].lower() or "No space left on device" in lines[-1], lines
    if done.returncode == 1:
        assert lines[-1].startswith("vscmg: 4 run(s) failed: no space left on the disk of "), lines


@pytest.mark.slow
def test_a_home_that_cannot_be_written_leaves_no_matplotlib_folder(command, system_ssp):
    import sys

    if not os.path.isdir("/proc/self"):
        pytest.skip("needs /proc for a HOME that nobody, root included, can create")
    env = {k: v for k, v in command.env().items() if k not in ("XDG_CONFIG_HOME", "XDG_CACHE_HOME", "MPLCONFIGDIR",
                                                                "VSCMG_CACHE")}
    env["HOME"] = "/proc/no-such-home"
    done = subprocess.run([sys.executable, "-m", "vscmg", "run", str(system_ssp), "--stop", "2", "--out", "run"],
                          cwd=command.cwd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "Matplotlib created a temporary" not in done.stderr and (command.cwd / "run" / "response.png").is_file()
    assert command.leftovers() == []
