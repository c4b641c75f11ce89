"""An FMU that fails mid-run: the run stops there, keeps everything up to then, and says which FMU."""

import json

import numpy as np
import pytest


@pytest.mark.slow
@pytest.mark.parametrize("fault, who, what", [(1, "Disturbance: fmi2DoStep failed at t = 4.9 s",
                                               "injected fault at t = 5 s"),
                                              (2, "Plant: fmi2DoStep failed at t = 5 s", "tau_d[1] is not finite")])
def test_a_failing_fmu_keeps_the_partial_run(system_ssp, command, faulty_disturbance, fault, who, what):
    done = command.run("run", system_ssp, "--stop", "20", "--replace", f"Disturbance={faulty_disturbance}",
                       "--set", f"Disturbance.fault={fault}", "--set", "Disturbance.fault_time=5", "--out", "run")
    assert done.returncode == 1, done.stderr
    assert who in done.stderr and what in done.stderr and "marked incomplete" in done.stderr
    out = command.cwd / "run"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False and summary["interrupted"] is False
    assert who in summary["error"]
    data = np.load(out / "results.npz")["data"]
    # every point up to the failing step is kept: t = 0 .. 4.9 (raise) or .. 5.0 (NaN reaches the Plant at 5 s)
    last = 4.9 if fault == 1 else 5.0
    np.testing.assert_allclose(data["time"], 0.1 * np.arange(round(last / 0.1) + 1), atol=1e-12)
    assert np.all(np.isfinite(data["Plant.omega[1]"]))
    for name in ("results.csv", "results.mat", "response.png"):
        assert (out / name).stat().st_size > 0
    assert command.leftovers() == []
