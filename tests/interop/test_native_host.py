"""The FMUs loaded by a non-Python host (a small C program), as other FMI tools load them.

pythonfmu binaries do not link libpython: the host must preload it (LD_PRELOAD) and
tell the embedded interpreter where Python and the packages are (PYTHONHOME,
PYTHONPATH).  README.md documents the same recipe.
"""

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

HOST_SOURCE = Path(__file__).parent / "host" / "fmu_host.c"


def libpython() -> Path:
    path = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    assert path.suffix == ".so" or ".so." in path.name, f"this Python has no shared libpython ({path})"
    return path


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    compiler = shutil.which("cc") or shutil.which("gcc")
    assert compiler, "a C compiler is needed to build the native FMI host"
    exe = tmp_path_factory.mktemp("host") / "fmu_host"
    subprocess.run([compiler, "-O1", "-o", str(exe), str(HOST_SOURCE), "-ldl"], check=True)
    return exe


def native_run(host, fmu: Path, tmp_path, names, steps=10, step=0.1):
    md = read_model_description(str(fmu))
    folder = tmp_path / fmu.stem
    with zipfile.ZipFile(fmu) as z:
        z.extractall(folder)
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    env = dict(os.environ)
    env["LD_PRELOAD"] = str(libpython())
    env["PYTHONHOME"] = sys.base_prefix
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p.endswith("site-packages"))
    library = folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    done = subprocess.run(
        [str(host), str(library), (folder / "resources").as_uri(), md.guid, str(steps), str(step)]
        + [str(vrs[n]) for n in names],
        capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert done.returncode == 0, (done.returncode, done.stderr)  # a clean exit too (docs/fmu-exit.md)
    return np.loadtxt(done.stdout.splitlines())


@pytest.mark.parametrize("name", ["Reference", "Controller", "WheelMotors", "GimbalMotors", "Plant", "Sensors",
                                  "Disturbance"])
def test_every_fmu_runs_and_exits_cleanly_in_a_native_host(host, fmus, tmp_path, name):
    md = read_model_description(str(fmus[name]))
    first_output = next(v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real")
    for _ in range(3):  # the exit abort this guards against was intermittent
        rows = native_run(host, fmus[name], tmp_path, [first_output], steps=20)
        assert rows.shape == (21, 2) and np.all(np.isfinite(rows))


def test_plant_runs_in_a_native_host(host, fmus, tmp_path):
    rows = native_run(host, fmus["Plant"], tmp_path, ["H_norm", "Omega[1]", "beta[0]"])
    assert rows.shape == (11, 4)
    np.testing.assert_allclose(rows[:, 1], 7646.599671, rtol=1e-9)
    np.testing.assert_allclose(rows[:, 2], 50000 * 2 * np.pi / 60, rtol=1e-12)


def test_reference_runs_in_a_native_host(host, fmus, tmp_path):
    rows = native_run(host, fmus["Reference"], tmp_path, ["P_ref", "beta_r[0]"], steps=70, step=10.0)
    profile = dict(zip(rows[:, 0], rows[:, 1], strict=True))
    assert profile[0.0] == 1000.0 and profile[400.0] == -680.0 and profile[620.0] == -1500.0
    assert np.all(rows[:, 2] == 1.0)
