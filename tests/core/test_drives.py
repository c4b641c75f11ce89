"""Servo drives (core/drives.py) against the closed-loop behaviour they must have, on an axis
integrated independently: J w' = tau - L with the torque held over each step."""

import numpy as np
import pytest

from vscmg.core.actuators import DcMotor, GearedDcMotor, IdealMotor, MotorLimits
from vscmg.core.drives import Servo, ServoGains
from vscmg.core.errors import ParameterError


def _axis_run(servo, inertia, load, command, rate_reference, w0, h, steps):
    """Rates at each step of an axis J w' = tau - load driven by ``servo`` (exact: the torque is held)."""
    w = np.array(w0, float)
    rates = [w.copy()]
    for _ in range(steps):
        s = servo.step(command, w, load, h, rate_reference)
        servo.advance(command, w, load, h, rate_reference)
        w = w + h * (s.motor.torque - load) / inertia
        rates.append(w.copy())
    return np.array(rates)


@pytest.mark.parametrize("Kh", [0.3, 1.0, 1.7])
def test_rate_servo_error_follows_its_closed_loop_transfer_function(Kh):
    """e(k+1) = (1 - K h) e(k): the z-domain closed loop of the rate servo with the load fed forward."""
    h, J = 0.1, np.array([0.3, 0.3])
    servo = Servo(IdealMotor(J), ServoGains(rate_gain=Kh / h))
    load = np.array([120.0, -40.0])  # gyroscopic loads the feed-forward must cancel
    desired = np.array([0.2, -0.1])
    rates = _axis_run(servo, J, load, np.zeros(2), desired, [0.0, 0.05], h, 12)
    error = desired - rates
    expected = error[0] * (1.0 - Kh) ** np.arange(13)[:, None]
    np.testing.assert_allclose(error, expected, rtol=0, atol=1e-12)


def test_computed_torque_delivers_the_command_and_the_integrated_reference_removes_drift():
    h, J = 0.1, np.array([0.7])
    servo = Servo(IdealMotor(J), ServoGains(rate_gain=0.0))
    rates = _axis_run(servo, J, np.array([0.02]), np.array([0.5]), None, [600.0], h, 10)
    np.testing.assert_allclose(np.diff(rates[:, 0]) / h, 0.5, rtol=1e-12)
    # a motor that delivers 90 % of its torque: the speed loop on the integrated reference pulls it back
    with_loop = Servo(IdealMotor(J), ServoGains(rate_gain=2.0))
    weak = _gain_motor(J, 0.9)
    weak_loop = Servo(weak, ServoGains(rate_gain=2.0))
    plain = Servo(_gain_motor(J, 0.9), ServoGains(rate_gain=0.0))
    ideal_end = 600.0 + 0.5 * 4.0
    ends = [_axis_run(drive, J, np.zeros(1), np.array([0.5]), None, [600.0], h, 40)[-1, 0]
            for drive in (with_loop, weak_loop, plain)]
    assert ends[0] == pytest.approx(ideal_end, abs=1e-9)
    assert ends[2] == pytest.approx(ideal_end - 0.1 * 2.0, abs=1e-9)  # open loop: 10 % of the speed change lost
    # P loop on a ramp reference: the error settles at (1 - g) a_c / (g K) (transient 0.82^40 ~ 4e-4 of it)
    assert ends[1] == pytest.approx(ideal_end - 0.1 * 0.5 / (0.9 * 2.0), abs=1e-4)


def _gain_motor(J, g):
    from vscmg.core.actuators import GainMotor

    return GainMotor(J, params={"gain": g})


def test_a_torque_limit_below_the_load_saturates_and_reports_the_shortfall():
    J = np.array([0.3, 0.3])
    servo = Servo(IdealMotor(J, MotorLimits(torque_max=13.5)), ServoGains(rate_gain=3.0))
    s = servo.step(np.array([0.1, 0.0]), np.zeros(2), np.array([100.0, 1.0]), 0.1, np.zeros(2))
    assert s.motor.saturated.tolist() == [1.0, 0.0]
    assert s.motor.torque[0] == pytest.approx(13.5)
    assert s.motor.shortfall[0] == pytest.approx(100.0 + 0.3 * 0.1 - 13.5)
    assert s.motor.shortfall[1] == 0.0 and s.motor.torque[1] == pytest.approx(1.0)


def test_geared_dc_drive_current_limit_and_friction_compensation():
    J = np.array([0.3])
    motor = GearedDcMotor(J)  # defaults: 3 A x 0.05 N m/A x 100 x 0.9 = 13.5 N m at the gimbal
    limit = 3.0 * 0.05 * 100 * 0.9
    s = Servo(motor, ServoGains()).step(np.zeros(1), np.zeros(1), np.array([50.0]), 0.1, np.zeros(1))
    assert s.motor.saturated[0] == 1.0
    assert s.motor.torque[0] < limit and s.motor.shortfall[0] > 50.0 - limit
    # below the limit, with friction compensation, the delivered torque is the demand less nothing
    # but the armature's lag (L/R = 1 ms against a 0.1 s step: the current settles), after one step
    servo = Servo(GearedDcMotor(J), ServoGains(friction_compensation=True))
    speed = np.array([0.05])
    for _ in range(3):
        s = servo.step(np.zeros(1), speed, np.array([5.0]), 0.1, speed)
        servo.advance(np.zeros(1), speed, np.array([5.0]), 0.1, speed)
    assert s.motor.saturated[0] == 0.0
    assert s.motor.torque[0] == pytest.approx(5.0, rel=1e-6)
    plain = Servo(GearedDcMotor(J), ServoGains())
    for _ in range(3):
        q = plain.step(np.zeros(1), speed, np.array([5.0]), 0.1, speed)
        plain.advance(np.zeros(1), speed, np.array([5.0]), 0.1, speed)
    friction = GearedDcMotor(J).friction(speed)[0]
    assert q.motor.torque[0] == pytest.approx(5.0 - friction, rel=1e-6)


def test_torque_range_is_what_the_drive_can_deliver():
    """The limits the drives report: the geared DC motor at rest gives +-13.5 N m; at speed the
    back-EMF takes voltage from one direction; a demand beyond the range delivers the range's end
    once the armature has settled; an ideal motor is limited by tau_max alone."""
    J = np.array([0.3, 0.3])
    motor = GearedDcMotor(J)
    speed = np.array([0.0, 0.5])
    low, high = motor.torque_range(speed)
    friction = motor.friction(speed)
    assert high[0] == pytest.approx(13.5) and low[0] == pytest.approx(-13.5)
    # 0.5 rad/s x 100: 2.5 V of back-EMF; the current limit (3 A x 2 Ohm = 6 V) still binds first
    assert high[1] == pytest.approx(13.5 - friction[1]) and low[1] == pytest.approx(-13.5 - friction[1])
    fast = GearedDcMotor(J, params={"V_max": 8.0})  # 8 V: at 0.5 rad/s, (8 - 2.5) / 2 = 2.75 A forward
    assert fast.torque_range(speed)[1][1] == pytest.approx(2.75 * 4.5 - friction[1])
    servo = Servo(fast, ServoGains())
    for _ in range(3):
        s = servo.step(np.zeros(2), speed, np.array([50.0, 50.0]), 0.1, speed)
        servo.advance(np.zeros(2), speed, np.array([50.0, 50.0]), 0.1, speed)
    np.testing.assert_allclose(s.motor.torque, fast.torque_range(speed)[1], rtol=1e-9)
    ideal = IdealMotor(J, MotorLimits(torque_max=2.0))
    assert ideal.torque_range(speed)[1].tolist() == [2.0, 2.0]


def test_dc_wheel_drive_draws_the_shaft_power_plus_copper_loss():
    J = np.array([0.7])
    motor = DcMotor(J)
    servo = Servo(motor, ServoGains(friction_compensation=True))
    speed = np.array([6000.0])
    for _ in range(3):
        s = servo.step(np.array([0.2]), speed, np.zeros(1), 0.1)
        servo.advance(np.array([0.2]), speed, np.zeros(1), 0.1)
    shaft = s.motor.torque[0] * speed[0]
    current = s.motor.current[0]
    R = motor.params["R"]
    friction = motor.friction(speed)[0] * speed[0]
    assert s.motor.power == pytest.approx(shaft + friction + R * current ** 2, rel=1e-6)


def test_an_unstable_rate_gain_is_refused_naming_it():
    with pytest.raises(ParameterError, match="rate_gain.*K h = 3"):
        ServoGains(rate_gain=30.0).check(0.1)
    with pytest.raises(ParameterError, match="rate_gain"):
        ServoGains(rate_gain=-1.0).check()
    ServoGains(rate_gain=19.0).check(0.1)


def test_torque_max_is_held_on_the_current_so_the_books_close_and_the_flag_is_set():
    """torque_max clipped the torque after the armature: the current was not reduced (0.069 W
    unbooked) and the step was not flagged."""
    J = np.array([0.3])
    motor = GearedDcMotor(J, MotorLimits(torque_max=5.0), {"friction_coulomb": 0.0, "friction_viscous": 0.0})
    speed, h = np.array([0.2]), 1e-3
    for k in range(200):
        demand = np.array([8.0 if k < 100 else -8.0])  # beyond tau_max both ways, driving then braking
        out = motor.deliver_torque(demand, speed, h, np.zeros(1))
        motor.advance_torque(demand, speed, h, np.zeros(1))
        i, v = out.current[0], out.voltage[0]
        # the torque is the armature's: g(i) i (no friction, no rotor acceleration), whatever limit binds
        assert out.torque[0] == pytest.approx(motor.axis_gain(out.current, speed)[0] * i, rel=1e-12)
        assert out.power == pytest.approx(v * i, rel=1e-12)  # P_elec is the current of that torque
        assert out.saturated[0] == 1.0 and out.shortfall[0] == pytest.approx(abs(demand[0] - out.torque[0]))
        if k in (99, 199):  # settled: at the limit, not past it
            assert abs(out.torque[0]) == pytest.approx(5.0, rel=1e-9)
