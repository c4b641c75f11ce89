"""Where the master puts the rows it records: in memory, or spooled to disk as they come.

The master hands over rows in chunks (a 2-D float64 array, one column per result
column); :meth:`Recorder.close` returns every row as a structured array with one
float64 field per column.  :class:`SpoolRecorder` appends the chunks to a raw file
and returns a read-only memory map of it, so a run of 10^7 steps holds one chunk
in memory, not the table.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vscmg.roles import Roles


@dataclass
class Result:
    """Recorded run: a structured array with a ``time`` column and ``Component.variable`` columns."""

    data: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def columns(self) -> tuple[str, ...]:
        return self.data.dtype.names

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    @property
    def roles(self) -> Roles:
        """What played which part in the run (vscmg.roles): as its meta says, else from its columns."""
        return Roles.of_run(self.meta, self.data.dtype.names or ())

    def vector(self, component: str, base: str, indices) -> np.ndarray:
        """Columns ``component.base[i]`` for i in indices, stacked (rows x len(indices))."""
        return np.column_stack([self.data[f"{component}.{base}[{i}]"] for i in indices])

    def select(self, columns=None) -> list[str]:
        """The columns named by ``columns`` (None: all but ``time``), in the run's order: each item
        a column (``Plant.beta[1]``), a signal (``Plant.beta``: its elements) or a component
        (``Plant``: its outputs); KeyError naming an item that matches nothing."""
        names = [c for c in self.columns if c != "time"]
        if columns is None:
            return names
        if isinstance(columns, str):
            columns = [columns]
        chosen: list[str] = []
        for item in columns:
            found = [c for c in names if c == item or c.startswith(item + "[") or c.startswith(item + ".")]
            if not found:
                raise KeyError(f"no column, signal or component '{item}' in this result (columns look like "
                               f"{names[0] if names else 'none'})")
            chosen.extend(c for c in found if c not in chosen)
        return [c for c in names if c in chosen]

    def signal_info(self, column: str) -> dict[str, str]:
        """``{"unit": ..., "description": ...}`` of a column, as its FMU declares it ("" unknown)."""
        return {"unit": "", "description": "", **self.meta.get("signals", {}).get(column, {})}

    def to_pandas(self, columns=None):
        """A pandas DataFrame indexed by ``time`` [s], one column per output (``select``); the units
        and descriptions in ``df.attrs["units"]`` and ``df.attrs["descriptions"]``, the run's
        parameter set and overrides in ``df.attrs["run"]``."""
        import pandas as pd

        names = self.select(columns)
        frame = pd.DataFrame({c: np.asarray(self.data[c]) for c in names},
                             index=pd.Index(np.asarray(self.data["time"]), name="time"))
        frame.attrs["units"] = {c: self.signal_info(c)["unit"] for c in names}
        frame.attrs["descriptions"] = {c: self.signal_info(c)["description"] for c in names}
        frame.attrs["run"] = {k: self.meta.get(k) for k in ("parameter_set", "overrides", "replacements", "units")}
        return frame

    def to_xarray(self, columns=None):
        """An xarray Dataset on the ``time`` coordinate [s], one variable per output (``select``)
        with its ``units`` and ``description`` attributes; the run's parameter set in its attrs."""
        import xarray as xr

        names = self.select(columns)
        time = xr.DataArray(np.asarray(self.data["time"]), dims="time", attrs={"units": "s"})
        variables = {c: xr.DataArray(np.asarray(self.data[c]), dims="time",
                                     attrs={"units": self.signal_info(c)["unit"],
                                            "description": self.signal_info(c)["description"]}) for c in names}
        return xr.Dataset(variables, coords={"time": time},
                          attrs={"parameter_set": str(self.meta.get("parameter_set")),
                                 "overrides": json.dumps(self.meta.get("overrides", {}), default=str)})


CHUNK_ROWS = 256
"""Rows the master collects before handing them to the recorder (small enough that a reader
following a spool file, vscmg.results.writer, is never far behind; large enough to cost nothing)."""


def _dtype(columns: list[str]) -> np.dtype:
    return np.dtype([(c, np.float64) for c in columns])


class Recorder:
    """Base: collects rows; ``close`` returns them as a structured array."""

    columns: list[str]
    streaming = False
    """Whether the master hands over each recorded row at once (else in chunks)."""

    def open(self, columns: list[str], max_rows: int) -> None:
        """Start a table of ``columns``; at most ``max_rows`` rows will come."""
        self.columns = list(columns)

    def append(self, rows: np.ndarray) -> None:
        raise NotImplementedError

    def close(self) -> np.ndarray:
        raise NotImplementedError

    def discard(self) -> None:
        """Drop what was recorded (the run did not start after all)."""


class MemoryRecorder(Recorder):
    """Keeps the rows in memory (the Python API's default)."""

    MAX_BYTES = 8 * 2**30
    """Largest table held in memory; beyond it, record less often or spool to disk."""

    def open(self, columns: list[str], max_rows: int) -> None:
        super().open(columns, max_rows)
        need = max_rows * len(columns) * 8
        if need > self.MAX_BYTES:
            raise MemoryError(
                f"the run would record {max_rows} rows x {len(columns)} columns = {need / 2**30:.1f} GiB, more than "
                f"the {self.MAX_BYTES / 2**30:.0f} GiB kept in memory; record less often (output interval) or "
                "spool to disk (vscmg run does)")
        self._chunks: list[np.ndarray] = []

    def append(self, rows: np.ndarray) -> None:
        self._chunks.append(rows.copy())

    def close(self) -> np.ndarray:
        table = np.concatenate(self._chunks) if self._chunks else np.zeros((0, len(self.columns)))
        self._chunks = []
        # every column is float64: the rows are the structured records already (a view, no copy)
        return np.ascontiguousarray(table, dtype=np.float64).view(_dtype(self.columns)).reshape(len(table))


class SpoolRecorder(Recorder):
    """Appends rows to a raw float64 file and returns a read-only memory map of it.

    Each recorded row reaches the file (the kernel) as it is recorded, with one unbuffered
    write: a process that dies after it loses no row (vscmg.cosim.supervisor reads them back)."""

    streaming = True

    def __init__(self, path: str | Path, on_open: Callable[[list[str], Path], None] | None = None,
                 max_bytes: int | None = None):
        """``max_bytes``: the most the table may take (a spool read back into memory whole: the
        Python API's run); None: as much as the disk holds."""
        self.path = Path(path)
        self.max_bytes = max_bytes
        self._file = None
        self.rows = 0
        self.on_open = on_open  # told (columns, path) once the file exists (vscmg.results.writer follows it)

    def open(self, columns: list[str], max_rows: int) -> None:
        super().open(columns, max_rows)
        need = max_rows * len(columns) * 8
        if self.max_bytes is not None and need > self.max_bytes:
            raise MemoryError(
                f"the run would record {max_rows} rows x {len(columns)} columns = {need / 2**30:.1f} GiB, more than "
                f"the {self.max_bytes / 2**30:.0f} GiB kept in memory; record less often (output interval) or "
                "spool to disk (vscmg run does)")
        free = shutil.disk_usage(self.path.parent).free
        if need > free:
            from vscmg.results.output import human_size

            raise OSError(f"the run would spool {human_size(need)} of results to '{self.path.parent}', which has "
                          f"{human_size(free)} free; free some space or record less often (--output-interval)")
        self._file = open(self.path, "wb", buffering=0)  # noqa: SIM115 - closed in close()/discard()
        self.rows = 0
        if self.on_open is not None:
            self.on_open(self.columns, self.path)

    def append(self, rows: np.ndarray) -> None:
        rows = np.ascontiguousarray(rows, dtype=np.float64)
        written = self._file.write(rows)  # one system call (the master's rows are contiguous already)
        if written != rows.nbytes:  # the rest (a write the kernel cut short)
            data = memoryview(rows).cast("B")[written or 0:]
            while data:  # whole rows reach the file as they come (a reader may follow it)
                data = data[self._file.write(data):]
        self.rows += len(rows)

    def close(self) -> np.ndarray:
        self._file.close()
        return self.table(self.columns)

    def table(self, columns: list[str]) -> np.ndarray:
        """The whole rows in the file as a read-only table of ``columns`` (also when another
        process wrote them)."""
        self.columns = list(columns)
        dtype = _dtype(self.columns)
        self.rows = self.path.stat().st_size // dtype.itemsize if self.path.exists() else 0
        if self.rows == 0:
            return np.zeros(0, dtype=dtype)
        return np.memmap(self.path, dtype=dtype, mode="r", shape=(self.rows,))

    def discard(self) -> None:
        if self._file is not None and not self._file.closed:
            self._file.close()
        if self.path.exists():
            os.unlink(self.path)
