"""CSV files the workbench writes and reads (RFC 4180: a field with a comma, a quote or a line
break is quoted, quotes doubled).  Column names such as ``Plant.I_T[1,2]`` contain commas, so
every header goes through :func:`header_line` and every header is read back with :mod:`csv`.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable

import numpy as np

from .errors import ParameterError


def header_line(names: Iterable[str]) -> str:
    """One CSV header line (with its line end) of the given column names, quoted where needed."""
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(list(names))
    return buffer.getvalue()


def _numbered_rows(path: str, parameter: str, where: str) -> list[tuple[int, list[str]]]:
    """(line number, cells) of each row of a CSV file that is not blank or a '#' comment (a UTF-8
    byte-order mark accepted); ParameterError naming ``parameter`` and ``where`` otherwise."""
    try:
        with open(path, encoding="utf-8-sig", newline="") as f:
            return [(number, row) for number, row in enumerate(csv.reader(f), start=1)
                    if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")]
    except OSError as exc:
        raise ParameterError(parameter, f"cannot read {where}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ParameterError(parameter, f"{where} is not a text CSV file (byte {exc.start} is not UTF-8)") from None
    except csv.Error as exc:
        raise ParameterError(parameter, f"{where} is not a valid CSV file: {exc}") from None


def read_columns(path: str, parameter: str, what: str, required: tuple[str, ...], extra: str = "") -> dict:
    """Columns of a CSV file with a header line (any order; '#' lines, blank lines and extra columns
    ignored; a UTF-8 byte-order mark accepted), all finite, with a strictly increasing ``time``
    column; ParameterError naming ``parameter``, the file and the line otherwise."""
    where = f"{what} '{path}'"
    numbered = _numbered_rows(path, parameter, where)
    if len(numbered) < 3:
        raise ParameterError(parameter, f"{where} needs a header line and at least two rows")
    header = [h.strip() for h in numbered[0][1]]
    twice = sorted({h for h in header if header.count(h) > 1 and h})
    if twice:
        raise ParameterError(parameter, f"{where} names the column(s) {', '.join(twice)} more than once (line "
                                        f"{numbered[0][0]}); which one is meant?")
    missing = [c for c in required if c not in header]
    if missing:
        raise ParameterError(parameter, f"{where} lacks the column(s) {', '.join(missing)} "
                                        f"(needs {', '.join(required)}{' ' + extra if extra else ''})")
    rows = []
    for number, cells in numbered[1:]:
        if len(cells) != len(header):
            raise ParameterError(parameter, f"{where} line {number}: {len(cells)} values for {len(header)} columns")
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            raise ParameterError(parameter, f"{where} line {number}: a value is not a number") from None
    data = np.array(rows)
    lines = [number for number, _ in numbered[1:]]
    if not np.all(np.isfinite(data)):
        bad = int(np.argmax(~np.all(np.isfinite(data), axis=1)))
        raise ParameterError(parameter, f"{where} line {lines[bad]}: values must be finite")
    col = {name: data[:, header.index(name)] for name in header}
    time = col["time"]
    steps = np.diff(time)
    if np.any(steps <= 0.0):
        bad = int(np.argmax(steps <= 0.0)) + 1
        raise ParameterError(parameter, f"{where} line {lines[bad]}: time must increase strictly "
                                        f"({time[bad]:g} follows {time[bad - 1]:g})")
    return col


def read_series(path: str, parameter: str, what: str, value: str) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """(times [s], values, file line of each row) of a two-column CSV file (time, ``value``): an
    optional header line of two names, '#' lines and blank lines ignored, a UTF-8 byte-order mark
    accepted, every value finite and the times strictly increasing; ParameterError naming
    ``parameter``, the file and the line otherwise."""
    where = f"{what} '{path}'"
    numbered = [(number, [c.strip() for c in row]) for number, row in _numbered_rows(path, parameter, where)]
    if not numbered:
        raise ParameterError(parameter, f"{where} is empty: it needs rows of time, {value}")

    def numbers(cells: list[str]) -> list[float] | None:
        try:
            return [float(c) for c in cells]
        except ValueError:
            return None

    if numbers(numbered[0][1]) is None:  # a header line
        line, names = numbered.pop(0)
        if len(names) != 2 or len(set(names)) != 2:
            raise ParameterError(parameter, f"{where} line {line}: the header must name two columns (time, {value}); "
                                            f"got {', '.join(names)}")
    if not numbered:
        raise ParameterError(parameter, f"{where} has a header but no rows of time, {value}")
    rows, lines = [], []
    for line, cells in numbered:
        if len(cells) != 2:
            raise ParameterError(parameter, f"{where} line {line}: {len(cells)} values; it needs two (time, {value})")
        row = numbers(cells)
        if row is None or not all(np.isfinite(row)):
            raise ParameterError(parameter, f"{where} line {line}: a value is missing, not a number or not finite")
        rows.append(row)
        lines.append(line)
    data = np.array(rows)
    steps = np.diff(data[:, 0])
    if np.any(steps <= 0.0):
        bad = int(np.argmax(steps <= 0.0)) + 1
        raise ParameterError(parameter, f"{where} line {lines[bad]}: time must increase strictly "
                                        f"({data[bad, 0]:g} s follows {data[bad - 1, 0]:g} s)")
    return data[:, 0], data[:, 1], lines


TIME_RESOLUTION = 1e-9
"""Relative time resolution of a table: a time this close to its first or last row (relative to
max(1 s, |t|)) is that row; a run's grid time ``start + k h`` misses an end point by round-off."""


def table_time(t: float, time: np.ndarray, what: str) -> float:
    """``t`` inside [time[0], time[-1]] (an end point within TIME_RESOLUTION is the end point);
    ValueError naming the table ``what`` outside."""
    slack = TIME_RESOLUTION * max(1.0, abs(t))
    if time[0] - slack <= t <= time[-1] + slack:
        return min(max(t, float(time[0])), float(time[-1]))
    raise ValueError(f"t = {t:.9g} s is outside {what} ({time[0]:g} .. {time[-1]:g} s)")


def check_covers(time: np.ndarray, start: float, stop: float, parameter: str, what: str) -> None:
    """ParameterError naming ``parameter`` when [start, stop] is not inside the table's times
    (within TIME_RESOLUTION)."""
    slack = TIME_RESOLUTION * max(1.0, abs(start), abs(stop))
    if start < time[0] - slack or stop > time[-1] + slack:
        raise ParameterError(parameter, f"{what} covers {time[0]:g} .. {time[-1]:g} s, the run needs "
                                        f"{start:g} .. {stop:g} s")
