"""Every shipped parameter set in the Python FMI hosts that install from PyPI: fmpy's
``simulate_ssp``, libcosim (``libcosimpy``) and ecos (``ecospy``), each run as its user would
(tests/interop/host_runner.py, one process per run) on the SSP that ``vscmg export-ssp`` writes.

All three step every FMU from the outputs of the previous step (Jacobi), so they are compared
with ``vscmg run --mode jacobi``:

* libcosim and ecos make the inputs consistent in Initialization Mode, as our Jacobi mode does
  at t0, and reproduce it: ecos bit for bit, libcosim to round-off (it passes times as integer
  nanoseconds, exactly k x 0.1 s, where we pass t0 + k h; measured <= 2e-13 of each signal's
  scale over 50 s of every set, so the bound 1e-10 leaves a margin of 500 and still sees any
  protocol difference, which starts at 1e-6);
* fmpy starts every connection at zero and reads no output in Initialization Mode: the
  Controller sees no attitude for two steps and its first command reaches the plant four steps
  after ours.  With a fixed reference, ideal sensors and stateless motors the spacecraft rests
  meanwhile and fmpy's trajectory is ours four rows later, bit for bit; otherwise the late
  start meets a reference that has moved on, a DC armature that has not yet been driven, or
  sensor noise drawn for another state, and the trajectories differ by at most 3.1e-3 of a
  signal's scale over 50 s (measured), against 2e-2 .. 1.6 between one set and the default.
"""

import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from vscmg.cosim.service import run
from vscmg.cosim.ssp import read_parameter_set, read_system
from vscmg.system import workbench
from vscmg.system.ssp_write import export_ssp

from .host_runner import READ_BACK, state

HOSTS = ("fmpy", "libcosim", "ecos")
STOP, STEP = 50.0, 0.1
SETS = workbench.PARAMETER_SETS
TORQUE_STOP = 1.0
"""Length [s] of the torque-input sets' runs: 1000 steps of their 1 ms."""


def grid(name: str) -> tuple[float, float, str]:
    """(stop, step, plant) of a set's runs: the torque-input sets step at 1 ms on the TorquePlant."""
    if name in workbench.TORQUE_STEP_SETS:
        return TORQUE_STOP, workbench.TORQUE_STEP, workbench.TORQUE_PLANT
    return STOP, STEP, "Plant"
EXACT, ROUND_OFF, LATE_START = 1e-12, 1e-10, 5e-3
FMPY_LAG = 4
FMPY_EXTRA_LAG = {"sensors-estimated": 1, "hardware-realistic": 1}
"""Sets with one more feedthrough block (the Estimator) between the Sensors and the Controller: in
fmpy's zero start the attitude reaches the Controller one step later."""
FMPY_LATE_START = {"sensors-estimated": 3e-2}
"""fmpy's late start with the estimator: the filter starts from a star-tracker sample drawn a step
later, for another state, and its first seconds differ more (measured 1.5e-2 of a gimbal rate's
scale over 50 s)."""
FMPY_EXACT = ("regulation-controller1", "regulation-controller2", "actuators-gain")
ROOT = Path(__file__).resolve().parents[2]


def _host_available(host: str) -> str | None:
    """Why ``host`` cannot run here, or None."""
    module = {"fmpy": "fmpy", "libcosim": "libcosimpy", "ecos": "ecospy"}[host]
    done = subprocess.run([sys.executable, "-c", f"import {module}"], capture_output=True, text=True)
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines() or ["?"]
        return f"{module} does not import here ({lines[-1]}); `pip install -e '.[test]'` installs it" + (
            " and ecos needs the system TBB runtime (apt-get install libtbb12)" if host == "ecos" else "")
    return None


def _run_host(host: str, ssp: Path, name: str, out: Path) -> tuple[subprocess.CompletedProcess, Path]:
    stop, step, plant = grid(name)
    done = subprocess.run([sys.executable, "-m", "tests.interop.host_runner", host, str(ssp), name, f"{stop:g}",
                           f"{step:g}", str(out), plant], cwd=ROOT, capture_output=True, text=True, timeout=900)
    return done, out


@pytest.fixture(scope="module")
def exported(system_ssp, tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("exported")
    return {name: export_ssp(system_ssp, base / f"{name}.ssp", name) for name in SETS}


@pytest.fixture(scope="module")
def host_runs(exported, tmp_path_factory):
    """Every set in every available host, two processes at a time, started at the first use."""
    base = tmp_path_factory.mktemp("hosts")
    missing = {host: _host_available(host) for host in HOSTS}
    pool = ThreadPoolExecutor(max_workers=2)
    futures = {(host, name): pool.submit(_run_host, host, ssp, name, base / f"{host}-{name}.npz")
               for name, ssp in exported.items() for host in HOSTS if missing[host] is None}
    pool.shutdown(wait=False)
    return futures, missing


@pytest.fixture(scope="module")
def jacobi_runs(system_ssp):
    """Our own Jacobi runs of every set (the default among them), computed once."""
    cache = {}

    def get(name):
        if name not in cache:
            stop, step, _ = grid(name)
            # these hosts step every FMU at one step: so do we here (the set's slower blocks too)
            cache[name] = run(system_ssp, parameters=name, stop=stop, step=step, output_interval=step, mode="jacobi",
                              rates=workbench.single_rate(name, step))
        return cache[name]

    return get


def scaled_difference(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |a - b| relative to the signal's scale max(1, max |b|) (wheel speeds: relative)."""
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def error_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if "error" in line.lower() or "fatal" in line.lower()
            or "[warning]" in line.lower() or "traceback" in line.lower()]


@pytest.mark.parametrize("name", SETS)
@pytest.mark.parametrize("host", HOSTS)
def test_host_runs_the_set_and_reproduces_the_workbench(host_runs, jacobi_runs, exported, host, name):
    futures, missing = host_runs
    if missing[host]:
        pytest.skip(missing[host])
    done, out = futures[(host, name)].result()
    assert done.returncode == 0, (done.returncode, done.stdout[-2000:], done.stderr[-3000:])
    assert error_lines(done.stdout + done.stderr) == []
    theirs = dict(np.load(out))
    ours, default = jacobi_runs(name), jacobi_runs(workbench.DEFAULT_PARAMETER_SET)
    stop, step, plant = grid(name)
    columns = state(plant)
    n = len(theirs["time"])
    assert n == round(stop / step)
    np.testing.assert_allclose(theirs["time"], ours["time"][1:n + 1], rtol=0, atol=1e-9)

    # the set was applied: what it selects reads back from the host, and it moves the trajectory
    values = {full: int(v) for full, kind, v in read_parameter_set(read_system(exported[name]), name)
              if kind == "Integer"}
    for column in READ_BACK:
        if f"parameter:{column}" in theirs:
            assert int(theirs[f"parameter:{column}"]) == values.get(column, 1), column

    if host == "fmpy":
        extra = FMPY_EXTRA_LAG.get(name, 0)
        lag = FMPY_LAG + extra
        np.testing.assert_array_equal(theirs["Controller.inputs_valid"][:3 + extra], [0] * (2 + extra) + [1])
        bound = EXACT if name in FMPY_EXACT else FMPY_LATE_START.get(name, LATE_START)
        worst = {c: scaled_difference(theirs[c][lag:], ours[c][1:n + 1 - lag]) for c in columns}
    else:
        np.testing.assert_array_equal(theirs["Controller.inputs_valid"], 1)  # consistent from t0
        bound = ROUND_OFF
        worst = {c: scaled_difference(theirs[c], ours[c][1:n + 1]) for c in columns}
    assert max(worst.values()) <= bound, {c: d for c, d in worst.items() if d > bound}

    if plant != "Plant":  # another system: its plant's columns and the read-back show the set applied
        return
    moved = max(scaled_difference(ours[c], default[c]) for c in columns)
    if name != workbench.DEFAULT_PARAMETER_SET and moved > 0.0:  # controller II regulates as I does
        assert moved > 2 * bound, (name, moved)
