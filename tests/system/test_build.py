"""vscmg/system/build.py and vscmg/cosim/pythonfmu_fixes.py: the exit fix applied to pythonfmu's export library
(docs/fmu-exit.md), the bundle, the build from an install."""

import struct
import zipfile
from pathlib import Path

import pytest

from vscmg.cosim import pythonfmu_fixes as fmu_binary
from vscmg.cosim.pythonfmu_fixes import find_unload_destructor, patch_export_library, patch_fmu
from vscmg.errors import PatchError


def shipped_library() -> bytes:
    import pythonfmu

    path = Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64" / "libpythonfmu-export.so"
    return path.read_bytes()


def test_the_unload_destructor_is_replaced_by_a_no_op():
    original = shipped_library()
    where, unload, noop = find_unload_destructor(original)
    assert struct.unpack_from("<q", original, where)[0] == unload  # pythonfmu 0.7.0 as shipped
    patched, changed = patch_export_library(original)
    assert changed and len(patched) == len(original)
    assert struct.unpack_from("<q", patched, where)[0] == noop
    # exactly the 8 bytes of that one relocation addend differ
    differ = [i for i, (a, b) in enumerate(zip(original, patched, strict=True)) if a != b]
    assert differ and where <= differ[0] and differ[-1] < where + 8
    again, changed_again = patch_export_library(patched)
    assert again == patched and not changed_again  # idempotent


def test_a_library_without_the_destructor_is_left_alone():
    other = b"_ZN12_GLOBAL__N_115onLibraryUnloaXEv"  # same length: nothing else moves
    data = shipped_library().replace(fmu_binary.UNLOAD_SYMBOL.encode(), other)
    assert patch_export_library(data) == (data, False)


def test_what_is_not_an_elf_library_is_refused():
    with pytest.raises(PatchError, match="not a little-endian 64-bit ELF"):
        patch_export_library(b"MZ\x90\x00 a windows dll")


def test_every_built_fmu_carries_the_patched_binary(fmus):
    for name, fmu in fmus.items():
        with zipfile.ZipFile(fmu) as z:
            library = z.read(f"binaries/linux64/{name}.so")
        where, _, noop = find_unload_destructor(library)
        assert struct.unpack_from("<q", library, where)[0] == noop, name


def test_every_python_file_of_an_fmu_carries_its_hash_checked_bytecode(fmus, tmp_path):
    """The pyc beside each source is this interpreter's, checked against the source's hash (valid
    in any extraction folder, whatever the files' times), and the import system loads it."""
    import importlib.machinery
    import importlib.util
    import marshal

    for name, fmu in fmus.items():
        with zipfile.ZipFile(fmu) as z:
            sources = {n: z.read(n) for n in z.namelist() if n.startswith("resources/") and n.endswith(".py")}
            assert "resources/vscmg_fmu/core/dynamics.py" in sources, name
            for source_name, source in sources.items():
                pyc = z.read(importlib.util.cache_from_source(source_name))
                assert pyc[:4] == importlib.util.MAGIC_NUMBER, source_name
                assert int.from_bytes(pyc[4:8], "little") == 0b11, source_name  # hash-based, checked
                assert pyc[8:16] == importlib.util.source_hash(source), source_name
    with zipfile.ZipFile(fmus["Plant"]) as z:
        z.extractall(tmp_path)  # new file times
    source = tmp_path / "resources" / "vscmg_fmu" / "core" / "dynamics.py"
    loader = importlib.machinery.SourceFileLoader("dynamics_under_test", str(source))
    cached = importlib.util.cache_from_source(str(source))
    assert loader.get_code("dynamics_under_test").co_code == marshal.loads(Path(cached).read_bytes()[16:]).co_code
    source.write_text(source.read_text() + "\nEDITED = 1\n")  # an edited source is compiled afresh
    assert "EDITED" in loader.get_code("dynamics_under_test").co_names


def test_an_fmu_refuses_an_older_python_in_one_line(fmus):
    """pythonfmu FMUs run in the host's interpreter; the bundle says what it needs before the core
    fails to import on Python 3.10 (datetime.UTC), and the modelDescription says it too."""
    import subprocess
    import sys
    import zipfile

    from fmpy import read_model_description

    with zipfile.ZipFile(fmus["Plant"]) as z:
        init = z.read("resources/vscmg_fmu/__init__.py").decode()
    check = init.split("BUNDLE_ID")[0]  # the version check comes before anything is imported
    probe = f"import sys\nsys.version_info = (3, 10, 13)\nsys.version = '3.10.13 (probe)'\n{check}"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode == 1
    assert done.stderr.strip().splitlines()[-1] == ("ImportError: VSCMG Workbench FMUs need Python >= 3.11; the "
                                                    "host's interpreter is 3.10.13")
    assert subprocess.run([sys.executable, "-c", check], capture_output=True).returncode == 0  # this one is fine
    for fmu in fmus.values():
        assert "Python >= 3.11 with numpy" in read_model_description(str(fmu)).description


def test_the_build_fails_where_the_library_cannot_be_patched(fmus, tmp_path):
    """A pythonfmu whose export library is not the one the patch knows stops the build, naming it."""
    broken = tmp_path / "Plant.fmu"
    with zipfile.ZipFile(fmus["Plant"]) as zin, zipfile.ZipFile(broken, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "binaries/linux64/Plant.so":
                data = data.replace(fmu_binary.UNLOAD_SYMBOL.encode(), b"_ZN12_GLOBAL__N_115onLibraryUnloaXEv")
            zout.writestr(info, data)
    with pytest.raises(PatchError, match=r"Plant\.fmu: binaries/linux64/Plant\.so has no .*pin pythonfmu==0\.7\.0"):
        patch_fmu(broken)
    already = tmp_path / "again.fmu"
    already.write_bytes(fmus["Plant"].read_bytes())
    patch_fmu(already)  # a patched library is accepted as it is
    assert already.read_bytes() == fmus["Plant"].read_bytes()


def test_the_pinned_pythonfmu_is_the_one_installed():
    import tomllib

    import pythonfmu

    deps = tomllib.loads((Path(__file__).resolve().parents[2] / "pyproject.toml").read_text())["project"]
    pin = next(d for d in deps["dependencies"] if d.startswith("pythonfmu"))
    assert pin == f"pythonfmu=={pythonfmu.__version__}"


def _description(fmu: Path):
    from lxml import etree

    with zipfile.ZipFile(fmu) as z:
        return etree.fromstring(z.read("modelDescription.xml"))


@pytest.mark.slow
def test_the_same_sources_build_the_same_bytes_and_a_content_derived_guid(fmus, fmus3, tmp_path, monkeypatch):
    """A rebuild (another folder, another time) gives the session's FMU byte for byte, so the
    same sources give the same system.ssp, whose digest names a study's runs (a campaign resumed
    after a rebuild keeps its runs).  The guid follows the contents: the 3-unit Plant has its own."""
    import time
    import uuid

    from vscmg.system.build import ZIP_EPOCH, build_one

    time.sleep(1.1)  # another second than the session's build: no time may enter the archive
    again = build_one("Disturbance", 4, tmp_path)
    assert again.read_bytes() == fmus["Disturbance"].read_bytes()
    guids = {name: _description(path).get("guid") for name, path in fmus.items()}
    assert all(uuid.UUID(g) for g in guids.values()) and len(set(guids.values())) == len(guids)
    assert _description(fmus3["Plant"]).get("guid") != guids["Plant"]
    with zipfile.ZipFile(again) as z:
        infos = z.infolist()
    assert [i.filename for i in infos] == sorted(i.filename for i in infos)
    if "SOURCE_DATE_EPOCH" not in __import__("os").environ:
        assert {i.date_time for i in infos} == {ZIP_EPOCH}
        assert _description(again).get("generationDateAndTime") is None
    # SOURCE_DATE_EPOCH (reproducible-builds.org) dates the build
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1766016000")  # 2025-12-18 00:00:00 UTC
    dated = build_one("Disturbance", 4, tmp_path / "dated")
    assert _description(dated).get("generationDateAndTime") == "2025-12-18T00:00:00Z"
    with zipfile.ZipFile(dated) as z:
        assert {i.date_time for i in z.infolist()} == {(2025, 12, 18, 0, 0, 0)}
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "yesterday")
    from vscmg.errors import BuildError

    with pytest.raises(BuildError, match="SOURCE_DATE_EPOCH='yesterday'"):
        build_one("Disturbance", 4, tmp_path / "bad")


def test_the_build_leaves_nothing_in_tmpdir(tmp_path):
    """The compiled kernels' folder (vscmg_kernels_*) outlived every build-fmus: the command ends
    without atexit handlers.  It is removed at the end of the command now."""
    import os
    import subprocess
    import sys

    scratch = tmp_path / "tmp"
    scratch.mkdir()
    done = subprocess.run([sys.executable, "-m", "vscmg", "build-fmus", "--only", "Disturbance", "--force", "--out",
                           str(tmp_path / "fmus")], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "TMPDIR": str(scratch)})
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "fmus" / "Disturbance.fmu").is_file()
    assert sorted(p.name for p in scratch.iterdir()) == []


def test_a_cluster_beyond_the_built_range_is_refused_before_anything_is_written(tmp_path):
    """--vscmgs 1000000 built the first FMUs, then ended in a traceback from the variable table."""
    from vscmg.errors import BuildError
    from vscmg.system.build import MAX_UNITS, build_all

    with pytest.raises(BuildError, match=rf"--vscmgs {MAX_UNITS + 1}: at most {MAX_UNITS} units are built"):
        build_all(tmp_path / "fmus", n=MAX_UNITS + 1)
    assert not (tmp_path / "fmus").exists()
