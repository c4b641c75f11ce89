"""Figures of several runs: the channel-by-channel comparison (thesis Figs. 6.3/6.4), a study's
overlays, histograms and the work-precision diagram (the figure helpers are vscmg.results.plots')."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vscmg.results.files import attitude_error_deg, error_rotation_deg
from vscmg.results.plots import (
    _envelope,
    _error_angle_panel,
    _figure,
    _save,
    _thin,
)
from vscmg.results.recording import Result


def _overlay(ax, results: list[Result], labels: list[str], column: str, ylabel: str, values=None) -> None:
    """One channel of several runs on one axis (``values(data)``: what to draw instead of the
    column itself)."""
    for res, name in zip(results, labels, strict=True):
        if values is not None or column in res.data.dtype.names:
            d = _thin(res.data)
            y = d[column] if values is None else values(d)
            if y is not None:
                ax.plot(*_envelope(d["time"], np.asarray(y)), lw=1.0, label=name)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.tick_params(labelsize=7)


def compare_figures(results: list[Result], labels: list[str], out_dir: Path) -> list[Path]:
    """Figs. 6.3/6.4: channel-by-channel overlays of several runs."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    fig, axes = _figure(4, 2, figsize=(11, 10), sharex=True)
    for i in range(1, 4):
        _overlay(axes[i - 1, 0], results, labels, results[0].roles.column("controller", f"omega_err[{i}]"),
                 f"δω{i} [rad/s]")
    # the attitude error in one convention for every law: the rotation from R to B (controller I's
    # beta - beta_r and controller II's quaternion differ in form even where the motion is the same)
    _error_angle_panel(axes[0, 1], [(_thin(r.data)["time"], attitude_error_deg(_thin(r.data), r.roles), name)
                                    for r, name in zip(results, labels, strict=True)])
    for i in range(3):
        _overlay(axes[i + 1, 1], results, labels, "", f"rotation B from R, axis {i + 1} [deg]",
                 values=lambda d, i=i: None if error_rotation_deg(d) is None else error_rotation_deg(d)[:, i])
    axes[0, 0].legend(fontsize=7)
    axes[3, 0].set_visible(False)
    axes[2, 0].xaxis.set_tick_params(labelbottom=True)
    for ax in (axes[2, 0], axes[3, 1]):
        ax.set_xlabel("time [s]", fontsize=8)
    fig.suptitle("Vehicle response: rate error (left) and attitude error, the same form for every law (right)",
                 fontsize=11)
    fig.tight_layout()
    paths.append(_save(fig, out_dir / "compare_response.png"))

    n = max(r.roles.unit_count(r.columns) for r in results)
    controller = results[0].roles.controller
    fig, axes = _figure(n, 2, figsize=(11, 2.2 * n + 1), sharex=True, squeeze=False)
    for j in range(1, n + 1):
        for col_i, (prefix, label) in enumerate(((f"{controller}.Omega_dot_c", "Ω̇_c{} [rad/s²]"),
                                                 (f"{controller}.gamma_dot_d", "γ̇_d{} [rad/s]"))):
            _overlay(axes[j - 1, col_i], results, labels, f"{prefix}[{j}]", label.format(j))
    axes[0, 0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]", fontsize=8)
    fig.suptitle("Control inputs: wheel accelerations (left) and gimbal rates (right)", fontsize=11)
    fig.tight_layout()
    paths.append(_save(fig, out_dir / "compare_inputs.png"))
    return paths


def overlay_figure(results: list[Result], labels: list[str], columns: list[str], title: str, path: Path,
                   units: dict[str, str] | None = None) -> Path:
    """The thesis' channel-by-channel overlay (Figs. 6.3-6.16): one panel per signal, one colour per
    run, a legend on the figure; ``units`` (column -> unit) label the axes."""
    units = units or {}
    groups: dict[str, list[str]] = {}
    for column in columns:  # one column of panels per signal when there are two (thesis layout)
        groups.setdefault(column.split("[", 1)[0], []).append(column)
    if len(groups) == 2:
        slots = list(groups.values())
    else:
        half = int(np.ceil(len(columns) / 2)) if len(columns) > 3 else len(columns)
        slots = [columns[:half], columns[half:]] if len(columns) > 3 else [columns]
    cols, rows = len(slots), max(len(s) for s in slots)
    fig, axes = _figure(rows, cols, figsize=(11 if cols == 2 else 7, 2.0 * rows + 1.2), sharex=True,
                             squeeze=False)
    for c, slot in enumerate(slots):
        for r in range(rows):
            if r < len(slot):
                unit = units.get(slot[r])
                _overlay(axes[r, c], results, labels, slot[r],
                         slot[r].split(".", 1)[-1] + (f" [{unit}]" if unit else ""))
            else:
                axes[r, c].set_visible(False)
        axes[len(slot) - 1, c].xaxis.set_tick_params(labelbottom=True)
    for c, slot in enumerate(slots):
        axes[len(slot) - 1, c].set_xlabel("time [s]", fontsize=8)
    handles, names = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, names, loc="upper right", fontsize=8)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0, 0.85, 0.96))
    return _save(fig, path)


ROUND_OFF_SPREAD = 1e-9
"""A metric whose runs differ by less than this, relative to its size, has one value (the rest
is round-off): said in words, not drawn as a histogram on an offset axis."""


def histogram_figure(values: dict[str, list[float]], title: str, path: Path) -> Path:
    """One histogram per metric of a Monte-Carlo campaign."""
    names = [m for m, v in values.items() if len(v)]
    cols = 2
    rows = max(1, int(np.ceil(len(names) / cols)))
    fig, axes = _figure(rows, cols, figsize=(10, 2.6 * rows + 0.8), squeeze=False)
    for k, name in enumerate(names):
        ax = axes[k // cols, k % cols]
        v = np.asarray(values[name], dtype=float)
        spread, scale = float(np.ptp(v)), float(np.max(np.abs(v)))
        if spread <= ROUND_OFF_SPREAD * max(scale, np.finfo(float).tiny):  # one value up to round-off
            ax.text(0.5, 0.5, f"all {len(v)} runs: {np.mean(v):.6g}\n(spread {spread:.1e}: round-off)",
                    ha="center", va="center", transform=ax.transAxes, fontsize=9)
            ax.set_xticks([])
            ax.set_yticks([])
        else:
            ax.hist(v, bins=min(30, max(5, len(v) // 4)), color="tab:blue", alpha=0.8)
            ax.ticklabel_format(axis="x", useOffset=False)
        ax.set_title(name, fontsize=9)
        ax.tick_params(labelsize=7)
    for k in range(len(names), rows * cols):
        axes[k // cols, k % cols].set_visible(False)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return _save(fig, path)


def work_precision_figure(labels: list[str], wall: list, error: list, path: Path, title: str = "") -> Path:
    """Momentum error against wall time (a work-precision diagram), one point per run."""
    fig, ax = _figure(figsize=(7, 5))
    for label, w, e in zip(labels, wall, error, strict=True):
        if w is not None and e is not None and e > 0:
            ax.loglog([w], [e], "o")
            ax.annotate(label, (w, e), fontsize=7, xytext=(4, 4), textcoords="offset points")
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("relative inertial momentum drift |H_N - H_N(0)| / |H_N(0)|")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(title or "Work-precision: momentum error against wall time")
    fig.tight_layout()
    return _save(fig, path)
