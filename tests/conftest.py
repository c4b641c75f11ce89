"""Shared fixtures: FMUs built once per test session into a temporary folder."""

import sys
from pathlib import Path

import pytest

from vscmg.system import build as build_fmus

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def fmus(tmp_path_factory) -> dict[str, Path]:
    """Every 4-unit FMU (vscmg.system.build.FMUS), built from the working tree."""
    return build_fmus.build_all(tmp_path_factory.mktemp("fmus4"), n=4, quiet=True)


@pytest.fixture(scope="session")
def fmus3(tmp_path_factory) -> dict[str, Path]:
    """Plant and Controller built for n = 3 (the three-axis variant)."""
    return build_fmus.build_all(tmp_path_factory.mktemp("fmus3"), n=3, models=["Plant", "Controller"], quiet=True)


@pytest.fixture(scope="session")
def system_ssp(fmus, tmp_path_factory) -> Path:
    """system.ssp built from the session's 4-unit FMUs."""
    return build_fmus.build_ssp(fmus, tmp_path_factory.mktemp("ssp") / "system.ssp", n=4, quiet=True)


@pytest.fixture(scope="session")
def regulation_runs(system_ssp):
    """The 1000 s regulation scenario at h = 0.1 s with controllers I and II (run once per session)."""
    from vscmg.cosim.service import run

    return {law: run(system_ssp, parameters=f"regulation-controller{law}") for law in (1, 2)}


def _start_tracking_runs(system_ssp, base):
    import subprocess

    from vscmg.system.workbench import TRACKING_STOP_TIME

    return {law: subprocess.Popen([sys.executable, "-m", "vscmg", "run", str(system_ssp), "-p",
                                   f"tracking-controller{law}", "--stop", f"{TRACKING_STOP_TIME:g}", "--no-plots",
                                   "--quiet", "--out", str(base / f"law{law}")],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for law in (1, 2)}


@pytest.fixture(scope="session", autouse=True)
def background_runs(request, tmp_path_factory):
    """The long runs some tests compare against, started as the session starts (separate processes),
    so that they use the second core while the other tests run: one orbit with each controller
    (when a test wants ``tracking_runs``) and OMSimulator on every shipped set (when its tests are
    collected and the tool is found)."""
    from tests.interop.conftest import find_tool
    from tests.interop.test_omsimulator import start_runs

    items = request.session.items
    runs = {"tracking": None, "omsimulator": None}
    if any("tracking_runs" in getattr(item, "fixturenames", ()) for item in items):
        base = tmp_path_factory.mktemp("tracking")
        runs["tracking"] = (base, _start_tracking_runs(request.getfixturevalue("system_ssp"), base))
    if any("interop/test_omsimulator" in item.nodeid for item in items) and find_tool("omsimulator"):
        runs["omsimulator"] = start_runs(request.getfixturevalue("system_ssp"), tmp_path_factory.mktemp("oms"))
    yield runs
    if runs["tracking"] is not None:
        for proc in runs["tracking"][1].values():
            if proc.poll() is None:
                proc.kill()


@pytest.fixture(scope="session")
def tracking_runs(background_runs):
    """One orbit (Table 5.2) with controllers I and II, as two `vscmg run` processes."""
    from vscmg.results.files import load_result

    base, procs = background_runs["tracking"]
    for law, proc in procs.items():
        _, err = proc.communicate(timeout=3600)
        assert proc.returncode == 0, (law, err)
    return {law: load_result(base / f"law{law}") for law in (1, 2)}


@pytest.fixture(scope="session")
def omsimulator_runs(background_runs):
    """Futures of OMSimulator's runs of every shipped set, or None without the tool."""
    return background_runs["omsimulator"]


SLOW_FIXTURES = {"regulation_runs", "tracking_runs", "bus_runs", "omsimulator_runs", "oms_runs", "installed",
                 "torque_run", "acceleration_run", "jacobi_runs", "host_runs"}
"""Session or module fixtures that run whole scenarios: a test that uses one is ``slow``."""


def pytest_collection_modifyitems(config, items):
    """Everything under tests/interop is ``interop``; a test on a scenario fixture is ``slow``; the
    OMSimulator comparisons wait for the background runs: put them last."""
    for item in items:
        if "tests/interop/" in item.nodeid or item.nodeid.startswith("interop/"):
            item.add_marker(pytest.mark.interop)
        if SLOW_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
    items.sort(key=lambda item: "interop/test_omsimulator" in item.nodeid)
