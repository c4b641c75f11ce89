"""OMSimulator runs every shipped parameter set (an SSP exported to bind it) with no error or warning,
and its trajectories equal the workbench's own run of the same set (propagation, as its master)."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from vscmg.cosim.service import run
from vscmg.system import workbench
from vscmg.system.ssp_write import export_ssp

from .conftest import find_tool, read_dsres, run_tool

SETS = workbench.PARAMETER_SETS
STOPS = {name: (2.0 if name in workbench.TORQUE_STEP_SETS else 1000.0 if name.startswith(("regulation",
         "tracking-controller")) else 200.0) for name in SETS}
"""The scenarios' own length where the session's long runs exist to compare with; 200 s for the
hardware sets (compared with a run made here); 2 s (2000 steps) for the 1 ms torque-input sets."""
STATE = [f"beta[{i}]" for i in range(4)] + [f"omega[{i}]" for i in (1, 2, 3)] + [
    f"{name}[{j}]" for name in ("gamma", "gamma_dot", "Omega") for j in range(1, 5)]


def _run(omsimulator, ssp, folder, stop):
    folder.mkdir()
    done = run_tool([omsimulator, f"--stopTime={stop:g}", "--emitEvents=false", "--resultFile=result.mat",
                     "--tempDir=tmp", ssp], cwd=folder, timeout=1800)
    return done, folder / "result.mat"


def start_runs(system_ssp, base):
    """Start OMSimulator on every shipped set, one run at a time in a background thread (the test
    session keeps the other core), so the runs overlap the rest of the suite; returns futures."""
    omsimulator = find_tool("omsimulator")
    if omsimulator is None:
        return None
    pool = ThreadPoolExecutor(max_workers=1)
    futures = {name: pool.submit(_run, omsimulator, export_ssp(system_ssp, base / f"{name}.ssp", name), base / name,
                                 STOPS[name]) for name in SETS}
    pool.shutdown(wait=False)
    return futures


@pytest.fixture(scope="module")
def oms_runs(omsimulator_runs):
    if omsimulator_runs is None:
        pytest.skip("OMSimulator not found: set VSCMG_OMSIMULATOR or put it on PATH")
    return {name: future.result() for name, future in omsimulator_runs.items()}


@pytest.mark.parametrize("name", SETS)
def test_omsimulator_reproduces_the_workbench(oms_runs, regulation_runs, tracking_runs, system_ssp, name):
    done, result_file = oms_runs[name]
    assert done.returncode == 0, done.stdout[-3000:]
    problems = [line for line in done.stdout.splitlines() if line.startswith(("error", "warning"))]
    assert problems == [], problems
    theirs = read_dsres(result_file)
    after_start = theirs["time"] > 0.0  # OMSimulator's t = 0 sample is written before initialisation
    theirs = {k: v[after_start] for k, v in theirs.items()}
    stop = STOPS[name]
    torque = name in workbench.TORQUE_STEP_SETS
    step, plant = (workbench.TORQUE_STEP, workbench.TORQUE_PLANT) if torque else (0.1, "Plant")
    if name.startswith("regulation"):
        ours = regulation_runs[int(name[-1])]
    elif name.startswith("tracking-controller"):
        ours = tracking_runs[int(name[-1])]
    else:  # every row (ipacs: 1 s by default; the torque-input sets: 0.1 s)
        # OMSimulator steps every FMU at the SSP's step: so do we here (the set's slower blocks too)
        ours = run(system_ssp, parameters=name, stop=stop, output_interval=step, rates=workbench.single_rate(name))
    t = ours["time"]
    ours_rows = np.rint(theirs["time"] / step).astype(int)  # OMSimulator accumulates time: t += h
    # its accumulated time may pass the stop time by round-off, and a last, tiny step then follows:
    # of the samples of one grid point, keep the last
    keep = np.append(ours_rows[1:] != ours_rows[:-1], True)
    theirs, ours_rows = {k: v[keep] for k, v in theirs.items()}, ours_rows[keep]
    assert np.allclose(t[ours_rows], theirs["time"], atol=1e-9) and theirs["time"][-1] == pytest.approx(stop)
    assert len(ours_rows) == round(stop / step)
    for signal in STATE:
        a = theirs[f"VSCMGWorkbench.Workbench.{plant}.{signal}"]
        b = ours[f"{plant}.{signal}"][ours_rows]
        scale = 1.0 if not signal.startswith("Omega") else np.max(np.abs(b))  # wheel speeds: relative
        assert np.max(np.abs(a - b)) <= 1e-9 * scale, (signal, np.max(np.abs(a - b)))
