"""Motor models (docs/model.md §9) against closed-form results."""

import math

import numpy as np
import pytest

from vscmg.core.actuators import GIMBAL_MOTORS, WHEEL_MOTORS, DcMotor, GainMotor, GearedDcMotor, IdealMotor, MotorLimits
from vscmg.core.errors import ParameterError

NO_FRICTION = {"friction_coulomb": 0.0, "friction_viscous": 0.0}


def test_registries_list_the_models_in_the_documented_order():
    assert WHEEL_MOTORS.names() == ("ideal", "gain", "dc_motor")
    assert GIMBAL_MOTORS.names() == ("ideal", "gain", "geared_dc_motor")
    with pytest.raises(ParameterError, match="'model'.*unknown wheel motor model 'stepper'"):
        WHEEL_MOTORS.create("stepper", np.ones(2))


def test_ideal_and_gain_motors():
    cmd, inertia, speed = np.array([1.0, -2.0, 0.5]), np.array([0.7, 0.7, 0.6]), np.array([3.0, 1.0, -2.0])
    out = IdealMotor(inertia).deliver(cmd, speed, 0.1)
    np.testing.assert_array_equal(out.accel, cmd)
    np.testing.assert_allclose(out.torque, inertia * cmd)
    assert out.power == pytest.approx(float(inertia * cmd @ speed))  # lossless: shaft power
    np.testing.assert_allclose(GainMotor(inertia, params={"gain": 0.9}).deliver(cmd, speed, 0.1).accel, 0.9 * cmd)


def test_torque_limit_scales_the_acceleration():
    out = IdealMotor(np.full(3, 0.5), MotorLimits(torque_max=0.25)).deliver(np.array([1.0, -0.2, -3.0]), np.zeros(3),
                                                                            0.1)
    np.testing.assert_allclose(out.torque, [0.25, -0.1, -0.25])


def test_speed_limits_hold_over_the_whole_step():
    m = IdealMotor(np.ones(4), MotorLimits(speed_min=-1.0, speed_max=1.0))
    speed = np.array([0.99, 0.5, -1.2, 1.5])
    out = m.deliver(np.array([1.0, 1.0, -1.0, -1.0]), speed, 0.1)
    np.testing.assert_allclose(out.accel, [0.1, 1.0, 0.0, -1.0])  # cut to reach the limit at the step's end
    end = speed + out.accel * 0.1
    assert np.all(end[:2] <= 1.0 + 1e-15)


def test_bad_motor_parameters_name_the_parameter():
    with pytest.raises(ParameterError, match="'torque_max'"):
        MotorLimits(torque_max=-1.0)
    with pytest.raises(ParameterError, match="'R'"):
        DcMotor(np.ones(2), params={"R": 0.0})
    with pytest.raises(ParameterError, match="'gear_efficiency'"):
        GearedDcMotor(np.ones(2), params={"gear_efficiency": 1.5})


def test_armature_step_response_is_exact_at_any_step():
    """i(t) = (V/R)(1 - exp(-t R/L)) at zero speed, whatever the step."""
    params = {**NO_FRICTION, "R": 0.5, "L": 5e-4, "k_t": 0.1, "k_e": 0.1, "V_max": 1e6, "i_max": 1e6}
    inertia = np.array([0.7])
    command = np.array([2.0])  # i_c = 0.7 * 2 / 0.1 = 14 A, V = R i_c = 7 V
    fine, coarse = DcMotor(inertia, params=params), DcMotor(inertia, params=params)
    for k in range(1, 31):
        fine.advance(command, np.zeros(1), 1e-4)
        t = k * 1e-4
        assert fine.current[0] == pytest.approx(14.0 * (1.0 - math.exp(-t * 0.5 / 5e-4)), rel=1e-12)
    coarse.advance(command, np.zeros(1), 3e-3)
    assert coarse.current[0] == pytest.approx(fine.current[0], rel=1e-12)
    # the delivered acceleration is the mean over the step: (1/h) integral of k_t i / I
    fresh = DcMotor(inertia, params=params)
    h = 2e-3
    tau_e = 5e-4 / 0.5
    mean = 14.0 * (1.0 - tau_e / h * (1.0 - math.exp(-h / tau_e)))
    assert fresh.deliver(command, np.zeros(1), h).accel[0] == pytest.approx(0.1 * mean / 0.7, rel=1e-12)


@pytest.mark.parametrize("speed", [0.0, 250.0, 500.0, 750.0, 1000.0])
def test_torque_speed_line_at_full_voltage(speed):
    """Stall torque k_t V/R at rest, zero torque at the no-load speed V/k_e, a line between."""
    k, R, V = 0.05, 0.2, 50.0
    params = {**NO_FRICTION, "k_t": k, "k_e": k, "R": R, "L": 2e-4, "V_max": V, "i_max": 1e6}
    m = DcMotor(np.array([0.7]), params=params)
    command, w = np.array([1e6]), np.array([speed])  # saturates the voltage
    for _ in range(20):  # 20 ms = 20 L/R: the armature has settled
        m.advance(command, w, 1e-3)
    torque = m.deliver(command, w, 1e-3).torque[0]
    assert torque == pytest.approx(k * (V - k * speed) / R, rel=1e-6, abs=1e-9)


def test_geared_motor_reflects_its_rotor_inertia():
    """At stall with full voltage: gamma_ddot = N eta k_t V/R / (J_g + N^2 J_m)."""
    N, eta, k, R, V, J_m, J_g = 50.0, 0.8, 0.04, 2.0, 24.0, 2e-5, 0.3
    params = {**NO_FRICTION, "gear_ratio": N, "gear_efficiency": eta, "k_t": k, "k_e": k, "R": R, "L": 2e-3,
              "V_max": V, "i_max": 1e6, "J_m": J_m}
    m = GearedDcMotor(np.array([J_g]), params=params)
    for _ in range(50):
        m.advance(np.array([1e6]), np.zeros(1), 1e-3)
    accel = m.deliver(np.array([1e6]), np.zeros(1), 1e-3).accel[0]
    assert accel == pytest.approx(N * eta * k * V / R / (J_g + N**2 * J_m), rel=1e-9)


def test_dc_motor_follows_a_command_and_draws_electrical_power():
    m = DcMotor(np.array([0.7]), params=NO_FRICTION)
    speed = np.array([6000.0])
    for _ in range(10):
        out = m.deliver(np.array([0.1]), speed, 0.1)
        m.advance(np.array([0.1]), speed, 0.1)
    assert out.accel[0] == pytest.approx(0.1, rel=1e-9)
    # P_elec = V i = (R i + k_e w) i = shaft power + copper loss
    shaft = out.torque[0] * speed[0]
    assert out.power == pytest.approx(shaft + 0.1 * out.current[0] ** 2, rel=1e-9)


def test_friction_opposes_motion():
    m = DcMotor(np.array([0.7, 0.7]), params={"friction_coulomb": 1e-3, "friction_viscous": 1e-7, "i_max": 1e6})
    speed = np.array([5000.0, -5000.0])
    for _ in range(5):
        m.advance(np.zeros(2), speed, 0.1)
    accel = m.deliver(np.zeros(2), speed, 0.1).accel
    np.testing.assert_allclose(accel, -np.sign(speed) * (1e-3 + 1e-7 * 5000.0) / 0.7, rtol=1e-9)


@pytest.mark.parametrize("model", ["ideal", "gain", "dc_motor"])
@pytest.mark.parametrize("limits", [None, MotorLimits(torque_max=0.05, speed_min=-1.0, speed_max=2.0)])
def test_deliver_into_writes_what_deliver_returns(model, limits):
    from vscmg.core.actuators import WHEEL_MOTORS

    rng = np.random.default_rng(3)
    inertia = rng.uniform(0.1, 1.0, 4)
    motor = WHEEL_MOTORS.create(model, inertia, limits, {"gain": 0.9})
    for _ in range(5):
        command, speed = rng.normal(size=4), rng.normal(size=4)
        o = motor.deliver(command, speed, 0.1)
        out = np.full(4 * 4 + 1, np.nan)
        motor.deliver_into(command, speed, 0.1, out)
        np.testing.assert_array_equal(out, np.concatenate([o.accel, o.torque, o.current, o.voltage, [o.power]]))


def test_a_running_armature_starts_at_the_steady_current_of_its_first_request():
    """armature_start = 1: from the first step the motor gives what one that has long carried the
    request gives (no armature rise), in the acceleration and the torque drive; 0: from rest."""
    params = {**NO_FRICTION, "R": 0.5, "L": 5e-4, "k_t": 0.1, "k_e": 0.1, "V_max": 1e6, "i_max": 1e6}
    inertia, speed, h = np.array([0.7, 0.7]), np.array([100.0, -50.0]), 1e-3
    command = np.array([2.0, -1.0])
    settled = DcMotor(inertia, params=params)
    for _ in range(40):  # 40 L/R
        settled.advance(command, speed, h)
    running = DcMotor(inertia, params={**params, "armature_start": 1.0})
    at_rest = DcMotor(inertia, params=params)
    assert running.deliver(command, speed, h).accel == pytest.approx(settled.deliver(command, speed, h).accel,
                                                                      rel=1e-12)
    assert abs(at_rest.deliver(command, speed, h).accel[0]) < 0.7 * abs(command[0])
    running.advance(command, speed, h)
    assert running.current == pytest.approx(settled.current, rel=1e-12)
    # in the torque drive, and only until the first step: a new request then rises from the current
    demand = np.array([1.4, -0.7])
    torque_drive = DcMotor(inertia, params={**params, "armature_start": 1.0})
    first = torque_drive.deliver_torque(demand, speed, h, np.zeros(2))
    assert first.torque == pytest.approx(demand, rel=1e-12)
    torque_drive.advance_torque(demand, speed, h, np.zeros(2))
    second = torque_drive.deliver_torque(2.0 * demand, speed, h, np.zeros(2))
    assert np.all(np.abs(second.torque) < np.abs(2.0 * demand) * 0.99)


def test_armature_start_is_zero_or_one():
    with pytest.raises(ParameterError, match="armature_start"):
        DcMotor(np.ones(2), params={"armature_start": 0.5})
