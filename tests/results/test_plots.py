"""The run figures (vscmg.results.plots): what they draw and what drawing them costs."""

import matplotlib.mathtext
import numpy as np
import pytest

from vscmg.results import plots
from vscmg.results.recording import Result


def _regulation_like(n=2001, step=0.5):
    """A slew whose error angle falls from 120 deg over six decades, with 4 units."""
    t = step * np.arange(n)
    angle = np.radians(120.0) * np.exp(-t / 70.0)  # error rotation about b3
    cols = {"time": t, "Plant.beta[0]": np.cos(angle / 2), "Plant.beta[1]": 0 * t, "Plant.beta[2]": 0 * t,
            "Plant.beta[3]": np.sin(angle / 2), "Reference.beta_r[0]": 1 + 0 * t, "Reference.beta_r[1]": 0 * t,
            "Reference.beta_r[2]": 0 * t, "Reference.beta_r[3]": 0 * t, "Plant.H_N[1]": 1 + 0 * t,
            "Plant.H_N[2]": 0 * t, "Plant.H_N[3]": 0 * t}
    for j in range(1, 5):
        cols.update({f"Plant.gamma[{j}]": 0.1 * j * np.sin(t / 50), f"Plant.gamma_dot[{j}]": 0.002 * j * np.cos(t / 50),
                     f"Plant.Omega[{j}]": 5000.0 + j + 0 * t, f"Plant.omega[{min(j, 3)}]": -angle / 70.0})
    data = np.rec.fromarrays(list(cols.values()), names=list(cols)).view(np.ndarray)
    return Result(data, {"step": step, "output_interval": step})


def test_decade_labels_are_plain_text_powers_of_ten():
    assert plots._power_of_ten(1e-3) == "10⁻³"
    assert plots._power_of_ten(100.0) == "10²"
    assert plots._power_of_ten(1.0) == "10⁰"
    assert plots._power_of_ten(9.999999e-6) == "10⁻⁵"  # a decade a rounding below its value


def test_the_response_figure_is_drawn_without_mathtext(tmp_path, monkeypatch):
    """matplotlib's default log labels are mathtext, whose first use per process builds its parser;
    the run figures label their log axis in plain text instead."""
    def refuse(*args, **kwargs):
        raise AssertionError("mathtext used")

    monkeypatch.setattr(matplotlib.mathtext.MathTextParser, "parse", refuse)
    path = plots.response_figure(_regulation_like(), tmp_path / "response.png", "test")
    assert path.stat().st_size > 10_000 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("low, high", [(1e-5, 200.0), (0.3, 0.9)])
def test_a_log_axis_has_labels_whatever_decades_it_spans(low, high):
    """Six decades: a label per decade; less than one decade (no power of ten inside): the minor
    ticks at 2 and 5 carry the labels."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    try:
        ax.semilogy([0, 1], [low, high])
        plots._log_axis(ax.yaxis)
        fig.canvas.draw()
        inside = lambda tick: low <= tick.get_loc() <= high  # noqa: E731
        labels = [t.label1.get_text() for t in ax.yaxis.get_major_ticks() + ax.yaxis.get_minor_ticks()
                  if inside(t) and t.label1.get_visible() and t.label1.get_text()]
    finally:
        plt.close(fig)
    assert len(labels) >= 2, labels
    assert not any("$" in label for label in labels)
    if high / low > 100:
        assert {"10⁻⁴", "10⁻²", "10⁰", "10²"} <= set(labels)


def _power_run(loss: float):
    """A 1 kW charge whose wheel drives draw ``loss`` W more than the wheels take (0: ideal motors,
    P_elec is the shaft power)."""
    t = 0.1 * np.arange(201)
    P_ref = np.where(t < 10.0, 1000.0, -700.0)
    cols = {"time": t, "Reference.P_ref": P_ref, "Plant.P_W": P_ref - loss, "WheelMotors.P_elec": P_ref + 0.0 * t,
            "Plant.H_N[1]": 1 + 0 * t}
    if loss == 0.0:
        cols["WheelMotors.P_elec"] = cols["Plant.P_W"]
    data = np.rec.fromarrays(list(cols.values()), names=list(cols)).view(np.ndarray)
    return Result(data, {"step": 0.1, "output_interval": 0.1})


@pytest.mark.parametrize("loss, drawn", [(40.0, True), (0.0, False)])
def test_the_power_figure_shows_the_drives_electrical_power_where_it_is_not_the_shaft_power(
        tmp_path, monkeypatch, loss, drawn):
    figures = []
    monkeypatch.setattr(plots, "_save", lambda fig, path: figures.append(fig) or path)
    plots.power_figure(_power_run(loss), tmp_path / "power.png")
    top, bottom = figures[0].axes
    labels = [line.get_label() for line in top.lines]
    assert ("P_elec (wheel drives)" in labels) == drawn
    if drawn:  # the drives track P_ref here, the wheels 40 W below it
        difference = {line.get_label(): line.get_ydata() for line in bottom.lines}
        assert np.max(np.abs(difference["P_elec − P_ref"])) == 0.0
        assert np.allclose(difference["P_W − P_ref"], -40.0)


def _run_with_power():
    """The slew of _regulation_like with a 1 kW charge: response.png and power.png."""
    base = _regulation_like(n=401)
    t = base.data["time"]
    extra = {"Reference.P_ref": 1000.0 + 0 * t, "Plant.P_W": 990.0 + 0 * t}
    cols = {name: base.data[name] for name in base.data.dtype.names} | extra
    data = np.rec.fromarrays(list(cols.values()), names=list(cols)).view(np.ndarray)
    return Result(data, base.meta)


@pytest.mark.slow
def test_figures_drawn_in_two_processes_are_those_drawn_in_one(tmp_path):
    import matplotlib.image

    result = _run_with_power()
    names = [name for name, _ in plots.run_figures(result, "test")]
    assert names == ["response.png", "power.png"]
    for folder, parallel in (("one", False), ("two", True)):
        (tmp_path / folder).mkdir()
        plots.draw_run_figures(result, tmp_path / folder, "test", lambda stage: None, parallel=parallel)
    for name in names:
        one, two = (matplotlib.image.imread(tmp_path / folder / name) for folder in ("one", "two"))
        np.testing.assert_array_equal(one, two)


def test_an_error_of_the_forked_figure_is_raised_with_its_name(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise ValueError("no room for the legend")

    monkeypatch.setattr(plots, "power_figure", broken)  # drawn by the child, which inherits it
    with pytest.raises(RuntimeError, match="power.png: ValueError: no room for the legend"):
        plots.draw_run_figures(_run_with_power(), tmp_path, "test", lambda stage: None, parallel=True)
    assert (tmp_path / "response.png").is_file()  # the other figure is drawn all the same


def test_a_figure_process_that_dies_is_an_error(tmp_path, monkeypatch):
    import os
    import signal

    monkeypatch.setattr(plots, "power_figure", lambda *args: os.kill(os.getpid(), signal.SIGKILL))
    with pytest.raises(RuntimeError, match="drawing power.png died"):
        plots.draw_run_figures(_run_with_power(), tmp_path, "test", lambda stage: None, parallel=True)


def _drives_run(n: int = 3) -> Result:
    """Torque-input drives at rest-to-slew: each unit's load, demand, motor torque and limits."""
    t = 0.01 * np.arange(301)
    cols = {"time": t, "TorquePlant.H_N[1]": 1 + 0 * t}
    for j in range(1, n + 1):
        cols[f"TorquePlant.gamma[{j}]"] = 0 * t
        for motors, torque, load, limit in (("GimbalMotors", "u_g_motor", "u_g_load", 200.0),
                                            ("WheelMotors", "u_s_motor", "u_s_load", 0.6)):
            demand = limit * np.sin(t + j)
            cols[f"TorquePlant.{load}[{j}]"] = 0.5 * demand
            cols[f"{motors}.torque_demand[{j}]"] = demand
            cols[f"{motors}.{torque}[{j}]"] = np.clip(demand, -0.9 * limit, 0.9 * limit)
            cols[f"{motors}.saturated[{j}]"] = (np.abs(demand) > 0.9 * limit).astype(float)
            cols[f"{motors}.torque_limit_low[{j}]"] = -limit + 0 * t
            cols[f"{motors}.torque_limit_high[{j}]"] = limit + 0 * t
    data = np.rec.fromarrays(list(cols.values()), names=list(cols)).view(np.ndarray)
    return Result(data, {"step": 0.01, "output_interval": 0.01})


def test_the_drives_legend_is_one_row_above_every_panel(tmp_path, monkeypatch):
    """drives.png: one legend for all panels, under the title and over none of them (inside the
    first panel it covered its curves or its limit line)."""
    figures = []
    monkeypatch.setattr(plots, "_save", lambda fig, path: figures.append(fig) or path)
    plots.drives_figure(_drives_run(), tmp_path / "drives.png", "drives")
    fig = figures[0]
    assert all(ax.get_legend() is None for ax in fig.axes)
    [legend] = fig.legends
    assert [text.get_text() for text in legend.get_texts()] == ["at a limit", "load", "demand", "motor", "limit"]
    renderer = fig.canvas.get_renderer()
    box = legend.get_window_extent(renderer)
    title = fig._suptitle.get_window_extent(renderer)
    for ax in fig.axes:
        assert box.y0 > ax.get_tightbbox(renderer).y1, "the legend overlaps a panel"
    assert box.y1 <= title.y0 + 1.0, "the legend overlaps the title"


def test_a_figure_is_written_in_the_format_its_suffix_names(tmp_path):
    """x.pdf held PNG bytes."""
    result = _regulation_like(n=201)
    assert plots.response_figure(result, tmp_path / "r.pdf").read_bytes()[:5] == b"%PDF-"
    svg = plots.response_figure(result, tmp_path / "r.svg").read_text(encoding="utf-8")
    assert "<svg" in svg[:2000]
    assert plots.response_figure(result, tmp_path / "r.PNG").read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(ValueError, match=r"'.*r\.jpg': a figure is written as \.png, \.pdf, \.svg; got '\.jpg'"):
        plots.response_figure(result, tmp_path / "r.jpg")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.PNG", "r.pdf", "r.svg"]  # nothing half-written left
