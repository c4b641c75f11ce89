"""The Plant and Controller FMUs with their compiled kernels against the same FMUs on the Python
kernels (``VSCMG_NATIVE=0``): the trajectories of a run agree far inside the speed issue's bounds
(1e-8 rad for beta and gamma, 1e-10 relative for Omega) and momentum is kept as well."""

import zipfile

import numpy as np
import pytest

from vscmg.core import native
from vscmg.cosim.service import run

BETA_GAMMA_RAD = 1e-8
OMEGA_REL = 1e-10
DRIFT_1000_S = 1e-12


@pytest.mark.parametrize("model", ["Plant", "Controller"])
def test_the_fmu_carries_its_compiled_kernels_and_their_source(fmus, model):
    with zipfile.ZipFile(fmus[model]) as z:
        names = set(z.namelist())
    assert f"resources/vscmg_fmu/core/{native.LIBRARY_NAME}" in names
    assert "resources/vscmg_fmu/core/kernels.c" in names and "resources/vscmg_fmu/core/kernels.h" in names


def _worst(a, b):
    beta = max(np.max(np.abs(a[f"Plant.beta[{i}]"] - b[f"Plant.beta[{i}]"])) for i in range(4))
    gamma = max(np.max(np.abs(a[f"Plant.gamma[{j}]"] - b[f"Plant.gamma[{j}]"])) for j in range(1, 5))
    omega = max(np.max(np.abs(a[f"Plant.Omega[{j}]"] / b[f"Plant.Omega[{j}]"] - 1.0)) for j in range(1, 5))
    return beta, gamma, omega


@pytest.mark.slow
@pytest.mark.parametrize("parameters, stop", [("regulation-controller1", 1000.0), ("tracking-controller2", 400.0)])
def test_compiled_and_python_kernels_give_the_same_run(system_ssp, monkeypatch, parameters, stop):
    compiled = run(system_ssp, parameters=parameters, stop=stop)
    monkeypatch.setenv(native.DISABLE_VARIABLE, "0")
    python = run(system_ssp, parameters=parameters, stop=stop)
    beta, gamma, omega = _worst(compiled.data, python.data)
    assert beta < BETA_GAMMA_RAD and gamma < BETA_GAMMA_RAD and omega < OMEGA_REL, (beta, gamma, omega)
    # the controller's commands too (they feed back: any difference would grow)
    for j in range(1, 5):
        c, p = compiled.data[f"Controller.gamma_dot_d[{j}]"], python.data[f"Controller.gamma_dot_d[{j}]"]
        assert np.max(np.abs(c - p)) < 1e-9
    if parameters.startswith("regulation"):
        assert compiled.meta["metrics"]["momentum_drift_rel"] <= DRIFT_1000_S
