"""The vscmg command line, run as a user would (subprocess)."""

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.io import loadmat

from vscmg.system import workbench


def in_process(capsys, monkeypatch, cwd, *args) -> subprocess.CompletedProcess:
    """``vscmg ARGS`` in this process (for commands refused before any FMU loads): what a subprocess
    would give, without an interpreter's start-up per call."""
    from vscmg.cli.main import main

    monkeypatch.chdir(cwd)
    capsys.readouterr()
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:  # argparse
        code = exc.code
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess(args, code, out, err)


def vscmg(*args, cwd):
    return subprocess.run([sys.executable, "-m", "vscmg", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=300)


@pytest.mark.slow
def test_run_writes_every_output(system_ssp, tmp_path):
    done = vscmg("run", system_ssp, "--stop", "30", "--set", "Controller.k=50", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    out = tmp_path / "results" / "regulation-controller1"
    for name in ("results.csv", "results.mat", "results.npz", "summary.json", "response.png", "power.png"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] and summary["rows"] == 301 and summary["end_time_s"] == 30.0
    for key in ("attitude_error_final_deg", "settling_time_s", "peak_gimbal_rate_rad_s", "power_tracking_error_max_W",
                "momentum_drift_rel", "wall_time_s", "time_share"):
        assert key in summary
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time" and "Plant.beta[0]" in header and "Controller.delta" in header
    csv = np.loadtxt(out / "results.csv", delimiter=",", skiprows=1)
    mat = loadmat(out / "results.mat")
    npz = np.load(out / "results.npz")["data"]
    column = header.index("Plant.omega[2]")
    np.testing.assert_array_equal(csv[:, column], npz["Plant.omega[2]"])
    np.testing.assert_array_equal(mat["Plant_omega_2"].ravel(), npz["Plant.omega[2]"])
    assert "Plant.omega[2]" in [str(np.ravel(s)[0]) for s in mat["column_names"].ravel()]
    # a second run never overwrites the first
    again = vscmg("run", system_ssp, "--stop", "1", "--no-plots", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "results" / "regulation-controller1-2" / "summary.json").exists()
    assert json.loads((out / "summary.json").read_text())["rows"] == 301


@pytest.mark.slow
def test_compare_overlays_runs(system_ssp, tmp_path):
    for law in (1, 2):
        done = vscmg("run", system_ssp, "-p", f"regulation-controller{law}", "--stop", "20", "--no-plots",
                     "--out", f"law{law}", cwd=tmp_path)
        assert done.returncode == 0, done.stderr
    done = vscmg("compare", "law1", "law2", "--labels", "controller I", "controller II", "--out", "cmp",
                 cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "cmp" / "compare_response.png").stat().st_size > 10000
    assert (tmp_path / "cmp" / "compare_inputs.png").stat().st_size > 10000
    # a folder the user named keeps its earlier comparison unless --overwrite
    before = (tmp_path / "cmp" / "compare_response.png").read_bytes()
    again = vscmg("compare", "law2", "law1", "--out", "cmp", cwd=tmp_path)
    assert again.returncode == 2 and "'cmp' already holds results; choose another --out or pass --overwrite" \
        in again.stderr
    assert (tmp_path / "cmp" / "compare_response.png").read_bytes() == before
    assert vscmg("compare", "law2", "law1", "--out", "cmp", "--overwrite", cwd=tmp_path).returncode == 0
    # a run without the Controller's channels (another controller swapped in) is said, not drawn silently
    from numpy.lib import recfunctions

    from vscmg.results.files import load_result, write_result
    from vscmg.results.recording import Result

    law1 = load_result(tmp_path / "law1")
    dropped = [c for c in law1.columns if c.startswith("Controller.")]
    write_result(Result(recfunctions.drop_fields(law1.data, dropped, usemask=False), law1.meta), tmp_path / "bare")
    done = vscmg("compare", "law1", "bare", "--out", "cmp2", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "vscmg: warning: bare has no Controller.omega_err[1], Controller.Omega_dot_c[1], Controller.gamma_dot_d[1]" \
        in done.stderr, done.stderr


@pytest.mark.parametrize(
    "args, message",
    [
        (["run", "missing.ssp"], "SSP file 'missing.ssp' not found"),
        (["run", "{ssp}", "-p", "nope"], "no parameter set 'nope'"),
        (["run", "{ssp}", "--set", "Plant.nope=1"], "Plant has no variable 'nope'"),
        (["run", "{ssp}", "--set", "k=1"], "expected Component.variable=value"),
        (["run", "{ssp}", "--step", "-0.1"], "step must be positive"),
        (["run", "{ssp}", "--start", "10", "--stop", "5"], "stop time 5 must be after the start time 10"),
        (["run", "{ssp}", "--replace", "Plant=nope.fmu"], "file not found"),
        (["compare", "nowhere"], "no results at 'nowhere'"),
    ],
)
@pytest.mark.slow
def test_bad_input_is_one_line_and_leaves_nothing(system_ssp, tmp_path, args, message):
    (tmp_path / "corrupt.ssp").write_text("garbage")
    done = vscmg(*[a.format(ssp=system_ssp) for a in args], cwd=tmp_path)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vscmg: error: ") and message in lines[0], done.stderr
    assert not (tmp_path / "results").exists()


def test_corrupt_ssp_is_reported(tmp_path):
    (tmp_path / "corrupt.ssp").write_text("garbage")
    done = vscmg("run", "corrupt.ssp", cwd=tmp_path)
    assert done.returncode == 2 and "not an SSP archive" in done.stderr


@pytest.mark.slow
def test_failed_run_keeps_partial_results_marked_incomplete(system_ssp, tmp_path):
    done = vscmg("run", system_ssp, "--stop", "5", "--out", "boom", "--set", "Disturbance.model=sinusoidal",
                 "--set", "Disturbance.amplitude[2]=1e300", "--set", "Disturbance.frequency[2]=1", cwd=tmp_path)
    assert done.returncode == 1
    assert "Plant: fmi2DoStep failed at t = 0.1 s" in done.stderr and "marked incomplete" in done.stderr
    summary = json.loads((tmp_path / "boom" / "summary.json").read_text())
    assert summary["completed"] is False and "non-finite" in summary["error"] and summary["rows"] == 2


@pytest.mark.slow
def test_explicit_output_folder_is_not_overwritten_silently(system_ssp, tmp_path):
    assert vscmg("run", system_ssp, "--stop", "1", "--no-plots", "--out", "o", cwd=tmp_path).returncode == 0
    done = vscmg("run", system_ssp, "--stop", "1", "--no-plots", "--out", "o", cwd=tmp_path)
    assert done.returncode == 2 and "already holds results" in done.stderr
    assert vscmg("run", system_ssp, "--stop", "1", "--no-plots", "--out", "o", "--overwrite",
                 cwd=tmp_path).returncode == 0


def test_info_lists_the_system(system_ssp, tmp_path):
    done = vscmg("info", system_ssp, "--json", cwd=tmp_path)
    info = json.loads(done.stdout)
    assert info["parameter_set_descriptions"]["ipacs-battery"].startswith("The ipacs-orbit mission with a 1.5 kWh")
    readable = vscmg("info", system_ssp, cwd=tmp_path).stdout  # tables a person reads, with the descriptions
    assert "Parameter sets (vscmg run -p NAME; the default: regulation-controller1)" in readable
    row = next(line for line in readable.splitlines() if line.strip().startswith("sensors-estimated"))
    assert row.split()[1] == "estimator.ssd" and "MEKF" in row
    assert "  spacecraft.I_Ws  Controller, Plant, PowerSystem, TorquePlant, WheelMotors" in readable
    assert info["default_parameter_set"] == "regulation-controller1"
    assert sorted(info["components"]) == sorted(workbench.ALL_COMPONENTS)  # the variants' blocks too
    assert info["system_variants"] == {s.name: f"{s.variant}.ssd" for s in workbench.SETS if s.variant}
    assert info["system_variants"]["sensors-estimated"] == "estimator.ssd"
    table = vscmg("info", system_ssp, "PowerSystem", cwd=tmp_path)  # a component of a variant only
    assert table.returncode == 0 and "PowerSystem.array_area" in table.stdout


@pytest.mark.slow
def test_tracking_run_and_reference_table_round_trip(system_ssp, tmp_path):
    done = vscmg("run", system_ssp, "-p", "tracking-controller2", "--stop", "10", "--no-plots", "--out", "track",
                 cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    done = vscmg("reference-table", system_ssp, "-p", "tracking-controller2", "--stop", "20", "--step", "0.5",
                 "--out", "iridium.csv", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    header = (tmp_path / "iridium.csv").read_text().splitlines()[0]
    assert header.startswith("time,beta_r[0],") and header.endswith(",P_ref")
    done = vscmg("run", system_ssp, "-p", "tracking-controller2", "--stop", "10", "--no-plots", "--out", "table",
                 "--set", "Reference.mode=table", "--set", "Reference.table=iridium.csv", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    a = np.load(tmp_path / "track" / "results.npz")["data"]
    b = np.load(tmp_path / "table" / "results.npz")["data"]
    assert np.max(np.abs(a["Plant.omega[1]"] - b["Plant.omega[1]"])) < 1e-5
    bad = vscmg("reference-table", system_ssp, "--stop", "-1", "--out", "x.csv", cwd=tmp_path)
    assert bad.returncode == 2 and "must be after the start time" in bad.stderr


def test_info_lists_a_components_parameters(system_ssp, tmp_path):
    done = vscmg("info", system_ssp, "Disturbance", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    row = next(line for line in lines if line.startswith("Disturbance.amplitude[1] "))
    assert "parameter" in row and "Real" in row and "N.m" in row and "Sinusoid amplitude" in row
    assert any(line.startswith("Disturbance.tau_d[3] ") and "output" in line for line in lines)
    bad = vscmg("info", system_ssp, "Nope", cwd=tmp_path)
    assert bad.returncode == 2 and "has no component 'Nope'" in bad.stderr


def test_a_closed_pipe_ends_the_command_quietly(system_ssp, tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "vscmg", "info", str(system_ssp), "Plant"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader is gone before anything is written (like `| head` that has had enough)
    stderr = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert "Traceback" not in stderr and "BrokenPipeError" not in stderr, stderr
    assert proc.returncode == 141


def test_no_command_replaces_a_file_it_did_not_write_and_input_is_parsed_strictly(system_ssp, tmp_path, capsys,
                                                                                   monkeypatch):
    """export-ssp and reference-table refuse an existing --out without --overwrite (the user's
    edited table stays), an empty --out (run: the current folder) or -p, a --set or --replace given
    twice, and '3_5' (Python's float() reads 35) — each one line, exit 2, nothing written."""

    def vscmg(*args):
        return in_process(capsys, monkeypatch, tmp_path, *args)

    mine = tmp_path / "mine.ssp"
    mine.write_text("the user's own file")
    edited = tmp_path / "edited.csv"
    edited.write_text("time,beta_r[0]\n0,1\n")
    for args, words in (
        (("export-ssp", system_ssp, "-p", "tracking-controller2", "--out", mine), "exists; choose another file or "
                                                                                   "pass --overwrite"),
        (("reference-table", system_ssp, "--stop", "2", "--out", edited), "exists; choose another file"),
        (("export-ssp", system_ssp, "-p", "tracking-controller2", "--out", ""), "--out '': give a file name"),
        (("run", system_ssp, "--set", "Controller.k=35", "--set", "Controller.k=40"), "Controller.k is set twice"),
        (("run", system_ssp, "--replace", "Sensors=a.fmu", "--replace", "Sensors=b.fmu"), "Sensors is replaced twice"),
        (("run", system_ssp, "--set", "Controller.k=3_5"), "'3_5' is not a valid Real value"),
        (("run", system_ssp, "--out", ""), "--out '': give a folder name"),
        (("run", system_ssp, "-p", ""), "--parameters '': give a parameter set's name"),
        (("reference-table", system_ssp, "--stop", "10", "--step", "1e-7", "--out", "huge.csv"),
         "is a table of 1e+08 rows; at most 2e+06 are written"),
    ):
        done = vscmg(*args)
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 2 and len(lines) == 1 and words in lines[0], (args, done.stderr)
    assert mine.read_text() == "the user's own file" and edited.read_text() == "time,beta_r[0]\n0,1\n"
    assert not (tmp_path / "results").exists()
    done = vscmg("export-ssp", system_ssp, "-p", "tracking-controller2", "--out", mine, "--overwrite")
    assert done.returncode == 0 and mine.read_bytes()[:2] == b"PK", done.stderr


def test_unreadable_results_and_odd_replacements_are_one_line(system_ssp, tmp_path, capsys, monkeypatch):
    """A truncated or foreign results.npz in compare, and a --replace that is a symlink loop, a
    device or a folder: one line naming the file, exit 2, no traceback."""
    import os
    import subprocess
    import sys

    def vscmg(*args):
        return subprocess.run([sys.executable, "-m", "vscmg", *map(str, args)], cwd=tmp_path, capture_output=True,
                              text=True, timeout=120)

    good = tmp_path / "good"
    assert vscmg("run", system_ssp, "--stop", "1", "--no-plots", "-q", "--out", good).returncode == 0
    truncated, foreign = tmp_path / "truncated.npz", tmp_path / "foreign.npz"
    truncated.write_bytes((good / "results.npz").read_bytes()[:2000])
    foreign.write_text("not a table\n")
    os.symlink(tmp_path / "loop-b.fmu", tmp_path / "loop-a.fmu")
    os.symlink(tmp_path / "loop-a.fmu", tmp_path / "loop-b.fmu")
    (tmp_path / "folder.fmu").mkdir()
    for args, words in (  # (refused before any FMU loads: in this process)
        (("compare", good, truncated), f"'{truncated}' is not a results.npz that vscmg run wrote"),
        (("compare", good, foreign), f"'{foreign}' is not a results.npz that vscmg run wrote"),
        (("run", system_ssp, "--replace", "Sensors=loop-a.fmu"), "--replace Sensors=loop-a.fmu: cannot follow its "
                                                                 "links"),
        (("run", system_ssp, "--replace", "Sensors=/dev/null"), "not a regular file"),
        (("run", system_ssp, "--replace", "Sensors=folder.fmu"), "a folder, not an FMU file"),
    ):
        done = in_process(capsys, monkeypatch, tmp_path, *args)
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 2 and len(lines) == 1 and words in lines[0], (args, done.stderr)


@pytest.mark.slow
def test_a_closed_or_full_standard_output_keeps_the_results(system_ssp, tmp_path):
    """Both ended in a traceback at the final line; a closed descriptor 1 could also have been
    taken by the first file the command opened."""
    import os

    args = [sys.executable, "-m", "vscmg", "run", str(system_ssp), "--stop", "2", "--no-plots"]
    closed = subprocess.run([*args, "--out", "closed"], cwd=tmp_path, stdin=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, timeout=300, preexec_fn=lambda: os.close(1))
    assert closed.returncode == 0 and "Traceback" not in closed.stderr, closed.stderr
    assert (tmp_path / "closed" / "results.npz").is_file()
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full on this platform to fill standard output")
    with open("/dev/full", "w") as full:
        proc = subprocess.run([*args, "--out", "full"], cwd=tmp_path, stdout=full, stderr=subprocess.PIPE,
                              text=True, timeout=300)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("vscmg: error: cannot write to standard output")
    assert (tmp_path / "full" / "results.npz").is_file() and (tmp_path / "full" / "summary.json").is_file()


def test_a_path_is_printed_as_the_user_typed_it_in_an_ascii_locale(tmp_path):
    """Under LC_ALL=C without UTF-8 mode, 'dür' was printed as 'd\\udcc3\\udcbcr'."""
    import os

    env = {**os.environ, "LC_ALL": "C", "PYTHONCOERCECLOCALE": "0", "PYTHONUTF8": "0"}
    proc = subprocess.run([sys.executable, "-m", "vscmg", "run", "dür/none.ssp"], cwd=tmp_path, env=env,
                          capture_output=True, timeout=120)
    assert proc.returncode == 2
    assert b"'d\xc3\xbcr/none.ssp' not found" in proc.stderr and b"\\udc" not in proc.stderr, proc.stderr


@pytest.mark.slow
def test_a_long_reference_table_stops_at_an_interrupt_and_writes_nothing(system_ssp, tmp_path):
    """2e6 rows took 70 s, ignored SIGINT and SIGTERM, and wrote the table anyway."""
    import signal
    import time

    proc = subprocess.Popen([sys.executable, "-m", "vscmg", "reference-table", str(system_ssp), "-p",
                             "tracking-controller1", "--stop", "1999", "--step", "0.001", "--out", "big.csv"],
                            cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    time.sleep(3.0)  # set up and computing
    sent = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert time.monotonic() - sent < 10.0  # at the next 4096 points, or the next 65536 rows written
    assert proc.returncode == 130 and err.strip().endswith("vscmg: interrupted (SIGTERM); no table written"), err
    assert list(tmp_path.iterdir()) == []
