import numpy as np
import pytest

from vscmg.core.errors import ParameterError
from vscmg.core.reference import TABLE_COLUMNS, TableReference, write_reference_table


def _table(tmp_path, n=11, flip_at=None):
    t = np.linspace(0.0, 10.0, n)
    angle = 0.1 * t
    beta = np.column_stack([np.cos(angle / 2), 0 * t, 0 * t, np.sin(angle / 2)])  # turning about 3 at 0.1 rad/s
    if flip_at is not None:
        beta[flip_at:] *= -1
    w = np.tile([0.0, 0.0, 0.1], (n, 1))
    path = tmp_path / "ref.csv"
    write_reference_table(str(path), t, beta, w, np.zeros((n, 3)), P_ref=50.0 * t)
    return path


def test_round_trip_and_interpolation(tmp_path):
    table = TableReference.from_csv(str(_table(tmp_path)))
    beta, w, wd = table(2.5)
    np.testing.assert_allclose(w, [0, 0, 0.1])
    exact = np.array([np.cos(0.125), 0, 0, np.sin(0.125)])
    assert np.linalg.norm(beta) == pytest.approx(1.0)
    assert np.max(np.abs(beta - exact)) < (1.0**2 / 8) * (0.1**2 / 4) * 1.01  # nlerp error bound h^2/8 |beta''|
    assert table.power(2.5) == pytest.approx(125.0)
    np.testing.assert_allclose(table(10.0)[0], [np.cos(0.5), 0, 0, np.sin(0.5)], atol=1e-15)


def test_sign_flips_in_the_table_are_made_continuous(tmp_path):
    table = TableReference.from_csv(str(_table(tmp_path, flip_at=5)))
    assert np.all(np.sum(table.beta_r[1:] * table.beta_r[:-1], axis=1) > 0)
    np.testing.assert_allclose(table(4.5)[0], [np.cos(0.225), 0, 0, np.sin(0.225)], atol=1e-3)


def _write(tmp_path, header, rows):
    path = tmp_path / "bad.csv"
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(map(str, r)) for r in rows) + "\n")
    return str(path)


GOOD = [0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0]


@pytest.mark.parametrize("header, rows, pattern", [
    (TABLE_COLUMNS[:-1], [GOOD[:-1], GOOD[:-1]], r"bad.csv' lacks the column\(s\) omega_r_dot\[3\]"),
    (TABLE_COLUMNS, [GOOD, [0] + GOOD[1:]], r"line 3: time must increase strictly"),
    (TABLE_COLUMNS, [GOOD, [1, 0.9, 0, 0, 0, 0, 0, 0, 0, 0, 0]], r"line 3: beta_r must be a unit quaternion"),
    (TABLE_COLUMNS, [GOOD, [1, "x", 0, 0, 0, 0, 0, 0, 0, 0, 0]], r"line 3: a value is not a number"),
    (TABLE_COLUMNS, [GOOD, [1, 1, 0]], r"line 3: 3 values for 11 columns"),
    (TABLE_COLUMNS, [GOOD], r"at least two rows"),
    ((*TABLE_COLUMNS, "P_ref", "P_ref"), [GOOD + [1, 2], GOOD[:1] + [1] + GOOD[2:] + [1, 2]],
     r"names the column\(s\) P_ref more than once \(line 1\)"),
])
def test_malformed_tables_are_reported(tmp_path, header, rows, pattern):
    with pytest.raises(ParameterError, match=pattern):
        TableReference.from_csv(_write(tmp_path, header, rows))


def test_range_is_checked(tmp_path):
    table = TableReference.from_csv(str(_table(tmp_path)))
    with pytest.raises(ParameterError, match=r"covers 0 .. 10 s, the run needs 0 .. 20 s"):
        table.covers(0.0, 20.0)
    with pytest.raises(ValueError, match="outside reference table"):
        table(10.5)
    with pytest.raises(ParameterError, match="cannot read"):
        TableReference.from_csv(str(tmp_path / "none.csv"))
