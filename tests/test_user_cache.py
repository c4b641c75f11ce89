"""The workbench's temporary folders (vscmg.user_cache): named by their process, removed by it or,
where it was killed, by the next command."""

import os
import subprocess
import sys

from vscmg import user_cache


def test_a_dead_process_folders_go_and_a_live_one_stays(tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)  # read TMPDIR again
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True, check=True)
    gone = tmp_path / f"vscmg-ssp-{dead.stdout.strip()}-abc"
    alive = tmp_path / f"vscmg-ssp-{os.getppid()}-abc"  # the process that started this one still runs
    foreign = tmp_path / "vscmg_ssp_oldstyle"  # not named by a process: not ours to judge
    for folder in (gone, alive, foreign):
        (folder / "member").mkdir(parents=True)
    monkeypatch.setattr(user_cache, "_SWEPT", False)
    user_cache.remove_orphaned_folders()
    assert not gone.exists() and alive.exists() and foreign.exists()


def test_this_process_folders_are_removed_at_its_end(tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)
    folder = user_cache.temporary_folder("probe")
    assert folder.name.startswith(f"vscmg-probe-{os.getpid()}-") and folder.is_dir()
    user_cache.remove_temporary_folders()
    assert not folder.exists()
