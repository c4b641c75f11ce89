"""A wheel install used from another folder builds the FMUs and runs every command (no checkout):
build-fmus, run, info, compare, export-ssp, reference-table, study."""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The wheel of this tree (not editable), installed into a folder of its own."""
    base = tmp_path_factory.mktemp("install")
    wheels, target, source = base / "wheels", base / "site", base / "source"
    # a copy of the sources: setuptools writes build/ and *.egg-info into the tree it builds
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "_kernels.*", "*.egg-info", "build")
    source.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy2(ROOT / name, source / name)
    for name in ("vscmg", "components"):
        shutil.copytree(ROOT / name, source / name, ignore=ignore)
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                            "-w", str(wheels), str(source)], capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stderr
    wheel = next(wheels.glob("vscmg_workbench-*.whl"))
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        info = next(n.rsplit("/", 1)[0] for n in names if n.endswith(".dist-info/METADATA"))
        metadata = z.read(f"{info}/METADATA").decode()
        license_text = next((z.read(n).decode() for n in names if n.startswith(info) and n.endswith("LICENSE")), "")
    assert {"vscmg/components/plant.py", "vscmg/fmu/slave.py", "vscmg/system/build.py", "vscmg/core/kernels.c",
            "vscmg/campaigns/studies/three-actuators.toml"} <= names
    # the metadata a user sees with pip show, and the licence the wheel carries
    assert license_text.startswith("MIT License") and "Classifier: License :: OSI Approved :: MIT License" in metadata
    assert "Provides-Extra: analysis" in metadata and "Requires-Dist: lxml" in metadata
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target),
                           str(wheel)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return target


def vscmg(site: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    # the install first on the path; the checkout is neither the working folder nor importable
    env = {**os.environ, "PYTHONPATH": str(site), "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-m", "vscmg", *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)


@pytest.mark.slow
def test_a_wheel_install_builds_and_runs_from_another_folder(installed, tmp_path):
    probe = vscmg(installed, tmp_path, "info", "--help")
    assert probe.returncode == 0, probe.stderr
    where = subprocess.run([sys.executable, "-c", "import vscmg.components, vscmg.system.build; "
                            "print(vscmg.components.__file__, vscmg.system.build.SLAVES)"],
                           cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(installed)}, capture_output=True,
                           text=True)
    assert where.stdout.startswith(str(installed)) and str(ROOT) not in where.stdout, where.stdout + where.stderr
    built = vscmg(installed, tmp_path, "build-fmus")
    assert built.returncode == 0, built.stderr
    assert (tmp_path / "system.ssp").is_file() and (tmp_path / "fmus" / "Plant.fmu").is_file()
    ran = vscmg(installed, tmp_path, "run", "--stop", "2", "--no-plots", "-q", "--out", "run")
    assert ran.returncode == 0, ran.stderr
    assert (tmp_path / "run" / "summary.json").is_file()
    info = vscmg(installed, tmp_path, "info", "Plant")
    assert info.returncode == 0 and "H_N[1]" in info.stdout, info.stderr
    for args, made in ((("compare", "run", "run", "--labels", "a", "b", "--out", "cmp"), "cmp"),
                       (("export-ssp", "-p", "tracking-controller2", "--out", "tracking2.ssp"), "tracking2.ssp"),
                       (("reference-table", "-p", "tracking-controller1", "--stop", "10", "--out", "ref.csv"),
                        "ref.csv")):
        done = vscmg(installed, tmp_path, *args)
        assert done.returncode == 0 and (tmp_path / made).exists(), (args, done.stderr[-1000:])
    # a study of 3-unit systems builds its FMUs from the install too
    (tmp_path / "units.toml").write_text('name = "units"\n[base]\nparameters = "regulation-controller1"\n'
                                         'stop = 2.0\n[[variant]]\nname = "three"\nunits = 3\n')
    study = vscmg(installed, tmp_path, "study", "units.toml", "--workers", "1", "--out", "study", "-q")
    assert study.returncode == 0, study.stderr[-2000:]
    assert (tmp_path / "study" / ".fmus3" / "Plant.fmu").is_file()


def test_a_bad_build_option_is_named(installed, tmp_path):
    done = vscmg(installed, tmp_path, "build-fmus", "--only", "Nope")
    assert done.returncode == 2 and "unknown FMU 'Nope'" in done.stderr
    assert not (tmp_path / "system.ssp").exists()
