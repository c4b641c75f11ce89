"""Figures in the layout of the thesis' chapter 6 (matplotlib, written as PNG)."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from vscmg.user_cache import prepare_matplotlib

prepare_matplotlib()  # before matplotlib reads its configuration folder
import matplotlib  # noqa: E402

# titles at a fixed height: placed automatically, matplotlib measures every tick label of each panel
# first (a sixth of a figure's drawing time); no panel has tick labels on top
matplotlib.rcParams["axes.titley"] = 1.0
import numpy as np  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from vscmg.pipes import receive, send  # noqa: E402
from vscmg.results.files import SETTLING_THRESHOLD_DEG, attitude_error_deg  # noqa: E402
from vscmg.results.output import write_atomic  # noqa: E402
from vscmg.results.recording import Result  # noqa: E402

RPM_PER_RAD_S = 60.0 / (2.0 * np.pi)


def _figure(*args, figsize: tuple[float, float], **kwargs):
    """A figure on the Agg canvas and its axes (``Figure.subplots`` arguments).  No pyplot: no
    global figure registry to close, nothing shared between threads, and a tenth of a second
    less to import."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(*args, **kwargs)


FIGURE_FORMATS = ("png", "pdf", "svg")
"""The formats a figure is written in, by its file's suffix."""


def _save(fig, path: Path) -> Path:
    """Write the figure in the format its suffix names (PNG, PDF or SVG) under a unique temporary
    name, then rename (never a half-written file)."""
    path = Path(path)
    kind = path.suffix[1:].lower()
    if kind not in FIGURE_FORMATS:
        raise ValueError(f"'{path}': a figure is written as {', '.join('.' + f for f in FIGURE_FORMATS)}; "
                         f"got '{path.suffix or 'no suffix'}'")
    if kind == "png":  # zlib level 1: a sixth of the encoding time of the default 6, files about 15 % larger
        return write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png",
                                                          pil_kwargs={"compress_level": 1}))
    return write_atomic(path, lambda tmp: fig.savefig(tmp, format=kind))


MAX_POINTS = 100_000
"""Most points drawn per line; longer runs are drawn from every k-th row (the files keep them all)."""


def _thin(data):
    """Every k-th row of a long table (and the last), so a figure of a 10^7-step run stays small."""
    k = max(1, -(-len(data) // MAX_POINTS))
    if k == 1:
        return data
    rows = np.r_[np.arange(0, len(data), k), len(data) - 1]
    return data[np.unique(rows)]


DRAWN_BUCKETS = 1000
"""A line with more points is drawn from the lowest and highest point of each of this many
buckets (about two per pixel column of a panel): the same picture, drawn faster."""


def _envelope(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) reduced to each bucket's extremes, in time order (every peak and spike is kept)."""
    n = len(t)
    if n <= 4 * DRAWN_BUCKETS:
        return t, y
    size = -(-n // DRAWN_BUCKETS)
    padded = np.concatenate([y, np.full(size * DRAWN_BUCKETS - n, y[-1])]).reshape(DRAWN_BUCKETS, size)
    base = np.arange(DRAWN_BUCKETS) * size
    keep = np.unique(np.concatenate([[0, n - 1], np.minimum(base + np.argmin(padded, axis=1), n - 1),
                                     np.minimum(base + np.argmax(padded, axis=1), n - 1)]))
    return t[keep], y[keep]


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _power_of_ten(value: float, _position=None) -> str:
    """A log axis' major tick label as plain text, ``10⁻³`` (matplotlib's default is mathtext,
    whose first use in a process builds its parser: a fifth of a figure's drawing time)."""
    if value <= 0.0:
        return ""
    exponent = int(np.round(np.log10(value)))
    return "10" + str(exponent).translate(_SUPERSCRIPT)


def _log_axis(axis) -> None:
    """Decade labels as plain text; minor ticks at 2 and 5 of each decade, labelled (plain text
    too) only when the axis spans too few decades to show more than one decade label."""
    from matplotlib.ticker import FuncFormatter, LogFormatter, LogLocator

    axis.set_major_formatter(FuncFormatter(_power_of_ten))
    axis.set_minor_locator(LogLocator(base=10.0, subs=(2.0, 5.0)))
    axis.set_minor_formatter(LogFormatter(base=10.0, labelOnlyBase=False, minor_thresholds=(1, 0.4)))


def _columns(data, prefix, indices):
    return [(i, data[f"{prefix}[{i}]"]) for i in indices if f"{prefix}[{i}]" in data.dtype.names]


def _panel(ax, t, series, title, ylabel, scale=1.0, label_fmt="{}"):
    for i, y in series:
        ax.plot(*_envelope(t, np.asarray(y) * scale), lw=1.0, label=label_fmt.format(i))
    ax.set_title(title, fontsize=9)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.tick_params(labelsize=7)
    if len(series) > 1:
        ax.legend(fontsize=6, loc="best", ncol=2)


def response_figure(result: Result, path: Path, title: str = "") -> Path:
    """Fig. 6.1/6.2: beta, beta error, omega, omega error, Omega, gamma, gamma_dot, delta."""
    d = _thin(result.data)
    t = d["time"]
    roles = result.roles
    n = roles.unit_count(d.dtype.names)
    units = range(1, n + 1)
    plant = roles.plant
    fig, axes = _figure(4, 2, figsize=(11, 10), sharex=True)
    _panel(axes[0, 0], t, _columns(d, f"{plant}.beta", range(4)), "attitude β (N→B)", "[-]", label_fmt="β{}")
    _error_angle_panel(axes[0, 1], [(t, attitude_error_deg(d, roles), None)])
    _panel(axes[1, 0], t, _columns(d, f"{plant}.omega", range(1, 4)), "body rate ω", "[rad/s]", label_fmt="ω{}")
    _panel(axes[1, 1], t, _columns(d, roles.column("controller", "omega_err"), range(1, 4)), "rate error δω",
           "[rad/s]", label_fmt="δω{}")
    _panel(axes[2, 0], t, _columns(d, f"{plant}.Omega", units), "wheel speed Ω", "[rpm]", RPM_PER_RAD_S, "Ω{}")
    _panel(axes[2, 1], t, _columns(d, f"{plant}.gamma", units), "gimbal angle γ", "[deg]", np.degrees(1.0), "γ{}")
    _panel(axes[3, 0], t, _columns(d, f"{plant}.gamma_dot", units), "gimbal rate γ̇", "[rad/s]", label_fmt="γ̇{}")
    delta = roles.column("controller", "delta")
    if delta in d.dtype.names:
        _panel(axes[3, 1], t, [("", d[delta])], "singularity measure δ = σ_min(C1)", "[N m s]")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]", fontsize=8)
    fig.suptitle(title or "VSCMG Workbench response", fontsize=11)
    # fixed margins: tight_layout would lay the ticks out twice (half the drawing time)
    fig.subplots_adjust(left=0.075, right=0.985, bottom=0.05, top=0.935, hspace=0.3, wspace=0.2)
    return _save(fig, path)


def _error_angle_panel(ax, lines: list[tuple[np.ndarray, np.ndarray | None, str | None]]) -> None:
    """The attitude error angle [deg] of each (t, angle, label) on a log axis, with the settling
    threshold drawn: settling is where a line goes below it and stays."""
    drawn = False
    for t, angle, label in lines:
        if angle is None:
            continue
        floor = np.maximum(angle, 1e-12)  # an exact zero has no place on a log axis
        ax.semilogy(*_envelope(t, floor), lw=1.0, label=label)
        drawn = True
    if drawn:
        ax.axhline(SETTLING_THRESHOLD_DEG, color="k", ls="--", lw=0.8,
                   label=f"settled: {SETTLING_THRESHOLD_DEG:g}°")
        ax.legend(fontsize=6, loc="best")
    if drawn:
        _log_axis(ax.yaxis)
    ax.set_title("attitude error angle (B from R, any law)", fontsize=9)
    ax.set_ylabel("[deg]", fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    ax.tick_params(labelsize=7)


def has_power_tracking(result: Result) -> bool:
    """Whether a run has the wheel power and the power command it tracked (for power.png)."""
    names = result.data.dtype.names
    roles = result.roles
    return roles.column("plant", "P_W") in names and roles.power_command is not None and roles.power_command in names


def bus_figure(result: Result, path: Path, title: str = "") -> Path:
    """The power balance over the orbits: array, load and storage power with the eclipses
    shaded, the state of charge, and the bus energy error (PowerSystem outputs, docs/model.md §18)."""
    d = _thin(result.data)
    t = d["time"]
    names = d.dtype.names
    wheels = result.roles.column("plant", "P_W")
    fig, (top, middle, bottom) = _figure(3, 1, figsize=(10, 8), sharex=True, height_ratios=(3, 2, 1))
    dark = np.asarray(d["PowerSystem.eclipse"]) > 0.5
    for ax in (top, middle, bottom):
        ax.fill_between(t, 0, 1, where=dark, transform=ax.get_xaxis_transform(), color="0.85", lw=0,
                        label="eclipse" if ax is top else None)
    for column, label, style in (("PowerSystem.P_array", "array", "-"), ("PowerSystem.P_load", "load", "-"),
                                 ("PowerSystem.P_storage", "to storage (surplus)", "--"),
                                 (wheels, "flywheels P_W", "-"), ("Battery.P_taken", "battery", "-"),
                                 ("PowerSystem.P_shed", "shed", ":")):
        if column in names and (column != wheels or "Battery.P_taken" not in names):
            top.plot(*_envelope(t, np.asarray(d[column])), style, lw=1.0, label=label)
    top.set_ylabel("power [W]")
    top.legend(fontsize=7, ncol=4, loc="upper right")
    middle.plot(*_envelope(t, 100.0 * np.asarray(d["PowerSystem.SOC"])), lw=1.2, color="C2")
    middle.set_ylabel("usable state of charge [%]")
    bottom.plot(*_envelope(t, np.asarray(d["PowerSystem.E_bus"])), lw=0.8, color="C3")
    bottom.set_ylabel("bus energy error [J]", fontsize=8)
    bottom.set_xlabel("time [s]")
    for ax in (top, middle, bottom):
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=7)
    fig.suptitle(title or "Power balance", fontsize=11)
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.07, top=0.93, hspace=0.12)
    return _save(fig, path)


def has_estimator(result: Result) -> bool:
    """Whether a run has the Estimator's outputs and the true state to judge them (estimator.png)."""
    names = result.data.dtype.names
    return "Estimator.sigma_theta[1]" in names and "Sensors.gyro_bias[1]" in names


def estimator_figure(result: Result, path: Path, title: str = "") -> Path:
    """Attitude and gyro-bias estimation errors per B axis against the filter's own +-3 sigma
    (docs/model.md §17): the attitude error is the rotation vector from the estimate to the truth."""
    from vscmg.core.attitude import error_rotation_vectors

    d = _thin(result.data)
    t = d["time"]
    plant = result.roles.plant
    truth = np.column_stack([d[f"{plant}.beta[{i}]"] for i in range(4)])
    estimate = np.column_stack([d[f"Estimator.beta_e[{i}]"] for i in range(4)])
    started = np.linalg.norm(estimate, axis=1) > 0.5  # zeros until the first star-tracker sample
    angle_err = np.zeros((len(t), 3))
    angle_err[started] = np.degrees(error_rotation_vectors(truth[started], estimate[started]))
    fig, axes = _figure(2, 3, figsize=(12, 6), sharex=True)
    for k in range(3):
        sigma = np.degrees(np.asarray(d[f"Estimator.sigma_theta[{k + 1}]"]))
        ax = axes[0, k]
        ax.plot(t[started], angle_err[started, k], lw=0.8, label="error")
        ax.plot(t[started], 3 * sigma[started], "k--", lw=0.7, label="±3σ")
        ax.plot(t[started], -3 * sigma[started], "k--", lw=0.7)
        ax.set_title(f"attitude error about B{k + 1} [deg]", fontsize=9)
        late = started & (t >= t[0] + 0.05 * (t[-1] - t[0]))  # the first sample's wide sigma would hide the rest
        if late.any():
            top = 1.3 * max(float(np.max(np.abs(angle_err[late, k]))), float(np.max(3 * sigma[late])))
            ax.set_ylim(-top, top)
        bias_err = np.degrees(np.asarray(d[f"Sensors.gyro_bias[{k + 1}]"]) - d[f"Estimator.bias_e[{k + 1}]"]) * 3600
        sb = np.degrees(np.asarray(d[f"Estimator.sigma_bias[{k + 1}]"])) * 3600
        ax = axes[1, k]
        ax.plot(t[started], bias_err[started], lw=0.8, color="C1", label="error")
        ax.plot(t[started], 3 * sb[started], "k--", lw=0.7, label="±3σ")
        ax.plot(t[started], -3 * sb[started], "k--", lw=0.7)
        ax.set_title(f"gyro bias error, B{k + 1} [deg/h]", fontsize=9)
        ax.set_xlabel("time [s]")
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(title or "Attitude estimation", fontsize=11)
    fig.tight_layout()
    return _save(fig, path)


def has_drives(result: Result) -> bool:
    """Whether a run has servo drives on a torque-input plant (drives.png)."""
    names = result.data.dtype.names
    return "GimbalMotors.torque_demand[1]" in names and result.roles.column("plant", "u_g_load[1]") in names


def drives_figure(result: Result, path: Path, title: str = "") -> Path:
    """Each gimbal and wheel motor's torque against its load, its demand and its limits (where it
    has any), with the times at a limit shaded (docs/model.md §16)."""
    d = _thin(result.data)
    t = d["time"]
    n = result.roles.unit_count(d.dtype.names)
    plant = result.roles.plant
    fig, axes = _figure(n, 2, figsize=(11, 2.2 * n + 1), sharex=True, squeeze=False)
    for j in range(1, n + 1):
        for col, (motors, torque, load) in enumerate((("GimbalMotors", "u_g_motor", "u_g_load"),
                                                       ("WheelMotors", "u_s_motor", "u_s_load"))):
            ax = axes[j - 1, col]
            if f"{motors}.saturated[{j}]" in d.dtype.names:
                at_limit = np.asarray(d[f"{motors}.saturated[{j}]"]) > 0.5
                ax.fill_between(t, 0, 1, where=at_limit, transform=ax.get_xaxis_transform(), color="C3",
                                alpha=0.2, lw=0, label="at a limit")
            ax.plot(*_envelope(t, np.asarray(d[f"{plant}.{load}[{j}]"])), "k--", lw=0.8, label="load")
            if f"{motors}.torque_demand[{j}]" in d.dtype.names:
                ax.plot(*_envelope(t, np.asarray(d[f"{motors}.torque_demand[{j}]"])), ":", lw=0.9, label="demand")
            ax.plot(*_envelope(t, np.asarray(d[f"{motors}.{torque}[{j}]"])), lw=0.9, label="motor")
            for side in ("low", "high"):
                column = f"{motors}.torque_limit_{side}[{j}]"
                if column in d.dtype.names and np.any(np.asarray(d[column]) != 0.0):
                    ax.plot(*_envelope(t, np.asarray(d[column])), color="C3", lw=0.7,
                            label="limit" if side == "high" else None)
            ax.set_ylabel(f"{'gimbal' if col == 0 else 'wheel'} {j} [N m]", fontsize=8)
            ax.grid(True, alpha=0.3)
            ax.tick_params(labelsize=7)
    # one legend for every panel, in a row under the title: inside a panel it covered the curves
    # or the limit lines, wherever matplotlib put it
    entries: dict[str, object] = {}
    for ax in axes.flat:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(label, handle)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or "Motor drives", fontsize=11, y=0.995)
    height = fig.get_figheight()  # [in]: the title and the legend's row take the top ~0.5 in (with padding)
    fig.legend(list(entries.values()), list(entries), loc="upper center", ncol=len(entries), fontsize=8,
               frameon=False, bbox_to_anchor=(0.5, 1.0 - 0.2 / height))
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.3 / height))
    return _save(fig, path)


ELECTRICAL_POWER = "WheelMotors.P_elec"
"""The wheel drives' electrical power: drawn in the power figure where it differs from P_W."""


def _electrical_power(d, P_W: np.ndarray, P_ref: np.ndarray) -> np.ndarray | None:
    """The wheel drives' electrical power where recorded and not just the shaft power (DC
    models: copper loss and friction), else None."""
    if ELECTRICAL_POWER not in (d.dtype.names or ()):
        return None
    P_elec = np.asarray(d[ELECTRICAL_POWER])
    scale = max(float(np.max(np.abs(P_ref), initial=0.0)), 1.0)
    return P_elec if float(np.max(np.abs(P_elec - P_W), initial=0.0)) > 1e-3 * scale else None


def power_figure(result: Result, path: Path, title: str = "") -> Path:
    """Fig. 6.5: wheel power against the reference profile, and the difference; with DC wheel
    drives also their electrical power P_elec and its difference to P_ref.

    With a row at every communication point the difference is the tracking error
    P_W(t_k) - P_ref(t_k-lag) (see vscmg.results.metrics); with thinned rows it is the same-time
    difference, labelled as such (it includes the zero-order-hold lag).
    """
    meta = result.meta
    command = result.roles.power_command
    lag = (meta.get("metrics") or {}).get("power_tracking_lag_steps")
    every_point = meta.get("output_interval") == meta.get("step") and len(result.data) <= MAX_POINTS
    d = result.data if every_point else _thin(result.data)
    t = d["time"]
    wheels = result.roles.column("plant", "P_W")
    fig, (top, bottom) = _figure(2, 1, figsize=(9, 6), sharex=True, height_ratios=(3, 1))
    source = "profile" if command.startswith(f"{result.roles.reference}.") else command.split(".", 1)[0]
    top.plot(*_envelope(t, np.asarray(d[command])), "k--", lw=1.2, label=f"P_ref ({source})")
    top.plot(*_envelope(t, np.asarray(d[wheels])), lw=1.0, label="P_W (wheels)")
    P_W, P_ref = np.asarray(d[wheels]), np.asarray(d[command])
    P_elec = _electrical_power(d, P_W, P_ref)
    if P_elec is not None:
        top.plot(*_envelope(t, P_elec), lw=1.0, label="P_elec (wheel drives)")
    top.set_ylabel("power [W]")
    top.grid(True, alpha=0.3)
    top.legend(fontsize=8)
    if every_point and lag and len(t) > lag:
        # P_W(t_k) is the power over the step that ended at t_k, commanded for P_ref(t_k-lag)
        bottom.plot(*_envelope(t[lag:], P_W[lag:] - P_ref[:-lag]), lw=0.8)
        bottom.set_ylabel(f"P_W(t_k) − P_ref(t_k−{lag}) [W]", fontsize=8)
    else:
        bottom.plot(*_envelope(t[1:], P_W[1:] - P_ref[1:]), lw=0.8)
        bottom.set_ylabel("P_W(t) − P_ref(t), same time [W]", fontsize=8)
    if P_elec is not None:  # the drives' draw over the step from t_k, for the command of t_k: same time
        bottom.lines[0].set_label("P_W − P_ref")
        bottom.plot(*_envelope(t, P_elec - P_ref), lw=0.8, color="C1", label="P_elec − P_ref")
        bottom.legend(fontsize=7)
    bottom.set_xlabel("time [s]")
    bottom.grid(True, alpha=0.3)
    fig.suptitle(title or "Power tracking", fontsize=11)
    fig.subplots_adjust(left=0.11, right=0.98, bottom=0.09, top=0.92, hspace=0.12)
    return _save(fig, path)


def run_figures(result: Result, label: str) -> list[tuple[str, Callable[[Path], Path]]]:
    """The figures of one run, as (file name, draw into a path): response.png, and the power, bus,
    estimator and drives figures where the run has what they show."""
    figures = [("response.png", lambda path: response_figure(result, path, f"VSCMG Workbench: {label}"))]
    if has_power_tracking(result):
        figures.append(("power.png", lambda path: power_figure(result, path, f"Power tracking: {label}")))
    if "PowerSystem.SOC" in result.data.dtype.names:
        figures.append(("bus.png", lambda path: bus_figure(result, path, f"Power balance: {label}")))
    if has_estimator(result):
        figures.append(("estimator.png", lambda path: estimator_figure(result, path, f"Attitude estimation: {label}")))
    if has_drives(result):
        figures.append(("drives.png", lambda path: drives_figure(result, path, f"Motor drives: {label}")))
    return figures


def draw_run_figures(result: Result, folder: Path, label: str, stage: Callable[[str], None],
                     parallel: bool = False) -> None:
    """A run's figures (:func:`run_figures`) into ``folder``; ``stage(name)`` before each.

    ``parallel``: every other figure (the first, third, ...) is drawn here and the rest by a
    child forked from this process (matplotlib already imported: the fork costs milliseconds),
    so that on two cores the end of a run waits for about half the drawing.  An error of either
    is raised here."""
    figures = run_figures(result, label)
    if not parallel or len(figures) < 2 or not hasattr(os, "fork"):
        for name, draw in figures:
            stage(f"drawing {name}")
            draw(folder / name)
        return
    first, rest = figures[0::2], figures[1::2]
    reader, writer = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: the other figures, then its error (or None) on the pipe
        os.close(reader)
        error = None
        try:
            for name, draw in rest:
                draw(folder / name)
        except BaseException as exc:  # noqa: BLE001 - reported to the parent
            error = f"{name}: {type(exc).__name__}: {exc}"[:60000]
        finally:
            try:
                send(writer, error)
            finally:
                os._exit(0)
    os.close(writer)
    try:
        for name, draw in first:
            stage(f"drawing {name}")
            draw(folder / name)
    finally:
        try:
            stage("drawing " + ", ".join(name for name, _ in rest))
            error = receive(reader)  # None also when the child died without a word
            died = os.waitpid(pid, 0)[1] != 0
        finally:
            os.close(reader)
    if error is not None:
        raise RuntimeError(error)
    if died:
        raise RuntimeError("the process drawing " + ", ".join(name for name, _ in rest) + " died")
