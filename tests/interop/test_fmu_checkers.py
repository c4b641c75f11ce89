"""Every FMU in the FMU Compliance Checker and in fmusim: no errors, and the host exits with status 0."""

import pytest

from vscmg.system.workbench import ALL_COMPONENTS, PARAMETER_SETS, TORQUE_STEP, TORQUE_STEP_SETS

from .conftest import require_tool, run_tool


@pytest.mark.parametrize("name", ALL_COMPONENTS)
def test_fmucheck_passes_and_exits_cleanly(fmus, tmp_path, name):
    fmucheck = require_tool("fmucheck")
    done = run_tool([fmucheck, "-k", "cs", "-l", "3", "-e", tmp_path / "check.log", "-o", tmp_path / "out.csv",
                     fmus[name]], cwd=tmp_path)
    log = (tmp_path / "check.log").read_text(errors="replace")
    assert done.returncode == 0, (done.returncode, log[-2000:])
    assert "0 Error(s)" in log and "0 Warning(s)" in log, log[-2000:]
    rows = (tmp_path / "out.csv").read_text().strip().splitlines()
    assert len(rows) > 10  # it simulated (the FMU's DefaultExperiment, 1000 s)


@pytest.mark.parametrize("name", ALL_COMPONENTS)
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


def _fmusim(fmusim, fmu, folder, values: dict[str, str], stop: float = 20.0, step: float = 0.1):
    folder.mkdir(parents=True, exist_ok=True)
    args = [fmusim, "--interface-type", "cs", "--stop-time", f"{stop:g}", "--output-interval", f"{step:g}",
            "--output-file", folder / "out.csv"]
    for name, value in values.items():
        args += ["--start-value", name, value]
    done = run_tool([*args, fmu], cwd=folder)
    return done, folder / "out.csv"


def _set_values(system_ssp) -> dict[str, dict[str, dict[str, str]]]:
    """Every shipped set's values, per component, by the component's own variable names."""
    from vscmg.cosim.ssp import read_parameter_set, read_system

    system = read_system(system_ssp)
    out: dict = {}
    for name in system.parameter_sets:
        for full, _, value in read_parameter_set(system, name):
            component, variable = full.split(".", 1)
            out.setdefault(name, {}).setdefault(component, {})[variable] = value
    return out


SERVO_FMUS = ("WheelMotors", "GimbalMotors", "TorquePlant")
CHANGED_OUTPUTS = {("tracking-controller1", "Reference"), ("tracking-controller2", "Reference"),
                   ("sensors-realistic", "Sensors"), ("ipacs-orbit", "Reference"), ("ipacs-battery", "Reference")}
"""(set, FMU) whose outputs alone, with no inputs connected, show the set's values."""


@pytest.mark.parametrize("name", PARAMETER_SETS)
def test_fmusim_runs_every_fmu_with_every_set(fmus, system_ssp, tmp_path, name):
    """Each FMU alone in fmusim with a shipped set's values as start values: exit 0, and where the
    FMU's outputs can show it without inputs, a trajectory other than its defaults'."""
    import numpy as np

    fmusim = require_tool("fmusim")
    values = _set_values(system_ssp)[name]
    for component, given in values.items():
        # the servo drives of the torque-input sets at their declared 1 ms (they refuse 0.1 s: test_step_bound)
        servo = name in TORQUE_STEP_SETS and component in SERVO_FMUS
        done, out = _fmusim(fmusim, fmus[component], tmp_path / component, given,
                            *((2.0, TORQUE_STEP) if servo else ()))
        assert done.returncode == 0, (component, done.stdout[-1000:], done.stderr[-1000:])
        if (name, component) in CHANGED_OUTPUTS:
            plain, plain_out = _fmusim(fmusim, fmus[component], tmp_path / f"{component}-defaults", {})
            assert plain.returncode == 0
            ours = np.genfromtxt(out, delimiter=",", skip_header=1)
            theirs = np.genfromtxt(plain_out, delimiter=",", skip_header=1)
            assert ours.shape == theirs.shape and np.max(np.abs(ours - theirs)) > 1e-6, component
