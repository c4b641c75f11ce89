"""FMUs unpacked once per content into the user's cache (vscmg.cosim.extraction)."""

import os
import shutil
import time
import zipfile
from concurrent.futures import ProcessPoolExecutor

import pytest
from fmpy import platform

from vscmg.cosim import extraction
from vscmg.cosim.fmi import Slave, _needed_here


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("VSCMG_CACHE", str(folder))
    monkeypatch.delenv("VSCMG_FMU_CACHE", raising=False)
    return folder / "fmus"


def _variant(fmu, folder, comment: bytes):
    """The same FMU in another archive (another comment): another content hash."""
    copy = folder / fmu.name
    folder.mkdir(exist_ok=True)
    shutil.copy(fmu, copy)
    with zipfile.ZipFile(copy, "a") as z:
        z.comment = comment
    return copy


def test_a_workbench_fmu_is_unpacked_once_and_kept(fmus, cache):
    with Slave(fmus["Sensors"]) as a, Slave(fmus["Sensors"], "second") as b:
        a.initialize(0.0)
        b.initialize(0.0)
        assert a._unzip_dir == b._unzip_dir and a.from_cache
        folder = a._unzip_dir
    assert os.path.dirname(folder) == str(cache) and os.path.isfile(os.path.join(folder, ".complete"))
    assert os.path.isfile(os.path.join(folder, "modelDescription.xml"))  # kept for the next instance
    assert os.listdir(os.path.join(folder, "binaries")) == [platform]  # no other platform's binaries
    with Slave(fmus["Sensors"]) as again:
        assert again._unzip_dir == folder


def test_a_changed_fmu_gets_a_folder_of_its_own(fmus, cache, tmp_path):
    first, _ = extraction.unpacked(fmus["Sensors"], _needed_here, platform)
    second, _ = extraction.unpacked(_variant(fmus["Sensors"], tmp_path / "v", b"rebuilt"), _needed_here, platform)
    assert first != second and os.path.isdir(first) and os.path.isdir(second)


def test_without_the_cache_each_instance_unpacks_afresh_and_cleans_up(fmus, cache, monkeypatch):
    monkeypatch.setenv("VSCMG_FMU_CACHE", "0")
    with Slave(fmus["Sensors"]) as s:
        folder = s._unzip_dir
        assert not s.from_cache and os.path.isdir(folder)
    assert not os.path.exists(folder) and not cache.exists()


def test_other_fmus_are_not_cached(cache, tmp_path):
    """An FMU the workbench did not build may write into its folder: each instance its own."""
    fmu = tmp_path / "Other.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription/>")
        z.writestr("resources/data.txt", "x")
    folder, shared = extraction.unpacked(fmu, _needed_here, platform)
    try:
        assert not shared and os.path.isfile(os.path.join(folder, "resources", "data.txt"))
        assert not cache.exists()
    finally:
        shutil.rmtree(folder)


def test_an_unusable_cache_falls_back_to_unpacking_afresh(fmus, tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("VSCMG_CACHE", str(blocker))
    with Slave(fmus["Sensors"]) as s:
        s.initialize(0.0)
        assert not s.from_cache


def test_a_folder_in_the_way_without_its_marker_is_not_used(fmus, cache):
    folder, _ = extraction.unpacked(fmus["Sensors"], _needed_here, platform)
    os.remove(os.path.join(folder, ".complete"))  # as if someone else had left it half-made
    other, shared = extraction.unpacked(fmus["Sensors"], _needed_here, platform)
    try:
        assert not shared and other != folder
    finally:
        shutil.rmtree(other)


def test_the_least_recently_used_entries_and_stale_scratch_folders_go(fmus, cache, tmp_path, monkeypatch):
    monkeypatch.setattr(extraction, "CACHE_ENTRIES", 2)
    made = []
    for k in range(3):
        folder, _ = extraction.unpacked(_variant(fmus["Sensors"], tmp_path / f"v{k}", b"%d" % k), _needed_here,
                                        platform)
        made.append(folder)
        past = time.time() - 100 + k
        os.utime(os.path.join(folder, ".complete"), (past, past))
    assert not os.path.exists(made[0]) and all(os.path.isdir(f) for f in made[1:])
    stale = cache / ".Sensors-half.abc"
    stale.mkdir()
    old = time.time() - 2 * extraction.STALE_S
    os.utime(stale, (old, old))
    extraction.unpacked(_variant(fmus["Sensors"], tmp_path / "v3", b"3"), _needed_here, platform)
    assert not stale.exists() and len([p for p in cache.iterdir() if not p.name.startswith(".")]) == 2


def _unpack(path):
    folder, lease = extraction.unpacked(path, _needed_here, platform)
    return folder, lease is not None


def test_two_processes_unpacking_the_same_fmu_at_once_both_get_it(fmus, cache, tmp_path):
    fmu = _variant(fmus["Sensors"], tmp_path / "v", b"concurrent")
    with ProcessPoolExecutor(2) as pool:
        results = list(pool.map(_unpack, [fmu] * 4))
    assert len({folder for folder, _ in results}) == 1 and all(shared for _, shared in results)
    assert os.path.isfile(os.path.join(results[0][0], ".complete"))
    assert [p.name for p in cache.iterdir() if p.name.startswith(".")] == []  # no scratch left


def test_an_entry_in_use_is_not_pruned_and_goes_once_released(fmus, cache, tmp_path, monkeypatch):
    """A live instance's entry is the least recently used and beyond the limit: kept while the
    instance holds it, removed by the next pruning after it closed."""
    monkeypatch.setattr(extraction, "CACHE_ENTRIES", 1)
    with Slave(_variant(fmus["Sensors"], tmp_path / "v0", b"in use")) as live:
        live.initialize(0.0)
        past = time.time() - 100
        os.utime(os.path.join(live._unzip_dir, ".complete"), (past, past))
        _, lease = extraction.unpacked(_variant(fmus["Sensors"], tmp_path / "v1", b"other"), _needed_here, platform)
        lease.release()
        assert os.path.isfile(os.path.join(live._unzip_dir, ".complete"))
        live.do_step(0.0, 0.1)  # still usable
        folder = live._unzip_dir
    extraction.unpacked(_variant(fmus["Sensors"], tmp_path / "v2", b"third"), _needed_here, platform)
    assert not os.path.exists(folder)


def test_an_entry_removed_before_it_is_leased_is_unpacked_again(fmus, cache, monkeypatch):
    """Between finding an entry's marker and locking it, another process pruned the entry: the
    instance does not use the removed folder."""
    folder, lease = extraction.unpacked(fmus["Sensors"], _needed_here, platform)
    lease.release()
    real_lease = extraction._lease
    calls = []

    def pruned_first(marker):
        if not calls:
            calls.append(marker)
            shutil.rmtree(marker.parent)  # as another process's pruning would, just before
        return real_lease(marker)

    monkeypatch.setattr(extraction, "_lease", pruned_first)
    again, lease = extraction.unpacked(fmus["Sensors"], _needed_here, platform)
    assert lease is not None and again == folder and os.path.isfile(os.path.join(again, ".complete"))
    assert os.path.isfile(os.path.join(again, "modelDescription.xml"))
    lease.release()


def test_the_cache_is_bounded_in_bytes_and_a_large_fmu_is_not_kept(fmus, cache, tmp_path, monkeypatch):
    """A replacement FMU with a 600 MiB member was kept in the cache: 602 MB for good."""
    first, lease = extraction.unpacked(_variant(fmus["Sensors"], tmp_path / "v0", b"0"), _needed_here, platform)
    lease.release()
    size = int(open(os.path.join(first, ".complete")).read())
    assert size > 0
    monkeypatch.setattr(extraction, "CACHE_BYTES", int(1.5 * size))  # room for one entry, not two
    past = time.time() - 100
    os.utime(os.path.join(first, ".complete"), (past, past))
    second, _ = extraction.unpacked(_variant(fmus["Sensors"], tmp_path / "v1", b"1"), _needed_here, platform)
    assert not os.path.exists(first) and os.path.isdir(second)
    monkeypatch.setattr(extraction, "CACHE_ENTRY_BYTES", size - 1)
    third, lease = extraction.unpacked(_variant(fmus["Sensors"], tmp_path / "v2", b"2"), _needed_here, platform)
    assert lease is None and os.path.dirname(third) != str(cache)  # unpacked afresh, for its instance only
    shutil.rmtree(third)


def test_a_replacement_fmu_with_an_oversized_member_is_refused(system_ssp, tmp_path, monkeypatch):
    from vscmg.cosim import ssp
    from vscmg.cosim.configuration import SystemSetup
    from vscmg.errors import ConfigurationError

    fmu = tmp_path / "Big.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription/>")
        z.writestr("resources/blob.bin", b"\0" * (9 * 2**20), compress_type=zipfile.ZIP_DEFLATED)
    monkeypatch.setattr(ssp, "MAX_MEMBER_BYTES", 8 * 2**20)  # above the SSP's own members
    with pytest.raises(ConfigurationError, match=r"--replace Controller=.*Big.fmu: member 'resources/blob.bin' "
                                                 r"expands to 9 MiB, more than the 8 MiB the workbench unpacks"):
        SystemSetup(system_ssp, None, {}, {"Controller": fmu})
