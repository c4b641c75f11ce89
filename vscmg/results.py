"""Run results on disk (CSV, MATLAB .mat, .npz, JSON summary) and the summary metrics.

Every file is written to a temporary name and renamed when complete, so an
interrupted write never leaves a file that looks complete.  A failed run is still
written, with ``"completed": false`` and the error in ``summary.json``.
"""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
from pathlib import Path

import numpy as np

from .master import Result

SETTLING_THRESHOLD_DEG = 0.1
"""Attitude error [deg] below which the response counts as settled."""


def _col(data: np.ndarray, name: str) -> np.ndarray | None:
    return data[name] if name in data.dtype.names else None


def _stack(data: np.ndarray, prefix: str, indices) -> np.ndarray | None:
    cols = [f"{prefix}[{i}]" for i in indices]
    if not all(c in data.dtype.names for c in cols):
        return None
    return np.column_stack([data[c] for c in cols])


def unit_count(data: np.ndarray) -> int:
    """Number of VSCMG units in a result (from the Plant.gamma columns)."""
    return sum(1 for c in data.dtype.names if re.fullmatch(r"Plant\.gamma\[\d+\]", c))


def attitude_error_deg(data: np.ndarray) -> np.ndarray | None:
    """Angle [deg] of the rotation between the body and the reference frame (any law)."""
    beta, beta_r = _stack(data, "Plant.beta", range(4)), _stack(data, "Reference.beta_r", range(4))
    if beta is None or beta_r is None:
        return None
    dot = np.abs(np.sum(beta * beta_r, axis=1)) / (np.linalg.norm(beta, axis=1) * np.linalg.norm(beta_r, axis=1))
    return np.degrees(2.0 * np.arccos(np.clip(dot, 0.0, 1.0)))


def summarize(result: Result) -> dict:
    """The run's key figures (SI units unless the name says otherwise)."""
    data, meta = result.data, result.meta
    t = data["time"]
    out: dict = {
        "completed": bool(meta.get("completed", True)),
        "error": meta.get("error"),
        "parameter_set": meta.get("parameter_set"),
        "mode": meta.get("mode"),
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
    err = attitude_error_deg(data)
    if err is not None and len(err):
        out["attitude_error_final_deg"] = float(err[-1])
        out["attitude_error_max_deg"] = float(err.max())
        above = np.nonzero(err > SETTLING_THRESHOLD_DEG)[0]
        settled = len(above) == 0 or above[-1] < len(err) - 1
        out["settling_threshold_deg"] = SETTLING_THRESHOLD_DEG
        out["settling_time_s"] = (float(t[above[-1] + 1]) if len(above) else float(t[0])) if settled else None
        for start in (400.0,):
            late = err[t >= start]
            if late.size:
                out[f"attitude_error_max_after_{int(start)}s_deg"] = float(late.max())
    w_err = _stack(data, "Controller.omega_err", range(1, 4))
    if w_err is not None and len(w_err):
        out["rate_error_final_rad_s"] = float(np.linalg.norm(w_err[-1]))
    n = unit_count(data)
    gd = _stack(data, "Plant.gamma_dot", range(1, n + 1)) if n else None
    if gd is not None and len(gd):
        out["peak_gimbal_rate_rad_s"] = float(np.abs(gd).max())
        out["peak_gimbal_rate_deg_s"] = math.degrees(out["peak_gimbal_rate_rad_s"])
    delta = _col(data, "Controller.delta")
    if delta is not None and len(delta):
        out["min_singularity_measure_Nms"] = float(delta.min())
    out.update(_power_figures(data, meta))
    H = _stack(data, "Plant.H_N", range(1, 4))
    if H is not None and len(H):
        out["momentum_drift_rel"] = float(np.max(np.linalg.norm(H - H[0], axis=1)) / np.linalg.norm(H[0]))
    return out


def _power_figures(data: np.ndarray, meta: dict) -> dict:
    """Power tracking.  Plant.P_W at t_k is the wheel power with the commands held over
    [t_{k-1}, t_k]; those commands were computed for P_ref(t_{k-1}).  So the tracking
    error of the law compares P_W(t_k) with P_ref(t_{k-1}); the same-time difference
    additionally contains the zero-order-hold lag (slope of the profile x step)."""
    P_W, P_ref = _col(data, "Plant.P_W"), _col(data, "Reference.P_ref")
    out: dict = {}
    if P_W is None or P_ref is None or len(P_W) < 2:
        return out
    if meta.get("output_interval") == meta.get("step") and meta.get("mode") == "propagate":
        out["power_tracking_error_max_W"] = float(np.max(np.abs(P_W[1:] - P_ref[:-1])))
    out["power_difference_same_time_max_W"] = float(np.max(np.abs(P_W[1:] - P_ref[1:])))
    T_W = _col(data, "Plant.T_W")
    if T_W is not None and meta.get("output_interval") == meta.get("step"):
        h = float(meta["step"])
        out["energy_error_J"] = float((T_W[-1] - T_W[0]) - h * np.sum(P_ref[:-1]))
        out["energy_stored_J"] = float(T_W[-1] - T_W[0])
    return out


# -- writing ------------------------------------------------------------------------
def _atomic_write(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def mat_name(column: str) -> str:
    """A valid MATLAB identifier for a column: ``Plant.beta[0]`` -> ``Plant_beta_0``."""
    name = re.sub(r"[^0-9A-Za-z_]", "_", column).strip("_")
    name = re.sub(r"_+", "_", name)
    return name if name[:1].isalpha() else "v_" + name


def write_result(result: Result, out_dir: Path, summary: dict | None = None) -> dict[str, Path]:
    """Write results.csv, results.mat, results.npz and summary.json; returns the paths."""
    from scipy.io import savemat

    out_dir.mkdir(parents=True, exist_ok=True)
    data = result.data
    names = list(data.dtype.names)
    paths = {name: out_dir / name for name in ("results.csv", "results.mat", "results.npz", "summary.json")}

    def csv(tmp):
        # repr() is the shortest text that reads back to the same double, and fast
        table = np.column_stack([data[c] for c in names]) if len(data) else np.zeros((0, len(names)))
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(",".join(names) + "\n")
            f.writelines(",".join(map(repr, row)) + "\n" for row in table.tolist())

    def mat(tmp):
        content = {mat_name(c): data[c] for c in names}
        content["column_names"] = np.array(names, dtype=object)
        with open(tmp, "wb") as f:
            savemat(f, content, do_compression=True, oned_as="column")

    def npz(tmp):
        with open(tmp, "wb") as f:
            np.savez_compressed(f, data=data, meta=np.array(json.dumps(result.meta, default=str)))

    summary = summary if summary is not None else summarize(result)

    def js(tmp):
        Path(tmp).write_text(json.dumps(summary, indent=2, default=str) + "\n")

    _atomic_write(paths["results.csv"], csv)
    _atomic_write(paths["results.mat"], mat)
    _atomic_write(paths["results.npz"], npz)
    _atomic_write(paths["summary.json"], js)  # last: its presence marks a finished write
    return paths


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
