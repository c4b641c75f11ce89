"""The torque-input system (docs/model.md §16): TorquePlant and servo drives in the loop, against the
acceleration-input system of the same scenario."""

import numpy as np
import pytest

from vscmg.cosim.service import run
from vscmg.results.files import summarize
from vscmg.system.workbench import single_rate

STOP = 5.0


@pytest.fixture(scope="module")
def torque_run(system_ssp):
    return run(system_ssp, parameters="tracking-torque", stop=STOP, output_interval=0.1)


@pytest.fixture(scope="module")
def acceleration_run(system_ssp):
    """The acceleration-input system at the torque-input system's 1 ms step."""
    return run(system_ssp, parameters="tracking-controller1", stop=STOP, step=1e-3, output_interval=0.1)


@pytest.mark.slow
def test_servo_drives_on_the_torque_plant_follow_the_acceleration_input_run(torque_run, acceleration_run):
    """The 300 1/s rate servo at 1 kHz on the integrated commands: the gimbal rates follow the
    acceleration-input run at the same step (where the commanded acceleration is delivered
    exactly) and the motor torques carry the load that the acceleration-input Plant reports as
    u_g.  What is left is the servo's tracking: the load's change over a step over the loop's
    stiffness J_g K, and the nutation a held torque excites (measured over 5 s: 0.6 % of a gimbal
    rate's scale, 0.3 % of the torque scale; bound 2 %)."""
    a, b = acceleration_run, torque_run
    assert len(b["time"]) == len(a["time"]) == round(STOP / 0.1) + 1
    for j in range(1, 5):
        rate_scale = np.max(np.abs(a[f"Plant.gamma_dot[{j}]"]))
        assert np.max(np.abs(b[f"TorquePlant.gamma_dot[{j}]"] - a[f"Plant.gamma_dot[{j}]"])) <= 0.02 * rate_scale
    torque_scale = max(np.max(np.abs(a[f"Plant.u_g[{j}]"])) for j in range(1, 5))
    assert torque_scale > 1.0  # the gyroscopic load, not the gimbal's own inertia (~1e-3 N m here)
    for j in range(1, 5):
        # the torque over the step from t_k against the acceleration-input Plant's u_g over the step to t_k
        assert np.max(np.abs(b[f"GimbalMotors.u_g_motor[{j}]"] - a[f"Plant.u_g[{j}]"])) <= 0.02 * torque_scale


def test_torque_plant_conserves_momentum_in_the_loop(torque_run):
    figures = summarize(torque_run)
    assert figures["momentum_drift_rel"] <= 1e-12
    assert figures["u_g_load_peak_Nm"] and len(figures["u_g_load_peak_Nm"]) == 4
    saturation = figures["drive_saturation"]["GimbalMotors"]
    assert saturation["time_saturated_s"] == [0.0] * 4  # ideal drives without limits
    assert figures["warnings"] == []


def test_an_undersized_gimbal_motor_saturates_and_says_so(system_ssp):
    """The default geared DC gimbal motor gives at most 3 A x 0.05 N m/A x 100 x 0.9 = 13.5 N m;
    the tracking manoeuvre's gyroscopic load passes that at t = 2.2 s (measured)."""
    result = run(system_ssp, parameters="tracking-torque", stop=4.0, output_interval=0.1,
                 set={"GimbalMotors.model": 3})
    figures = summarize(result)
    saturation = figures["drive_saturation"]["GimbalMotors"]
    assert max(saturation["time_saturated_s"]) > 0.0
    assert max(saturation["worst_shortfall_Nm"]) > 0.0
    assert max(saturation["torque_peak_Nm"]) <= 13.5 + 1e-9
    assert any(w.startswith("GimbalMotors: the drive was at its current, voltage or torque limit")
               for w in figures["warnings"])


def test_the_power_loop_holds_the_electrical_draw_on_p_ref_in_the_loop(system_ssp):
    """hardware-realistic's first 0.3 s with every block at the drives' 1 ms (the loop sampled at
    1 kHz): the drives' P_elec within 5 % of P_ref at every step and within 1 W once the loop
    (100 1/s) has converged, the wheels' P_W below P_ref by the losses, and P_cmd = P_ref + the
    correction; without the loop (power_gain = 0) P_elec stays above."""
    def ends(gain):
        result = run(system_ssp, parameters="hardware-realistic", stop=0.3, output_interval=0.1,
                     set={"Controller.power_gain": gain}, rates=single_rate("hardware-realistic"))
        d = result.data
        return summarize(result), d["WheelMotors.P_elec"][-1], d["TorquePlant.P_W"][-1], d["Controller.P_cmd"][-1], \
            d["Reference.P_ref"][-1]

    figures, P_elec, P_W, P_cmd, P_ref = ends(100.0)
    assert figures["wheel_electrical_power_error_rel"] < 0.05
    assert abs(P_elec - P_ref) < 1.0
    assert 10.0 < P_ref - P_W < 100.0  # copper loss, friction, the body's reaction: tens of watts
    assert P_cmd == pytest.approx(P_W, abs=2.0)  # the null motion gives the wheels what it is given
    _, P_elec_open, _, P_cmd_open, _ = ends(0.0)
    assert P_cmd_open == P_ref and P_elec_open - P_ref > 10.0


@pytest.mark.slow
def test_a_hardware_run_writes_the_estimator_and_drive_figures(system_ssp, tmp_path):
    """hardware-realistic from the command line: its own 1 ms step and rates from the SSP, the
    estimator's errors against +-3 sigma and the drives' torques against their loads drawn, nothing
    at a limit."""
    import json
    import subprocess
    import sys

    out = tmp_path / "hw"
    done = subprocess.run([sys.executable, "-m", "vscmg", "run", str(system_ssp), "-p", "hardware-realistic",
                           "--stop", "1", "--out", str(out)], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["step_s"] == pytest.approx(1e-3) and summary["rows"] == 11  # recorded every 0.1 s
    assert summary["metrics_points"] == 1001  # the metrics see every step
    assert summary["warnings"] == []
    assert summary["rates"] == {"Reference": 0.1, "Controller": 0.1, "Disturbance": 0.1, "Sensors": 0.02,
                                "Estimator": 0.02}
    # the 10 Hz power loop holds the drives' electrical draw on P_ref (1 kW) from its first sample:
    # the worst is the first control interval, uncorrected while the slew's losses grow from 41 to
    # 63 W (6.3 %; at 1 kHz the loop's first correction comes after 1 ms: 4.2 %)
    assert summary["wheel_electrical_power_error_rel"] < 0.07
    for name in ("estimator.png", "drives.png", "response.png"):
        assert (out / name).stat().st_size > 10_000, name


def test_the_thesis_step_on_a_torque_set_is_refused_with_the_bound(system_ssp, tmp_path):
    """At 0.1 s the servo loop (300 1/s) would diverge (gamma_dot reached 1e4 rad/s before): the
    drive refuses the first step, naming its bound and the step it was given."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "vscmg", "run", str(system_ssp), "-p", "tracking-torque", "--step",
                           "0.1", "--stop", "1", "--no-plots", "--out", str(tmp_path / "out")], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 1
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vscmg: error: GimbalMotors: fmi2DoStep failed at t = 0 s: a "
                                                   "communication step of 0.1 s is above the servo's stability bound: "
                                                   "rate_gain = 300 1/s needs steps below"), lines
