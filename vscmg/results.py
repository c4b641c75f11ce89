"""Run results on disk (.npz, MATLAB .mat, CSV, JSON summary) and the summary of a run.

Every file is written to a temporary name and renamed when complete (see
:mod:`vscmg.output`), so an interrupted write never leaves a file that looks
complete.  A failed or interrupted run is still written, with ``"completed": false``
(and the error, or ``"interrupted": true``) in ``summary.json``, which is strict JSON.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .master import Result
from .metrics import SETTLING_THRESHOLD_DEG, RunMetrics, finite_or_none, unit_indices
from .output import ForkedTask, OutputFolder, write_atomic

__all__ = ["SETTLING_THRESHOLD_DEG", "attitude_error_deg", "load_result", "mat_name", "run_label", "summarize",
           "unit_count", "write_result", "write_run"]


def _stack(data: np.ndarray, prefix: str, indices) -> np.ndarray | None:
    cols = [f"{prefix}[{i}]" for i in indices]
    if not all(c in data.dtype.names for c in cols):
        return None
    return np.column_stack([data[c] for c in cols])


def unit_count(data: np.ndarray) -> int:
    """Number of VSCMG units in a result (from the Plant.gamma columns)."""
    return len(unit_indices(list(data.dtype.names), "Plant.gamma"))


def attitude_error_deg(data: np.ndarray) -> np.ndarray | None:
    """Angle [deg] of the rotation between the body and the reference frame (any law)."""
    beta, beta_r = _stack(data, "Plant.beta", range(4)), _stack(data, "Reference.beta_r", range(4))
    if beta is None or beta_r is None:
        return None
    dot = np.abs(np.sum(beta * beta_r, axis=1)) / (np.linalg.norm(beta, axis=1) * np.linalg.norm(beta_r, axis=1))
    return np.degrees(2.0 * np.arccos(np.clip(dot, 0.0, 1.0)))


def summarize(result: Result) -> dict:
    """The run's key figures (SI units unless the name says otherwise); strict-JSON values.

    The metrics come from every communication point when the master computed them during
    the run (``meta["metrics"]``); for a table made otherwise they are computed from its rows.
    """
    data, meta = result.data, result.meta
    t = data["time"]
    out: dict = {
        "completed": bool(meta.get("completed", True)),
        "interrupted": bool(meta.get("interrupted", False)),
        "error": meta.get("error"),
        "parameter_set": meta.get("parameter_set"),
        "mode": meta.get("mode"),
        "units": meta.get("units", unit_count(data) or None),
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
        shares = {name: s / wall for name, s in meta.get("fmu_time_s", {}).items()}
        shares["master"] = meta.get("master_time_s", 0.0) / wall
        out["time_share"] = shares
    if "metrics" in meta:
        figures = dict(meta["metrics"])
        out["metrics_from"] = "every communication point"
    else:
        step = meta.get("step")
        every_point = meta.get("output_interval", step) == step
        lag = 1 if meta.get("mode", "propagate") == "propagate" and every_point else None
        figures, _ = RunMetrics.from_rows(data, step if every_point else None, lag).summary()
        out["metrics_from"] = "recorded rows"
    out.update(figures)
    out["warnings"] = list(meta.get("warnings", figures.get("warnings", [])))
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
CSV_SECONDS_PER_VALUE = 0.65e-6
"""Rough cost of formatting one CSV value (this machine); only used to share the work of
writing a run between two processes (``write_run``)."""
FIGURE_SECONDS = 1.3
"""Rough cost of importing matplotlib and drawing a run's two figures (same use)."""


def _write_npz(path: Path, data: np.ndarray, meta: dict) -> None:
    """``results.npz`` (np.load reads it): ``data`` and ``meta`` (JSON text), deflated at level 1
    (as small as numpy's default level within 1 %, in a fraction of the time)."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        for name, array in (("data", np.asarray(data)), ("meta", np.array(json.dumps(meta, default=str)))):
            with z.open(f"{name}.npy", "w", force_zip64=True) as f:
                np.lib.format.write_array(f, array, allow_pickle=False)


def _write_mat(path: Path, data: np.ndarray) -> None:
    from scipy.io import savemat

    names = list(data.dtype.names)
    content = {mat_name(c): np.asarray(data[c]) for c in names}
    content["column_names"] = np.array(names, dtype=object)
    with open(path, "wb") as f:
        savemat(f, content, do_compression=True, oned_as="column")


def _write_csv_rows(f, data: np.ndarray, first: int, stop: int) -> None:
    """Rows [first, stop) of the table as CSV lines; repr() is the shortest text that reads
    back to the same double."""
    names = list(data.dtype.names)
    line = ",".join(["%r"] * len(names)) + "\n"
    for start in range(first, stop, CSV_CHUNK_ROWS):
        part = data[start:min(stop, start + CSV_CHUNK_ROWS)]
        table = np.column_stack([part[c] for c in names])
        f.writelines(line % tuple(row) for row in table.tolist())


def _csv_header(data: np.ndarray) -> str:
    return ",".join(data.dtype.names) + "\n"


def _write_summary(path: Path, summary: dict) -> None:
    Path(path).write_text(json.dumps(finite_or_none(summary), indent=2, default=str, allow_nan=False) + "\n")


def write_result(result: Result, out: OutputFolder | Path, summary: dict | None = None,
                 stage: Callable[[str], None] | None = None) -> dict[str, Path]:
    """Write results.npz, results.mat, results.csv and summary.json (last); returns the paths.

    The binary files come first; the CSV is written in chunks of rows, so a table spooled to
    disk is never held in memory at once.  ``stage(name)`` is called before each file.
    """
    folder = _folder(out)
    data = result.data
    summary = summary if summary is not None else summarize(result)
    stage = stage or (lambda name: None)

    def csv(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(_csv_header(data))
            _write_csv_rows(f, data, 0, len(data))

    paths = {}
    for name, writer in (("results.npz", lambda tmp: _write_npz(tmp, data, result.meta)),
                         ("results.mat", lambda tmp: _write_mat(tmp, data)), ("results.csv", csv),
                         ("summary.json", lambda tmp: _write_summary(tmp, summary))):
        stage(name)  # summary.json last: its presence marks a finished write
        paths[name] = write_atomic(folder / name, writer)
    return paths


def _folder(out: OutputFolder | Path) -> Path:
    folder = out.path if isinstance(out, OutputFolder) else Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _draw_figures(result: Result, folder: Path, label: str, stage: Callable[[str], None]) -> None:
    from .plots import power_figure, response_figure

    stage("drawing response.png")
    response_figure(result, folder / "response.png", f"VSCMG Workbench: {label}")
    if "Plant.P_W" in result.data.dtype.names and "Reference.P_ref" in result.data.dtype.names:
        stage("drawing power.png")
        power_figure(result, folder / "power.png", f"Power tracking: {label}")


def write_run(result: Result, out: OutputFolder | Path, label: str, figures: bool = True,
              stage: Callable[[str], None] | None = None, parallel: bool = False) -> dict:
    """A run's folder as ``vscmg run`` writes it: the summary (into ``result.meta``), the result
    files, then response.png and power.png titled with ``label`` (unless ``figures`` is false).
    Returns the summary.

    ``parallel``: share the work with a forked child process where the platform can (the
    child draws the figures and formats the first rows of the CSV, sized so both finish at
    about the same time; the files are the same as written one after another).  Not for a
    process that runs threads of its own (a Dask worker)."""
    stage = stage or (lambda name: None)
    summary = result.meta["summary"] = summarize(result)
    draw = figures and len(result.data) > 1
    if not (parallel and ForkedTask.available()) or not (draw or len(result.data) > CSV_CHUNK_ROWS):
        write_result(result, out, summary, stage=stage)
        if draw:
            _draw_figures(result, _folder(out), label, stage)
        return summary
    _write_shared(result, _folder(out), label, summary, draw, stage)
    return summary


def _write_shared(result: Result, folder: Path, label: str, summary: dict, draw: bool,
                  stage: Callable[[str], None]) -> None:
    """write_run's files with a forked child: it draws the figures and writes CSV rows
    [0, split) to a part file; this process writes the binary files and rows [split, end),
    then joins the CSV and writes summary.json.  A child that fails costs no file: the
    missing rows are written here, and the figures' error is raised at the end."""
    data = result.data
    values = len(data) * len(data.dtype.names)
    csv_seconds = values * CSV_SECONDS_PER_VALUE
    binary_seconds = values * 0.05e-6
    child_csv = max(0.0, min(csv_seconds, (binary_seconds + csv_seconds - (FIGURE_SECONDS if draw else 0.0)) / 2))
    split = int(len(data) * child_csv / csv_seconds) if csv_seconds else 0
    head = folder / ".results.csv.head"
    tail = folder / ".results.csv.tail"

    def child() -> None:
        if split:
            part = head.with_suffix(".writing")
            with open(part, "w", encoding="utf-8") as f:
                _write_csv_rows(f, data, 0, split)
            os.replace(part, head)
        if draw:
            _draw_figures(result, folder, label, lambda name: None)

    task = ForkedTask(child, "drawing the figures")
    failure: RuntimeError | None = None
    try:
        stage("results.npz")
        write_atomic(folder / "results.npz", lambda tmp: _write_npz(tmp, data, result.meta))
        stage("results.mat")
        write_atomic(folder / "results.mat", lambda tmp: _write_mat(tmp, data))
        stage("results.csv")
        with open(tail, "w", encoding="utf-8") as f:
            _write_csv_rows(f, data, split, len(data))
        stage("drawing figures" if draw else "results.csv")
        try:
            task.finish()
        except RuntimeError as exc:
            failure = exc
        task = None

        def csv(tmp):
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(_csv_header(data))
                if split and head.is_file():
                    with open(head, encoding="utf-8") as part:
                        shutil.copyfileobj(part, f, 1 << 20)
                elif split:  # the child did not get there: its rows are written here
                    _write_csv_rows(f, data, 0, split)
                with open(tail, encoding="utf-8") as part:
                    shutil.copyfileobj(part, f, 1 << 20)

        write_atomic(folder / "results.csv", csv)
        stage("summary.json")
        write_atomic(folder / "summary.json", lambda tmp: _write_summary(tmp, summary))
    finally:
        if task is not None:
            try:
                task.finish()
            except RuntimeError:
                pass
        for path in (head, tail, head.with_suffix(".writing")):
            if path.exists():
                path.unlink()
    if failure is not None:
        raise failure


def load_result(path: str | Path) -> Result:
    """Load a run written by ``write_result`` (its folder or its results.npz)."""
    path = Path(path)
    file = path / "results.npz" if path.is_dir() else path
    if not file.is_file():
        raise FileNotFoundError(f"no results at '{path}' (expected a run folder with results.npz)")
    with np.load(file, allow_pickle=False) as z:
        data = z["data"]
        meta = json.loads(str(z["meta"])) if "meta" in z else {}
    return Result(data, meta)
