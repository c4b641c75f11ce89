"""The multi-rate algorithm (vscmg/cosim/algorithms/multirate.py, docs/model.md §19): equal rates
are propagation, call for call; a slower block's outputs are held between its points and its
inputs sampled at them; the wheels' power follows the held command one step later; the rates
come from the set, the command line and studies, and bad ones are refused by name."""

import numpy as np
import pytest

from vscmg.cosim.master import Master
from vscmg.cosim.service import run
from vscmg.errors import ConfigurationError

STOP = 6.0


def _same(a, b):
    assert a.columns == b.columns
    for name in a.columns:
        np.testing.assert_array_equal(a.data[name], b.data[name], err_msg=name)


def test_every_rate_equal_is_propagation_bit_for_bit(system_ssp):
    plain = run(system_ssp, stop=STOP, supervised=False)
    assert plain.meta["mode"] == "propagate"
    _same(run(system_ssp, stop=STOP, mode="multirate", supervised=False), plain)
    every = {name: 0.1 for name in ("Reference", "Controller", "Sensors", "Disturbance")}  # the step itself
    _same(run(system_ssp, stop=STOP, rates=every, supervised=False), plain)


@pytest.fixture(scope="module")
def slow_controller(system_ssp):
    """The default scenario with the Reference, Sensors and Controller at 0.5 s (5 base steps)."""
    rates = {"Reference": 0.5, "Sensors": 0.5, "Controller": 0.5}
    return run(system_ssp, stop=STOP, rates=rates, supervised=False), rates


def test_a_slow_block_is_held_between_its_points_and_samples_its_inputs_at_them(slow_controller):
    result, rates = slow_controller
    assert result.meta["mode"] == "multirate" and result.meta["rates"] == rates
    t = result["time"]
    sample = np.floor(t / 0.5 + 1e-9) * 0.5  # the last point of the 0.5 s blocks at or before t
    at = {round(v, 9): i for i, v in enumerate(t)}
    rows = np.array([at[round(s, 9)] for s in sample])
    # the ideal Sensors echo what they were given: the Plant's state at their own points, held
    for j in (1, 2, 3):
        np.testing.assert_array_equal(result[f"Sensors.omega_m[{j}]"], result[f"Plant.omega[{j}]"][rows])
    for name in ("Controller.Omega_dot_c[1]", "Controller.gamma_dot_d[2]", "Reference.P_ref", "Reference.beta_r[1]"):
        np.testing.assert_array_equal(result[name], result[name][rows])  # constant over each 0.5 s
    for name in ("Controller.Omega_dot_c[1]", "Controller.gamma_dot_d[2]"):
        assert len(np.unique(result[name])) > 1  # and it does change at the points
    # the fast Plant and motors moved at every 0.1 s step meanwhile
    assert np.all(np.diff(result["Plant.gamma[1]"]) != 0.0)


def test_the_wheels_power_is_the_held_command_of_the_step_before(slow_controller):
    """The sampled loop's closed form: at its point t_s the steering law picks wheel accelerations
    with sum I_Ws Omega(t_s) Omega_dot = P_ref(t_s); held with ideal motors, the wheels' power at
    the end of the j-th step after it is P_W = sum I_Ws (Omega(t_s) + j h Omega_dot) Omega_dot =
    P_ref(t_s) + j h sum I_Ws Omega_dot^2 (to the steering law's round-off)."""
    result, _ = slow_controller
    h, m = 0.1, 5
    inertia = np.array([result.meta["parameters"][f"WheelMotors.I_Ws[{i}]"] for i in range(1, 5)])
    Omega_dot = result.vector("WheelMotors", "Omega_dot", range(1, 5))
    P_W, P_ref = result["Plant.P_W"], result["Reference.P_ref"]
    k = np.arange(1, len(P_W))
    sample = (k - 1) // m * m  # the slow blocks' point whose command the step k-1 -> k was taken with
    j = k - sample
    expected = P_ref[sample] + j * h * np.sum(inertia * Omega_dot[k - 1] ** 2, axis=1)
    scale = float(np.max(np.abs(P_ref)))
    assert np.ptp(P_W[1:] - P_ref[:-1]) > 1e-4  # the power does drift inside a hold: the test can fail
    np.testing.assert_allclose(P_W[1:], expected, rtol=0, atol=1e-9 * scale)


def test_rates_are_refused_by_name(system_ssp):
    master = Master(system_ssp)
    try:
        with pytest.raises(ConfigurationError, match=r"rate of Controller \(--rate\): a communication step of 0.15 s "
                                                     "is not a whole multiple of the run's step 0.1 s"):
            master.multiples(0.1, {"Controller": 0.15})
        with pytest.raises(ConfigurationError, match="rate of 'Thruster': the system has no component 'Thruster'"):
            master.multiples(0.1, {"Thruster": 0.5})
        with pytest.raises(ConfigurationError, match="not a whole multiple"):
            master.multiples(0.1, {"Controller": -0.5})
    finally:
        master.close()
    hardware = Master(system_ssp, "hardware-realistic")
    try:  # --step 0.1 on the 1 ms set: it was "the motor is undersized"
        with pytest.raises(ConfigurationError, match=r"rate of Sensors \(parameter set 'hardware-realistic'\): .* "
                                                     r"the set's own step is 0.001 s: leave --step out"):
            hardware.multiples(0.1)
    finally:
        hardware.close()
    with pytest.raises(ConfigurationError, match="mode 'propagate' steps every component at the base step; rates were "
                                                 r"given \(Controller every 5 steps\): use mode 'multirate'"):
        run(system_ssp, stop=1.0, rates={"Controller": 0.5}, mode="propagate", supervised=False)


def test_a_slow_block_whose_step_passes_the_stop_time_takes_a_shorter_last_step(system_ssp):
    result = run(system_ssp, stop=1.2, rates={"Controller": 0.5}, supervised=False)
    assert result.meta["completed"] and result["time"][-1] == pytest.approx(1.2)


def test_the_torque_set_carries_its_rates_and_runs_them(system_ssp):
    result = run(system_ssp, parameters="tracking-torque", stop=0.3, output_interval=0.001, supervised=False)
    assert result.meta["mode"] == "multirate"
    assert result.meta["rates"] == {"Reference": 0.1, "Controller": 0.1, "Sensors": 0.1, "Disturbance": 0.1}
    steps = np.diff(result["Controller.gamma_dot_d[1]"]) != 0.0
    t = result["time"][1:]
    assert np.all(np.abs(t[steps] / 0.1 - np.round(t[steps] / 0.1)) < 1e-6)  # changes only at 10 Hz points
    assert np.count_nonzero(np.diff(result["TorquePlant.gamma_dot[1]"])) > 250  # the plant at 1 kHz
