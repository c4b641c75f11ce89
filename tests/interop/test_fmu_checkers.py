"""Every FMU in the FMU Compliance Checker and in fmusim: no errors, and the host exits with status 0."""

import pytest

from vscmg.workbench import COMPONENTS

from .conftest import require_tool, run_tool


@pytest.mark.parametrize("name", COMPONENTS)
def test_fmucheck_passes_and_exits_cleanly(fmus, tmp_path, name):
    fmucheck = require_tool("fmucheck")
    done = run_tool([fmucheck, "-k", "cs", "-l", "3", "-e", tmp_path / "check.log", "-o", tmp_path / "out.csv",
                     fmus[name]], cwd=tmp_path)
    log = (tmp_path / "check.log").read_text(errors="replace")
    assert done.returncode == 0, (done.returncode, log[-2000:])
    assert "0 Error(s)" in log and "0 Warning(s)" in log, log[-2000:]
    rows = (tmp_path / "out.csv").read_text().strip().splitlines()
    assert len(rows) > 10  # it simulated (the FMU's DefaultExperiment, 1000 s)


@pytest.mark.parametrize("name", COMPONENTS)
def test_fmusim_runs_100_s_and_exits_cleanly(fmus, tmp_path, name):
    fmusim = require_tool("fmusim")
    done = run_tool([fmusim, "--interface-type", "cs", "--stop-time", "100", "--output-interval", "0.1",
                     "--output-file", tmp_path / "out.csv", fmus[name]], cwd=tmp_path)
    assert done.returncode == 0, (done.returncode, done.stdout[-1000:], done.stderr[-1000:])
    rows = (tmp_path / "out.csv").read_text().strip().splitlines()
    assert len(rows) == 1002  # header + t = 0, 0.1, ..., 100


def test_native_disturbance_passes_fmucheck(tmp_path):
    """The C example FMU (examples/native_disturbance) as the checker sees it."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    fmucheck = require_tool("fmucheck")
    if shutil.which("cc") is None:
        pytest.skip("no C compiler 'cc' to build the native FMU")
    fmu = tmp_path / "Disturbance.fmu"
    build = Path(__file__).resolve().parents[2] / "examples" / "native_disturbance" / "build.py"
    subprocess.run([sys.executable, str(build), "--out", str(fmu)], check=True, capture_output=True)
    done = run_tool([fmucheck, "-k", "cs", "-l", "3", "-e", tmp_path / "check.log", "-o", tmp_path / "out.csv", fmu],
                    cwd=tmp_path)
    log = (tmp_path / "check.log").read_text(errors="replace")
    assert done.returncode == 0 and "0 Error(s)" in log and "0 Warning(s)" in log, log[-2000:]
