"""The helper process that writes a run's CSV while it runs and draws its figures (vscmg.results.writer):
the same files as written one after another, and nothing lost when the helper fails."""

import os
import signal

import numpy as np
import pytest
from scipy.io import loadmat

from vscmg.results import files as results
from vscmg.results import plots
from vscmg.results.files import write_result
from vscmg.results.recording import Result, SpoolRecorder
from vscmg.results.writer import BackgroundWriter, write_run


def _table(rows: int = 3000, columns: int = 40, seed: int = 4) -> tuple[list[str], np.ndarray]:
    names = ["time"] + [f"Plant.x[{i}]" for i in range(columns - 1)]
    rng = np.random.default_rng(seed)
    table = rng.standard_normal((rows, columns)) * 10.0 ** rng.integers(-20, 20, (rows, columns))
    table[:, 0] = 0.1 * np.arange(rows)
    table[5, 3], table[6, 4] = 0.0, -0.0
    return names, table


def _spooled_run(folder, helper, names, table, chunk=256):
    """Spool ``table`` as the master does (in chunks, the helper told when the file opens)."""
    recorder = SpoolRecorder(folder / ".results.spool", on_open=helper.started if helper else None)
    recorder.open(names, len(table))
    for first in range(0, len(table), chunk):
        recorder.append(table[first:first + chunk])
    return recorder, Result(recorder.close(), {"step": 0.1, "output_interval": 0.1, "completed": True})


def test_the_helper_writes_the_files_the_sequential_writer_writes(tmp_path):
    names, table = _table()
    (tmp_path / "a").mkdir()
    helper = BackgroundWriter(tmp_path / "a")
    recorder, result = _spooled_run(tmp_path / "a", helper, names, table)
    try:
        write_run(result, tmp_path / "a", "test", figures=False, helper=helper)
    finally:
        helper.abandon()
        recorder.discard()
    write_result(Result(np.array(result.data), result.meta), tmp_path / "b")
    assert (tmp_path / "a" / "results.csv").read_bytes() == (tmp_path / "b" / "results.csv").read_bytes()
    np.testing.assert_array_equal(results.load_result(tmp_path / "a").data, results.load_result(tmp_path / "b").data)
    a, b = loadmat(tmp_path / "a" / "results.mat"), loadmat(tmp_path / "b" / "results.mat")
    for name in names:
        np.testing.assert_array_equal(a[results.mat_name(name)], b[results.mat_name(name)])
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["results.csv", "results.mat", "results.npz",
                                                                   "summary.json"]


def test_a_helper_that_dies_costs_no_file(tmp_path):
    names, table = _table(rows=800)
    helper = BackgroundWriter(tmp_path)
    os.kill(helper._pid, signal.SIGKILL)  # e.g. killed by the OOM killer during the run
    recorder, result = _spooled_run(tmp_path, helper, names, table)
    try:
        write_run(result, tmp_path, "test", figures=False, helper=helper)
    finally:
        helper.abandon()
        recorder.discard()
    rows = np.loadtxt(tmp_path / "results.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(rows, table)
    assert (tmp_path / "summary.json").is_file()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_a_figure_error_of_the_helper_is_raised_after_every_file_is_written(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise ValueError("no room for the legend")

    monkeypatch.setattr(plots, "draw_run_figures", broken)  # the helper inherits it when it is forked
    names, table = _table(rows=500)
    helper = BackgroundWriter(tmp_path)
    recorder, result = _spooled_run(tmp_path, helper, names, table)
    try:
        with pytest.raises(RuntimeError, match="drawing the figures failed: ValueError: no room for the legend"):
            write_run(result, tmp_path, "test", figures=True, helper=helper)
    finally:
        helper.abandon()
        recorder.discard()
    for name in ("results.csv", "results.mat", "results.npz", "summary.json"):
        assert (tmp_path / name).is_file(), name


def test_an_abandoned_helper_leaves_nothing(tmp_path):
    names, table = _table(rows=300)
    helper = BackgroundWriter(tmp_path)
    recorder, _ = _spooled_run(tmp_path, helper, names, table)
    helper.abandon()  # the command stopped (bad input, an error while writing)
    recorder.discard()
    assert list(tmp_path.iterdir()) == []
    assert helper.abandon() is None  # again: nothing to do
