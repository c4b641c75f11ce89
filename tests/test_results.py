import json

import numpy as np
import pytest

from vscmg.master import Result
from vscmg.results import attitude_error_deg, load_result, mat_name, summarize, write_result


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
