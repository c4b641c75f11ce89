"""Every delimited file the workbench writes, read back as other readers read it (Python's csv,
numpy, pandas): RFC 4180 quoting of names with commas (``Plant.I_T[1,2]``), header length equal
to every row's, every column equal to the binary result; and the workbench's own CSV reader
(vscmg/core/csvfile.py) on what other tools write."""

import csv
import io
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from vscmg.core.csvfile import check_covers, header_line, read_columns, table_time
from vscmg.core.errors import ParameterError
from vscmg.results.files import csv_lines, load_result


def read_with_csv(path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def test_header_line_quotes_what_needs_quoting():
    line = header_line(["time", "Plant.I_T[1,2]", 'odd "name"', "Plant.beta[0]"])
    assert line == 'time,"Plant.I_T[1,2]","odd ""name""",Plant.beta[0]\n'
    assert next(csv.reader(io.StringIO(line))) == ["time", "Plant.I_T[1,2]", 'odd "name"', "Plant.beta[0]"]


def test_csv_lines_round_trip_every_double_including_non_finite_rows():
    rng = np.random.default_rng(7)
    table = rng.standard_normal((200, 9)) * 10.0 ** rng.integers(-320, 308, (200, 9))
    table[0, :4] = [0.0, -0.0, 5e-324, np.finfo(float).max]
    table[0, 4:] = [1e-5, 1e-7, 1e16, 0.1, 1.0 / 3.0]
    table[3, 2], table[17, 0], table[17, 8], table[199, 5] = np.nan, np.inf, -np.inf, np.nan
    text = csv_lines(table).decode("utf-8")
    assert text.endswith("\n") and text.count("\n") == len(table)
    back = np.array([[float(v) for v in row] for row in csv.reader(io.StringIO(text))])
    np.testing.assert_array_equal(back, table)  # every value reads back to the same double (NaN where NaN)
    assert np.signbit(back[0, 1]) and back[0, 2] == 5e-324
    lines = text.splitlines()
    assert lines[3].split(",")[2] == "nan" and lines[17].split(",")[::8] == ["inf", "-inf"]
    for value, written in zip(table[1:].ravel().tolist(), ",".join(lines[1:]).split(","), strict=True):
        if "e" not in repr(value) and np.isfinite(value):
            assert written == repr(value)  # where repr has no exponent, the same text
    frame = pd.read_csv(io.StringIO("a,b,c,d,e,f,g,h,i\n" + text), header=0)
    np.testing.assert_array_equal(frame.to_numpy(), table)
    assert csv_lines(np.zeros((0, 3))) == b""


def test_csv_rows_of_a_table_whose_columns_are_not_packed_doubles():
    """A recorded table is viewed as a 2-D block; one with other column types is converted."""
    from vscmg.results.files import write_csv_rows

    mixed = np.zeros(5, dtype=[("time", np.float64), ("count", np.int32), ("x", np.float32), ("y", np.float64)])
    mixed["time"], mixed["count"], mixed["x"], mixed["y"] = np.arange(5) * 0.1, np.arange(5) - 2, 0.5, 1.0 / 3.0
    packed = np.zeros(5, dtype=[("time", np.float64), ("y", np.float64)])
    packed["time"], packed["y"] = mixed["time"], mixed["y"]
    for table in (mixed, packed, packed[1:4]):
        f = io.BytesIO()
        write_csv_rows(f, table, 1, len(table))
        rows = list(csv.reader(io.StringIO(f.getvalue().decode())))
        assert len(rows) == len(table) - 1
        for k, row in enumerate(rows, start=1):
            assert [float(v) for v in row] == [float(table[k][c]) for c in table.dtype.names]


def test_results_csv_reads_back_in_every_reader(system_ssp, tmp_path):
    out = tmp_path / "run"
    subprocess.run([sys.executable, "-m", "vscmg", "run", str(system_ssp), "--stop", "3", "--out", str(out),
                    "--no-plots", "--quiet"], check=True, capture_output=True, text=True)
    data = load_result(out).data
    names = list(data.dtype.names)
    assert "Plant.I_T[1,2]" in names  # a name with a comma
    header, rows = read_with_csv(out / "results.csv")
    assert header == names
    assert {len(r) for r in rows} == {len(header)} and len(rows) == len(data)
    table = np.array(rows, dtype=float)
    for j, name in enumerate(names):
        np.testing.assert_array_equal(table[:, j], data[name], err_msg=name)  # shortest text: exact round trip
    np.testing.assert_array_equal(np.loadtxt(out / "results.csv", delimiter=",", skiprows=1), table)
    frame = pd.read_csv(out / "results.csv")
    assert list(frame.columns) == names
    for name in names:
        np.testing.assert_array_equal(frame[name].to_numpy(), data[name], err_msg=name)


@pytest.mark.slow
def test_study_tables_read_back_in_every_reader(system_ssp, tmp_path):
    from vscmg.campaigns.campaign import Campaign
    from vscmg.campaigns.study import load_study

    study = tmp_path / "study.toml"
    study.write_text("""
name = "quoted"
description = "overrides whose names hold commas"
per_run_figures = false
[base]
parameters = "regulation-controller1"
stop = 1.0
[[variant]]
name = "stiff"
set = { "Controller.K[1,1]" = 1400.0, "Controller.K[2,2]" = 1400.0 }
[[variant]]
name = "soft"
set = { "Controller.K[1,1]" = 350.0 }
""")
    out = tmp_path / "out"
    Campaign(load_study(study), system_ssp, out).run(workers=1)
    header, rows = read_with_csv(out / "summary.csv")
    assert {len(r) for r in rows} == {len(header)} and len(rows) == 2
    overrides = dict(zip([r[0] for r in rows], [r[header.index("overrides")] for r in rows], strict=True))
    assert "Controller.K[1,1]=1400.0" in overrides["stiff"] and "Controller.K[2,2]" in overrides["stiff"]
    frame = pd.read_csv(out / "summary.csv")
    assert list(frame.columns) == header and list(frame["run"]) == ["stiff", "soft"]


def test_statistics_csv_reads_back(tmp_path):
    from vscmg.campaigns.campaign import Campaign

    class Stub(Campaign):  # the table writer alone, on figures with a comma in a metric name
        def __init__(self):
            self.out = tmp_path

        def statistics(self):
            return {"a,b": {"runs": 2, "mean": 1.0, "std": 0.0, "p5": 1.0, "p50": 1.0, "p95": 1.0, "min": 1.0,
                            "max": 1.0}}

    Stub.write_statistics(Stub())
    header, rows = read_with_csv(tmp_path / "statistics.csv")
    assert rows == [["a,b", "2", "1.0", "0.0", "1.0", "1.0", "1.0", "1.0", "1.0"]] and len(header) == 9
    assert list(pd.read_csv(tmp_path / "statistics.csv")["metric"]) == ["a,b"]


def test_reference_table_reads_back_in_every_reader(tmp_path):
    from vscmg.core.reference import TABLE_COLUMNS, TableReference, write_reference_table

    t = np.linspace(0.0, 10.0, 11)
    beta = np.tile([1.0, 0.0, 0.0, 0.0], (11, 1))
    rates = np.zeros((11, 3))
    path = tmp_path / "ref.csv"
    write_reference_table(str(path), t, beta, rates, rates, P_ref=np.full(11, 5.0))
    header, rows = read_with_csv(path)
    assert header == [*TABLE_COLUMNS, "P_ref"] and {len(r) for r in rows} == {len(header)}
    assert list(pd.read_csv(path).columns) == header
    assert TableReference.from_csv(str(path)).power(10.0) == 5.0


def test_the_reader_takes_quoted_headers_a_bom_and_comments(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text('\ufeff# made by a spreadsheet\n"time","tau_d[1]","tau_d[2]","tau_d[3]","x,y"\n'
                    "0,1,2,3,9\n\n1,4,5,6,9\n", encoding="utf-8")
    col = read_columns(str(path), "table", "disturbance table", ("time", "tau_d[1]", "tau_d[2]", "tau_d[3]"))
    np.testing.assert_array_equal(col["tau_d[2]"], [2.0, 5.0])
    assert "x,y" in col


@pytest.mark.parametrize("text, words", [
    ("time,a\n0,1\n", "needs a header line and at least two rows"),
    ("time,a\n0,1\n1,2,3\n", "line 3: 3 values for 2 columns"),
    ("time,a\n0,1\n0,2\n", "line 3: time must increase strictly"),
    ("time,a\n0,1\n1,x\n", "line 3: a value is not a number"),
    ("time,b\n0,1\n1,2\n", "lacks the column(s) a"),
])
def test_the_reader_names_the_line_and_the_rule(tmp_path, text, words):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ParameterError, match=f"'table'.*{__import__('re').escape(words)}"):
        read_columns(str(path), "table", "table", ("time", "a"))


def test_a_grid_time_that_misses_an_end_point_by_round_off_is_that_end_point():
    time = np.array([0.0, 5927.0])
    last = np.nextafter(5927.0, np.inf)  # 5927.000000000001, the last grid point of a one-orbit run
    assert table_time(last, time, "t") == 5927.0
    check_covers(time, 0.0, last, "table", "t")  # no error
    with pytest.raises(ValueError, match="outside t"):
        table_time(5927.1, time, "t")
    with pytest.raises(ParameterError, match="covers 0 .. 5927 s, the run needs 0 .. 5928 s"):
        check_covers(time, 0.0, 5928.0, "table", "t")
