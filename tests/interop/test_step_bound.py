"""The torque-input sets need the drives' 1 ms (docs/model.md §16): every host that runs them at
the thesis' 0.1 s gets one error line naming the servo's stability bound at the first step, from
the drive FMU itself, instead of integrating garbage; at their declared step they run clean
(tests/interop/test_python_hosts.py, test_omsimulator.py)."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from vscmg.system.ssp_write import export_ssp

from .conftest import require_tool, run_tool
from .test_python_hosts import HOSTS, ROOT, _host_available

BOUND = "above the servo's stability bound: rate_gain = 300 1/s needs steps below 2/rate_gain = 0.00667 s"
SETS = ("tracking-torque", "hardware-realistic")


@pytest.fixture(scope="module")
def exported(system_ssp, tmp_path_factory):
    base = tmp_path_factory.mktemp("bound")
    return {name: export_ssp(system_ssp, base / f"{name}.ssp", name) for name in SETS}


@pytest.mark.parametrize("name", SETS)
@pytest.mark.parametrize("host", HOSTS)
def test_a_python_host_at_the_thesis_step_gets_the_bound(exported, tmp_path, host, name):
    why = _host_available(host)
    if why:
        pytest.skip(why)
    done = subprocess.run([sys.executable, "-m", "tests.interop.host_runner", host, str(exported[name]), name, "1",
                           "0.1", str(tmp_path / "out.npz"), "TorquePlant"], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    text = done.stdout + done.stderr
    assert f"GimbalMotors: error: a communication step of 0.1 s is {BOUND}" in text, text[-3000:]
    # fmpy and libcosim stop at the failed step; ecos runs on (it ignores an FMU's fmi2Fatal), but says it now
    assert done.returncode != 0 or host == "ecos", text[-3000:]


def _with_step(ssp: Path, step: str, target: Path) -> Path:
    """The archive with OMSimulator's fixed-step annotation set to ``step`` in every SSD."""
    with zipfile.ZipFile(ssp) as z, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as out:
        for info in z.infolist():
            data = z.read(info)
            if info.filename.endswith(".ssd"):
                data = data.replace(b'stepSize="0.001"', f'stepSize="{step}"'.encode())
            out.writestr(info, data)
    return target


def test_omsimulator_at_the_thesis_step_gets_the_bound(exported, tmp_path):
    omsimulator = require_tool("omsimulator")
    ssp = _with_step(exported["tracking-torque"], "0.1", tmp_path / "at-0.1.ssp")
    done = run_tool([omsimulator, "--stopTime=1", "--emitEvents=false", "--resultFile=result.mat", "--tempDir=tmp",
                     ssp], cwd=tmp_path, timeout=300)
    assert BOUND in done.stdout + done.stderr, (done.stdout + done.stderr)[-3000:]
