"""The torque-input system (SPEC §16): TorquePlant and servo drives in the loop, against the
acceleration-input system of the same scenario."""

import numpy as np
import pytest

from vscmg.master import run
from vscmg.results import summarize

STOP = 5.0


@pytest.fixture(scope="module")
def torque_run(system_ssp):
    return run(system_ssp, parameters="tracking-torque", stop=STOP, output_interval=0.1)


@pytest.fixture(scope="module")
def acceleration_run(system_ssp):
    return run(system_ssp, parameters="tracking-controller1", stop=STOP, output_interval=0.1)


def test_servo_drives_on_the_torque_plant_follow_the_acceleration_input_run(torque_run, acceleration_run):
    """The 300 1/s rate servo at 1 kHz: its gimbal rates follow the acceleration-input run (where
    the commanded acceleration is delivered exactly) and its motor torques carry the load that the
    acceleration-input Plant reports as u_g.  Bounds: the servo's rate error is the load's change
    over a step over the loop's stiffness, J_g K (measured 3e-5 rad/s in gamma_dot against rates
    of 4e-3 rad/s, and 2e-2 of the torque scale, in 5 s)."""
    t, a, b = torque_run, acceleration_run, torque_run
    assert len(t["time"]) == len(a["time"]) == round(STOP / 0.1) + 1
    for j in range(1, 5):
        rate_scale = np.max(np.abs(a[f"Plant.gamma_dot[{j}]"]))
        assert np.max(np.abs(b[f"TorquePlant.gamma_dot[{j}]"] - a[f"Plant.gamma_dot[{j}]"])) <= 0.05 * rate_scale + 1e-6
    torque_scale = max(np.max(np.abs(a[f"Plant.u_g[{j}]"])) for j in range(1, 5))
    assert torque_scale > 1.0  # the gyroscopic load, not the gimbal's own inertia (~1e-3 N m here)
    for j in range(1, 5):
        # the torque over the step to t_k+1 against the acceleration-input Plant's u_g published at t_k+1
        ours = b[f"GimbalMotors.u_g_motor[{j}]"][:-1]
        assert np.max(np.abs(ours - a[f"Plant.u_g[{j}]"][1:])) <= 0.05 * torque_scale


def test_torque_plant_conserves_momentum_in_the_loop(torque_run):
    figures = summarize(torque_run)
    assert figures["momentum_drift_rel"] <= 1e-12
    assert figures["u_g_load_peak_Nm"] and len(figures["u_g_load_peak_Nm"]) == 4
    saturation = figures["drive_saturation"]["GimbalMotors"]
    assert saturation["time_saturated_s"] == [0.0] * 4  # ideal drives without limits
    assert figures["warnings"] == []


def test_an_undersized_gimbal_motor_saturates_and_says_so(system_ssp):
    """The default geared DC gimbal motor gives at most 3 A x 0.05 N m/A x 100 x 0.9 = 13.5 N m;
    the tracking manoeuvre's gyroscopic load passes that within 2 s."""
    result = run(system_ssp, parameters="tracking-torque", stop=3.0, output_interval=0.1,
                 set={"GimbalMotors.model": 3})
    figures = summarize(result)
    saturation = figures["drive_saturation"]["GimbalMotors"]
    assert max(saturation["time_saturated_s"]) > 0.0
    assert max(saturation["worst_shortfall_Nm"]) > 0.0
    assert max(saturation["torque_peak_Nm"]) <= 13.5 + 1e-9
    assert any(w.startswith("GimbalMotors: the drive was at its current, voltage or torque limit")
               for w in figures["warnings"])
