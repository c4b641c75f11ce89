"""The MAT-file writer (vscmg/results/matfile.py), read back by an independent reader, scipy.io.loadmat,
and against what scipy.io.savemat writes for the same table."""

import numpy as np
import pytest
import scipy.io

from vscmg.results.files import mat_name, write_mat
from vscmg.results.matfile import write_columns


def test_columns_and_strings_read_back(tmp_path):
    rng = np.random.default_rng(3)
    columns = {"time": np.arange(7.0), "Plant_beta_0": rng.standard_normal(7),
               "extremes": np.array([0.0, -0.0, 5e-324, np.finfo(float).max, np.nan, np.inf, -np.inf])}
    texts = ["time", "Plant.I_T[1,2]", "", "γ̇ gimbal rate", "x" * 70]
    path = tmp_path / "a.mat"
    write_columns(path, columns, {"column_names": texts})
    m = scipy.io.loadmat(path)
    for name, values in columns.items():
        assert m[name].shape == (7, 1) and m[name].dtype == np.float64
        np.testing.assert_array_equal(m[name][:, 0], values)
    assert np.signbit(m["extremes"][1, 0])
    cells = m["column_names"]
    assert cells.shape == (5, 1)
    assert [str(c[0]) if c.size else "" for c in cells[:, 0]] == texts
    assert [(n, s, c) for n, s, c in scipy.io.whosmat(path)] == [
        ("time", (7, 1), "double"), ("Plant_beta_0", (7, 1), "double"), ("extremes", (7, 1), "double"),
        ("column_names", (5, 1), "cell")]


def test_an_empty_table_is_a_valid_file(tmp_path):
    write_columns(tmp_path / "e.mat", {"time": np.zeros(0)}, {"column_names": ["time"]})
    m = scipy.io.loadmat(tmp_path / "e.mat")
    assert m["time"].shape == (0, 1)


@pytest.mark.parametrize("name", ["1abc", "a.b", "_x", "", "ä"])
def test_a_name_matlab_refuses_is_an_error_naming_it(tmp_path, name):
    with pytest.raises(ValueError, match="MATLAB variable name"):
        write_columns(tmp_path / "x.mat", {name: np.zeros(2)}, {})


def test_a_name_given_twice_is_an_error(tmp_path):
    with pytest.raises(ValueError, match="given twice: column_names"):
        write_columns(tmp_path / "x.mat", {"column_names": np.zeros(2)}, {"column_names": ["a"]})


def test_results_mat_holds_what_savemat_writes(tmp_path):
    names = ["time", "Plant.beta[0]", "Plant.I_T[1,2]", "Controller.delta"]
    data = np.zeros(50, dtype=[(c, np.float64) for c in names])
    rng = np.random.default_rng(5)
    for c in names:
        data[c] = rng.standard_normal(50)
    write_mat(tmp_path / "ours.mat", data)
    content = {mat_name(c): np.asarray(data[c]) for c in names}
    content["column_names"] = np.array(names, dtype=object)
    scipy.io.savemat(tmp_path / "scipy.mat", content, do_compression=False, oned_as="column")
    ours, theirs = scipy.io.loadmat(tmp_path / "ours.mat"), scipy.io.loadmat(tmp_path / "scipy.mat")
    assert sorted(k for k in ours if not k.startswith("__")) == sorted(k for k in theirs if not k.startswith("__"))
    for c in names:
        np.testing.assert_array_equal(ours[mat_name(c)], theirs[mat_name(c)])
    assert [str(c[0]) for c in ours["column_names"][:, 0]] == [str(c[0]) for c in theirs["column_names"][:, 0]]
    assert scipy.io.whosmat(tmp_path / "ours.mat") == scipy.io.whosmat(tmp_path / "scipy.mat")
