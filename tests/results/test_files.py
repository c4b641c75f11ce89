import json

import numpy as np
import pytest

from vscmg.results.files import attitude_error_deg, load_result, mat_name, summarize, write_result
from vscmg.results.recording import Result


def _synthetic(n=101, step=0.1):
    t = step * np.arange(n)
    angle = np.radians(10.0) * np.exp(-t / 2.0)  # error rotation about b3
    cols = {"time": t, "Plant.beta[0]": np.cos(angle / 2), "Plant.beta[1]": 0 * t, "Plant.beta[2]": 0 * t,
            "Plant.beta[3]": np.sin(angle / 2), "Reference.beta_r[0]": 1 + 0 * t, "Reference.beta_r[1]": 0 * t,
            "Reference.beta_r[2]": 0 * t, "Reference.beta_r[3]": 0 * t, "Plant.gamma[1]": 0 * t,
            "Plant.gamma_dot[1]": np.sin(t), "Plant.P_W": 5 + 0 * t, "Reference.P_ref": 5 + 0 * t,
            "Plant.T_W": 100 + 5 * t, "Plant.H_N[1]": 1 + 0 * t, "Plant.H_N[2]": 0 * t, "Plant.H_N[3]": 0 * t}
    data = np.rec.fromarrays(list(cols.values()), names=list(cols)).view(np.ndarray)
    return Result(data, {"step": step, "output_interval": step, "mode": "propagate", "completed": True,
                         "wall_time_s": 2.0, "fmu_time_s": {"Plant": 1.0}, "master_time_s": 1.0})


def test_summary_figures():
    s = summarize(_synthetic())
    assert s["attitude_error_max_deg"] == pytest.approx(10.0)
    # 10 exp(-t/2) < 0.1 deg for t > 2 ln(100) = 9.21 s; first sample after that is 9.3 s
    assert s["settling_time_s"] == pytest.approx(9.3)
    assert s["peak_gimbal_rate_rad_s"] == pytest.approx(1.0, abs=1e-3)
    assert s["power_tracking_error_max_W"] == 0.0 and s["energy_error_J"] == pytest.approx(0.0, abs=1e-9)
    assert s["momentum_drift_rel"] == 0.0
    assert s["real_time_factor"] == pytest.approx(5.0)
    assert s["time_share"] == {"Plant": 0.5, "master": 0.5}


def test_time_shares_estimated_above_the_wall_time_are_scaled_to_it():
    """The FMUs' times come from every 8th point; on a busy machine their estimate can exceed the
    wall time: the shares then fill it and the master's is 0, never negative."""
    result = _synthetic()
    result.meta.update({"fmu_time_s": {"Plant": 1.5, "Sensors": 1.0}, "master_time_s": -0.5})
    shares = summarize(result)["time_share"]
    assert shares["master"] == 0.0 and shares["Plant"] == pytest.approx(0.6) and shares["Sensors"] == pytest.approx(0.4)


def test_attitude_error_is_the_rotation_angle():
    err = attitude_error_deg(_synthetic().data)
    assert err[0] == pytest.approx(10.0) and np.all(np.diff(err) < 0)


def test_mat_names_are_valid_identifiers():
    assert mat_name("Plant.beta[0]") == "Plant_beta_0"
    assert mat_name("Controller.K[1,2]") == "Controller_K_1_2"
    assert mat_name("time") == "time"


def test_round_trip(tmp_path):
    res = _synthetic()
    write_result(res, tmp_path / "run")
    back = load_result(tmp_path / "run")
    np.testing.assert_array_equal(back.data, res.data)
    assert back.meta["step"] == 0.1
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["rows"] == 101
    assert not list((tmp_path / "run").glob("*.part"))
    with pytest.raises(FileNotFoundError, match="no results"):
        load_result(tmp_path / "nothing")


def test_summary_is_strict_json_when_a_ratio_is_undefined(tmp_path):
    res = _synthetic()
    for i in (1, 2, 3):
        res.data[f"Plant.H_N[{i}]"] = 0.0
    s = summarize(res)
    assert s["momentum_drift_rel"] is None and "undefined" in s["momentum_drift_rel_reason"]
    write_result(res, tmp_path / "run", s)

    def refuse(constant):
        raise AssertionError(f"summary.json holds {constant}")

    json.loads((tmp_path / "run" / "summary.json").read_text(), parse_constant=refuse)


def test_result_files_get_the_permissions_of_any_new_file(tmp_path):
    import os
    import stat

    write_result(_synthetic(), tmp_path / "run")
    mask = os.umask(0)
    os.umask(mask)
    for name in ("results.csv", "results.mat", "results.npz", "summary.json"):
        assert stat.S_IMODE((tmp_path / "run" / name).stat().st_mode) == 0o666 & ~mask, name


def test_spooled_rows_come_back_identical_and_the_spool_is_removed(tmp_path):
    from vscmg.results.recording import MemoryRecorder, SpoolRecorder

    rows = np.random.default_rng(1).normal(size=(5000, 3))
    columns = ["time", "a", "b"]
    spool = SpoolRecorder(tmp_path / ".spool")
    memory = MemoryRecorder()
    for rec in (spool, memory):
        rec.open(columns, 5000)
        for first in range(0, 5000, 1024):
            rec.append(rows[first:first + 1024])
    a, b = spool.close(), memory.close()
    for c in columns:
        np.testing.assert_array_equal(a[c], b[c])
    spool.discard()
    assert not (tmp_path / ".spool").exists()


def test_recorders_refuse_tables_they_cannot_hold(tmp_path, monkeypatch):
    import shutil

    from vscmg.results.recording import MemoryRecorder, SpoolRecorder

    with pytest.raises(MemoryError, match="record less often"):
        MemoryRecorder().open(["time", "x"], 10**12)
    usage = shutil.disk_usage(tmp_path)
    monkeypatch.setattr(shutil, "disk_usage", lambda _p: usage._replace(free=1000))
    with pytest.raises(OSError, match="would spool 15.6 KiB of results to .*, which has 1000 B free"):
        SpoolRecorder(tmp_path / ".spool").open(["time", "x"], 1000)


def test_metrics_use_every_point_whatever_is_recorded(system_ssp):
    from vscmg.cosim.service import run

    full = summarize(run(system_ssp, stop=60.0))
    thin = run(system_ssp, stop=60.0, output_interval=5.0)
    assert len(thin.data) == 13
    s = summarize(thin)
    assert s["metrics_from"] == "every communication point" and s["metrics_points"] == 601
    for key in ("min_singularity_measure_Nms", "power_tracking_error_max_W", "peak_gimbal_rate_rad_s",
                "energy_error_J", "momentum_drift_rel", "attitude_error_final_deg"):
        assert s[key] == pytest.approx(full[key], rel=1e-12, abs=1e-300), key  # the same points, the same figures
    jacobi = summarize(run(system_ssp, stop=60.0, mode="jacobi", output_interval=1.0))
    # Jacobi adds one step per feedthrough block (Controller, WheelMotors) between P_ref and the Plant
    assert jacobi["power_tracking_lag_steps"] == 3 and jacobi["power_tracking_error_max_W"] < 1.0


def test_the_final_point_is_always_recorded(system_ssp):
    from vscmg.cosim.service import run

    res = run(system_ssp, stop=1.0, output_interval=5.0)
    np.testing.assert_allclose(res["time"], [0.0, 1.0], atol=1e-12)
    res = run(system_ssp, stop=1.2, output_interval=0.5)
    np.testing.assert_allclose(res["time"], [0.0, 0.5, 1.0, 1.2], atol=1e-12)


def test_meta_records_what_was_run(system_ssp, fmus):
    from pathlib import Path

    from vscmg.cosim.service import run

    res = run(system_ssp, stop=1.0, set={"Controller.k": "50"}, replace={"Sensors": fmus["Sensors"]})
    meta = res.meta
    assert meta["overrides"] == {"Controller.k": "50"} and meta["units"] == 4
    assert meta["replacements"] == {"Sensors": str(Path(fmus["Sensors"]).resolve())}
    for name, where in meta["components"].items():
        archive = where.split("!/", 1)[0]
        assert Path(archive).is_file(), (name, where)


def test_a_singular_configuration_is_warned_about(system_ssp):
    """All gimbal axes parallel and all spin axes parallel: C1 has rank 2 at every point."""
    from vscmg.cosim.service import run

    parallel = {}
    for comp in ("Plant", "Controller"):
        for j in range(1, 5):
            parallel.update({f"{comp}.g_g[{j},{k}]": v for k, v in zip((1, 2, 3), (0.0, 0.0, 1.0), strict=True)})
            parallel.update({f"{comp}.g_s0[{j},{k}]": v for k, v in zip((1, 2, 3), (1.0, 0.0, 0.0), strict=True)})
    s = summarize(run(system_ssp, stop=5.0, set=parallel))
    assert any("damped (singularity-robust) inverse at 51 of 51 points" in w for w in s["warnings"]), s["warnings"]
    assert any("singularity measure was below" in w for w in s["warnings"])
    rest = summarize(run(system_ssp, stop=1.0, set={"Plant.Omega_init[3]": 0.0}))
    assert any(w.startswith("wheel 3 was at rest") for w in rest["warnings"]), rest["warnings"]
    baseline = summarize(run(system_ssp, stop=5.0))
    assert baseline["warnings"] == []


def test_the_error_rotation_is_the_same_for_both_laws_and_either_quaternion_sign(regulation_runs):
    from vscmg.results.files import error_rotation_deg

    one, two = (error_rotation_deg(regulation_runs[law].data) for law in (1, 2))
    np.testing.assert_allclose(one, two, atol=1e-9)  # laws I and II move the spacecraft alike in regulation
    np.testing.assert_allclose(np.linalg.norm(one, axis=1), attitude_error_deg(regulation_runs[1].data), atol=1e-9)
    flipped = regulation_runs[1].data.copy()
    for i in range(4):
        flipped[f"Plant.beta[{i}]"] *= -1.0  # the same attitude
    np.testing.assert_allclose(error_rotation_deg(flipped), one, atol=1e-9)
    # a known rotation: B = R turned 30 deg about b3
    data = np.zeros(1, dtype=[(c, float) for c in [f"Plant.beta[{i}]" for i in range(4)]
                              + [f"Reference.beta_r[{i}]" for i in range(4)]])
    half = np.radians(15.0)
    data["Plant.beta[0]"], data["Plant.beta[3]"], data["Reference.beta_r[0]"] = np.cos(half), np.sin(half), 1.0
    np.testing.assert_allclose(np.abs(error_rotation_deg(data)[0]), [0.0, 0.0, 30.0], atol=1e-12)


def test_every_summary_metric_a_study_may_name_is_in_a_run_summary(regulation_runs):
    from vscmg.results.files import RUN_METRICS

    summary = summarize(regulation_runs[1])
    assert set(RUN_METRICS) <= set(summary), set(RUN_METRICS) - set(summary)
    assert all(isinstance(summary[m], (int, float, bool, type(None))) for m in RUN_METRICS)
