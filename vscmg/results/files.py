"""Run results on disk (.npz, MATLAB .mat, CSV, JSON summary) and the summary of a run.

Every file is written to a temporary name and renamed when complete (see
:mod:`vscmg.results.output`), so an interrupted write never leaves a file that looks
complete.  A failed or interrupted run is still written, with ``"completed": false``
(and the error, or ``"interrupted": true``) in ``summary.json``, which is strict JSON.
"""

from __future__ import annotations

import json
import re
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import orjson

from vscmg.core.attitude import error_angles, error_rotation_vectors
from vscmg.core.csvfile import header_line
from vscmg.results.metrics import SETTLING_THRESHOLD_DEG, RunMetrics, finite_or_none
from vscmg.results.output import OutputFolder, write_atomic
from vscmg.results.recording import Result
from vscmg.roles import Roles

__all__ = ["BUS_METRICS", "RUN_METRICS", "SETTLING_THRESHOLD_DEG", "SUMMARY_METRICS",
           "attitude_error_deg", "csv_lines", "error_rotation_deg", "expected_sizes", "finite_or_none",
           "load_result", "mat_name", "run_label", "summarize", "write_csv", "write_csv_rows",
           "write_mat", "write_npz", "write_result", "write_summary"]


RUN_METRICS = (
    "attitude_error_final_deg", "attitude_error_max_deg", "settling_time_s", "settling_threshold_deg",
    "rate_error_final_rad_s", "peak_gimbal_rate_deg_s", "peak_gimbal_rate_rad_s", "min_singularity_measure_Nms",
    "power_tracking_error_max_W", "power_difference_same_time_max_W", "power_tracking_lag_steps", "energy_stored_J",
    "energy_error_J", "momentum_drift_Nms", "momentum_drift_rel", "completed", "interrupted", "end_time_s", "rows",
    "metrics_points", "wall_time_s", "real_time_factor", "units", "step_s", "stop_time_s", "start_time_s",
    "output_interval_s",
)
"""The scalar figures of every run's summary."""
BUS_METRICS = (
    "bus_energy_to_storage_J", "bus_energy_throughput_J", "bus_energy_error_final_J", "bus_energy_error_max_J",
    "energy_shed_J", "energy_unserved_J", "storage_limited_s", "soc_min", "soc_max", "soc_final",
    "array_power_max_W", "flywheel_rotor_mass_kg", "battery_mass_kg", "battery_equivalent_mass_kg",
    "storage_energy_error_J", "storage_energy_error_rel",
)
"""The scalar figures of a run with a PowerSystem (the masses and the storage bookkeeping
depend on the storage: flywheels or a battery)."""
SUMMARY_METRICS = RUN_METRICS + BUS_METRICS
"""The scalar figures of a run's summary (summary.json) that a study can tabulate as metrics."""


def _stack(data: np.ndarray, prefix: str, indices) -> np.ndarray | None:
    cols = [f"{prefix}[{i}]" for i in indices]
    if not all(c in data.dtype.names for c in cols):
        return None
    return np.column_stack([data[c] for c in cols])


def _attitudes(data: np.ndarray, roles: Roles | None) -> tuple[np.ndarray, np.ndarray] | None:
    roles = Roles.from_columns(data.dtype.names) if roles is None else roles
    beta = _stack(data, roles.column("plant", "beta"), range(4))
    beta_r = _stack(data, roles.column("reference", "beta_r"), range(4))
    if beta is None or beta_r is None:
        return None
    return (beta / np.linalg.norm(beta, axis=1, keepdims=True),
            beta_r / np.linalg.norm(beta_r, axis=1, keepdims=True))


def attitude_error_deg(data: np.ndarray, roles: Roles | None = None) -> np.ndarray | None:
    """Angle [deg] of the rotation between the body and the reference frame (any law); ``roles``: the
    run's (default: from the columns)."""
    pair = _attitudes(data, roles)
    return None if pair is None else np.degrees(error_angles(*pair))


def error_rotation_deg(data: np.ndarray, roles: Roles | None = None) -> np.ndarray | None:
    """The rotation from the reference frame R to the body frame B as a rotation vector [deg]
    (angle x axis, B components), the same whatever control law ran; (rows, 3), or None without
    the attitude columns."""
    pair = _attitudes(data, roles)
    return None if pair is None else np.degrees(error_rotation_vectors(*pair))


def summarize(result: Result) -> dict:
    """The run's key figures (SI units unless the name says otherwise); strict-JSON values.

    The metrics come from every communication point when the master computed them during
    the run (``meta["metrics"]``); for a table made otherwise they are computed from its rows.
    """
    if not isinstance(result, Result):
        raise TypeError(f"summarize takes the Result of a run (vscmg.run, vscmg.load_result), got "
                        f"{type(result).__name__}")
    data, meta = result.data, result.meta
    t = data["time"]
    out: dict = {
        "completed": bool(meta.get("completed", True)),
        "interrupted": bool(meta.get("interrupted", False)),
        "error": meta.get("error"),
        "parameter_set": meta.get("parameter_set"),
        "mode": meta.get("mode"),
        "units": meta.get("units", result.roles.unit_count(data.dtype.names) or None),
        "overrides": meta.get("overrides", {}),
        "replacements": meta.get("replacements", {}),
        "step_s": meta.get("step"),
        "output_interval_s": meta.get("output_interval"),
        "start_time_s": meta.get("start_time"),
        "stop_time_s": meta.get("stop_time"),
        "end_time_s": float(t[-1]) if len(t) else None,
        "rows": int(len(t)),
        "wall_time_s": meta.get("wall_time_s"),
    }
    if meta.get("wall_time_s") and len(t) > 1:
        out["real_time_factor"] = float((t[-1] - t[0]) / meta["wall_time_s"])
    wall = meta.get("wall_time_s") or 0.0
    if wall > 0:
        # the FMUs' times are estimated from every TIMING_EVERY-th point; where the estimate exceeds
        # the wall time (a busy machine preempting a timed call), they are scaled to fill it
        fmu = meta.get("fmu_time_s", {})
        scale = min(1.0, wall / total) if (total := sum(fmu.values())) > 0 else 1.0
        shares = {name: s * scale / wall for name, s in fmu.items()}
        shares["master"] = max(0.0, wall - total * scale) / wall
        out["time_share"] = shares
    if "metrics" in meta:
        figures = dict(meta["metrics"])
        out["metrics_from"] = "every communication point"
    else:
        step = meta.get("step")
        every_point = meta.get("output_interval", step) == step
        # the run's own lag where it was measured; else propagation's one step (an algorithm that delays
        # feedthrough: unknown from the rows alone)
        lag = meta.get("power_lag", 1 if not meta.get("feedthrough_delay", 0) else None) if every_point else None
        figures, _ = RunMetrics.from_rows(data, step if every_point else None, lag,
                                          result.roles).summary()
        out["metrics_from"] = "recorded rows"
    out.update(figures)
    out["warnings"] = list(meta.get("warnings", figures.get("warnings", [])))
    for key in ("rates", "real_time"):  # how the run was stepped and paced, where it said so
        if meta.get(key):
            out[key] = meta[key]
    return finite_or_none(out)


def run_label(meta: dict, limit: int = 90) -> str:
    """What a figure title says of a run: parameter set, units, overrides, replacements, completion."""
    parts = [meta.get("parameter_set") or "run"]
    if meta.get("units"):
        parts.append(f"n = {meta['units']}")
    overrides = [f"{k}={v}" for k, v in (meta.get("overrides") or {}).items()]
    replaced = [f"{k} replaced" for k in (meta.get("replacements") or {})]
    extra = ", ".join(overrides + replaced)
    if len(extra) > limit:
        extra = extra[:limit - 1] + "…"
    details = parts[1:] + ([extra] if extra else [])
    label = parts[0] + (f" ({'; '.join(details)})" if details else "")
    if meta.get("interrupted"):
        label += " (interrupted)"
    elif meta.get("completed") is False:
        label += " (incomplete)"
    return label


# -- writing ------------------------------------------------------------------------
def mat_name(column: str) -> str:
    """A valid MATLAB identifier for a column: ``Plant.beta[0]`` -> ``Plant_beta_0``."""
    name = re.sub(r"[^0-9A-Za-z_]", "_", column).strip("_")
    name = re.sub(r"_+", "_", name)
    return name if name[:1].isalpha() else "v_" + name


CSV_CHUNK_ROWS = 4096


CSV_BYTES_PER_VALUE = 21
"""About what one value takes in results.csv (shortest round-trip text and a comma)."""
FIGURE_BYTES = 300 * 1024


def expected_sizes(data: np.ndarray, figures: bool = True) -> dict[str, int]:
    """About how many bytes each file of a run folder takes (npz: uncompressed, an upper bound)."""
    raw = data.dtype.itemsize * len(data)
    sizes = {"results.npz": raw, "results.mat": raw, "results.csv": CSV_BYTES_PER_VALUE * len(data.dtype) * len(data),
             "summary.json": 8192}
    if figures and len(data) > 1:
        sizes.update({"response.png": FIGURE_BYTES, "power.png": FIGURE_BYTES})
        names = data.dtype.names or ()
        if "PowerSystem.SOC" in names:
            sizes["bus.png"] = FIGURE_BYTES
        if "Estimator.sigma_theta[1]" in names:
            sizes["estimator.png"] = FIGURE_BYTES
        if "GimbalMotors.torque_demand[1]" in names:
            sizes["drives.png"] = FIGURE_BYTES
    return sizes


def write_npz(path: Path, data: np.ndarray, meta: dict) -> None:
    """``results.npz`` (np.load reads it): ``data`` and ``meta`` (JSON text), deflated at level 1
    (as small as numpy's default level within 1 %, in a fraction of the time)."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        for name, array in (("data", np.asarray(data)), ("meta", np.array(json.dumps(meta, default=str)))):
            with z.open(f"{name}.npy", "w", force_zip64=True) as f:
                np.lib.format.write_array(f, array, allow_pickle=False)


def write_mat(path: Path, data: np.ndarray) -> None:
    """``results.mat`` (MATLAB 5), one column vector per column and ``column_names`` (a cell array
    of the column names), uncompressed: compression saved about a third of the size of these
    tables at 60 times the writing time (vscmg/results/matfile.py)."""
    from vscmg.results.matfile import write_columns

    names = list(data.dtype.names)
    write_columns(path, {mat_name(c): np.asarray(data[c]) for c in names}, {"column_names": names})


def csv_lines(table: np.ndarray) -> bytes:
    """Rows of a 2-D float64 table as CSV lines (UTF-8 bytes, each line ended by "\\n"): every value
    the shortest text that reads back to the same double (orjson's Ryu-style formatting of the
    whole block in compiled code, ~14 times as fast as Python's ``repr`` per value; exponents may
    be written ``1e-7`` where ``repr`` writes ``1e-07``).  Rows with a NaN or an infinity, which
    JSON cannot hold, are written with ``repr`` (``nan``, ``inf``, ``-inf``)."""
    table = np.ascontiguousarray(table, dtype=np.float64)
    if table.ndim != 2:
        raise ValueError(f"CSV lines need a 2-D table (rows x columns), got shape {table.shape}")
    if not len(table):
        return b""
    finite = np.isfinite(table).all(axis=1)
    if finite.all():
        return _finite_lines(table)
    out, start = [], 0
    for bad in np.flatnonzero(~finite):
        out.append(_finite_lines(table[start:bad]))
        out.append((",".join(repr(v) for v in table[bad].tolist()) + "\n").encode())
        start = bad + 1
    out.append(_finite_lines(table[start:]))
    return b"".join(out)


def _finite_lines(table: np.ndarray) -> bytes:
    """csv_lines of finite rows (a C-contiguous block of them)."""
    if not len(table):
        return b""
    # a row at a time, b"[a,b]" less its brackets: a third of the time of dumping the block and
    # replacing every b"],[" in its text (a pass and a copy over the whole text)
    dumps, option = orjson.dumps, orjson.OPT_SERIALIZE_NUMPY
    return b"".join([dumps(row, option=option)[1:-1] + b"\n" for row in table])


def write_csv_rows(f, data: np.ndarray, first: int, stop: int) -> None:
    """Rows [first, stop) of the table as CSV lines into the binary file ``f`` (see csv_lines)."""
    for start in range(first, stop, CSV_CHUNK_ROWS):
        f.write(csv_lines(_float_block(data[start:min(stop, start + CSV_CHUNK_ROWS)])))


def _float_block(rows: np.ndarray) -> np.ndarray:
    """Rows of a structured table as a 2-D float64 array: a view where the columns are native
    float64 packed in order (a spooled or recorded table), else a copy.  (numpy's
    structured_to_unstructured does the same, but importing it imports numpy.ma.)"""
    names, fields = rows.dtype.names, rows.dtype.fields
    packed = rows.dtype.itemsize == 8 * len(names) and all(
        fields[c][0] == np.dtype(np.float64) and fields[c][1] == 8 * k for k, c in enumerate(names))
    if packed and rows.flags.c_contiguous:
        return rows.view(np.float64).reshape(len(rows), len(names))
    return np.column_stack([np.asarray(rows[c], dtype=np.float64) for c in names])


def write_csv(path: Path, data: np.ndarray) -> None:
    """``results.csv``: a header of the column names, then every row."""
    with open(path, "wb") as f:
        f.write(header_line(data.dtype.names).encode("utf-8"))
        write_csv_rows(f, data, 0, len(data))


def write_summary(path: Path, summary: dict) -> None:
    Path(path).write_text(json.dumps(finite_or_none(summary), indent=2, default=str, allow_nan=False) + "\n")


TABLE_FILES = {"npz": "results.npz", "mat": "results.mat", "csv": "results.csv"}
"""The result tables a run folder may hold, by the name a study's ``outputs`` gives them."""


def write_result(result: Result, out: OutputFolder | Path, summary: dict | None = None,
                 stage: Callable[[str], None] | None = None, tables=tuple(TABLE_FILES)) -> dict[str, Path]:
    """Write the result ``tables`` (results.npz, results.mat, results.csv: all by default) and
    summary.json (last, always); returns the paths.

    The binary files come first; the CSV is written in chunks of rows, so a table spooled to
    disk is never held in memory at once.  ``stage(name)`` is called before each file.
    """
    chosen = {TABLE_FILES[t] for t in tables}
    folder = run_folder(out)
    data = result.data
    summary = summary if summary is not None else summarize(result)
    stage = stage or (lambda name: None)

    paths = {}
    for name, writer in (("results.npz", lambda tmp: write_npz(tmp, data, result.meta)),
                         ("results.mat", lambda tmp: write_mat(tmp, data)),
                         ("results.csv", lambda tmp: write_csv(tmp, data)),
                         ("summary.json", lambda tmp: write_summary(tmp, summary))):
        if name != "summary.json" and name not in chosen:
            continue
        stage(name)  # summary.json last: its presence marks a finished write
        paths[name] = write_atomic(folder / name, writer)
    return paths


def run_folder(out: OutputFolder | Path) -> Path:
    """The folder of ``out`` (an OutputFolder or a path), made if it is missing."""
    folder = out.path if isinstance(out, OutputFolder) else Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def load_result(path: str | Path) -> Result:
    """Load a run written by ``write_result`` (its folder or its results.npz)."""
    path = Path(path)
    file = path / "results.npz" if path.is_dir() else path
    if not file.is_file():
        raise FileNotFoundError(f"no results at '{path}' (expected a run folder with results.npz)")
    try:
        with np.load(file, allow_pickle=False) as z:
            data = z["data"]
            meta = json.loads(str(z["meta"])) if "meta" in z else {}
    except (ValueError, OSError, KeyError, EOFError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise ValueError(f"'{file}' is not a results.npz that vscmg run wrote (truncated or another file: "
                         f"{type(exc).__name__})") from None
    if data.dtype.names is None or "time" not in data.dtype.names:
        raise ValueError(f"'{file}' is not a results.npz that vscmg run wrote (its table has no time column)")
    return Result(data, meta)
