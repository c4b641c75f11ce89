"""Shared fixtures: FMUs built once per test session into a temporary folder."""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import build_fmus  # noqa: E402


@pytest.fixture(scope="session")
def fmus(tmp_path_factory) -> dict[str, Path]:
    """The seven 4-unit FMUs, built from the working tree."""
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
    from vscmg.master import run

    return {law: run(system_ssp, parameters=f"regulation-controller{law}") for law in (1, 2)}


@pytest.fixture(scope="session")
def tracking_runs(system_ssp, tmp_path_factory):
    """One orbit (Table 5.2) with controllers I and II, run side by side as two `vscmg run` processes."""
    import subprocess

    from vscmg.results import load_result
    from vscmg.workbench import TRACKING_STOP_TIME

    base = tmp_path_factory.mktemp("tracking")
    procs = {law: subprocess.Popen([sys.executable, "-m", "vscmg", "run", str(system_ssp), "-p",
                                    f"tracking-controller{law}", "--stop", f"{TRACKING_STOP_TIME:g}", "--no-plots",
                                    "--quiet", "--out", str(base / f"law{law}")],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for law in (1, 2)}
    for law, proc in procs.items():
        _, err = proc.communicate(timeout=1800)
        assert proc.returncode == 0, (law, err)
    return {law: load_result(base / f"law{law}") for law in (1, 2)}


@pytest.fixture(scope="session", autouse=True)
def omsimulator_runs(request, tmp_path_factory):
    """OMSimulator's runs of every shipped set (tests/interop/test_omsimulator.py), started when the
    session starts so that they use the second core while the other tests run; None without the tool."""
    from tests.interop.conftest import find_tool
    from tests.interop.test_omsimulator import start_runs

    wanted = any("interop/test_omsimulator" in item.nodeid for item in request.session.items)
    if not wanted or find_tool("omsimulator") is None:
        return None
    return start_runs(request.getfixturevalue("system_ssp"), tmp_path_factory.mktemp("oms"))


def pytest_collection_modifyitems(config, items):
    """The OMSimulator comparisons wait for the background runs: put them last."""
    items.sort(key=lambda item: "interop/test_omsimulator" in item.nodeid)


# pythonfmu FMUs run inside this interpreter.  Once in several full runs the interpreter's own
# teardown, after the last test and the summary line, aborted with glibc's "corrupted
# double-linked list".  valgrind shows why: the library of a pythonfmu instance that failed (and
# so cannot be freed: freeing it crashes) reads freed memory in its exit-time destructor
# (finalizePythonInterpreter).  The results are final by then, so the session ends without
# interpreter teardown, keeping pytest's exit status.
_EXIT_STATUS = {"code": 0}


def pytest_sessionfinish(session, exitstatus):
    _EXIT_STATUS["code"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    import os

    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(_EXIT_STATUS["code"])
