"""Actuator, sensor, disturbance and reference models of the core."""

import numpy as np
import pytest

from vscmg.core.actuators import MotorModel
from vscmg.core.disturbances import Disturbance
from vscmg.core.errors import ParameterError
from vscmg.core.reference import ConstantAttitudeReference, PowerProfile
from vscmg.core.sensors import measure


def test_ideal_and_gain_motors():
    cmd = np.array([1.0, -2.0, 0.5])
    inertia = np.array([0.7, 0.7, 0.6])
    accel, torque = MotorModel("ideal", inertia).deliver(cmd)
    np.testing.assert_array_equal(accel, cmd)
    np.testing.assert_allclose(torque, inertia * cmd)
    accel, _ = MotorModel("gain", inertia, gain=0.9).deliver(cmd)
    np.testing.assert_allclose(accel, 0.9 * cmd)


def test_motor_limits():
    inertia = np.full(3, 0.5)
    accel, torque = MotorModel("ideal", inertia, torque_max=0.25).deliver(np.array([1.0, -0.2, -3.0]))
    np.testing.assert_allclose(torque, [0.25, -0.1, -0.25])
    np.testing.assert_allclose(accel, torque / 0.5)
    m = MotorModel("ideal", inertia, speed_min=-1.0, speed_max=1.0)
    accel, _ = m.deliver(np.array([1.0, 1.0, -1.0]), np.array([1.0, 0.5, -1.2]))
    np.testing.assert_array_equal(accel, [0.0, 1.0, 0.0])  # blocked beyond a limit, free inside
    accel, _ = m.deliver(np.array([-1.0]), np.array([1.5]))
    np.testing.assert_array_equal(accel, [-1.0])  # may always move back inside


@pytest.mark.parametrize("kwargs, name", [(dict(model="dc"), "model"), (dict(torque_max=-1.0), "torque_max"),
                                          (dict(speed_min=1.0, speed_max=0.0), "speed_min")])
def test_bad_motor_parameters(kwargs, name):
    args = dict(model="ideal", inertia=np.ones(2))
    args.update(kwargs)
    with pytest.raises(ParameterError, match=f"'{name}'"):
        MotorModel(**args)


def test_ideal_sensors_copy_the_state():
    state = (np.array([1.0, 0, 0, 0]), np.ones(3), np.zeros(4), np.ones(4), np.arange(4.0))
    for got, want in zip(measure("ideal", *state), state, strict=False):
        np.testing.assert_array_equal(got, want)
    with pytest.raises(ParameterError, match="'model'"):
        measure("noisy", *state)


def test_disturbance_models():
    assert np.all(Disturbance().torque(5.0) == 0.0)
    np.testing.assert_array_equal(Disturbance("constant", offset=np.array([1.0, 2, 3])).torque(7.0), [1, 2, 3])
    d = Disturbance("sinusoidal", offset=np.ones(3), amplitude=np.array([2.0, 0, 0]),
                    frequency=np.array([0.25, 0, 0]), phase=np.zeros(3))
    np.testing.assert_allclose(d.torque(1.0), [3.0, 1.0, 1.0])
    with pytest.raises(ParameterError, match="'frequency'"):
        Disturbance("sinusoidal", frequency=np.array([-1.0, 0, 0]))


def test_default_power_profile_matches_spec_table():
    p = PowerProfile.default()
    assert p(0.0) == 1000.0 and p(300.0) == 1000.0 and p(305.0) == pytest.approx(160.0)
    assert p(630.0) == -1500.0 and p(910.0) == 1000.0 and p(5000.0) == 1000.0


def test_power_profile_from_csv(tmp_path):
    f = tmp_path / "power.csv"
    f.write_text("time,power\n0,10\n10,20\n")
    assert PowerProfile.from_csv(str(f))(5.0) == 15.0
    f.write_text("time,power\n0,10\n10,20\n5,30\n")
    with pytest.raises(ParameterError, match=r"power_time\[3\].*increase"):
        PowerProfile.from_csv(str(f))
    with pytest.raises(ParameterError, match="cannot read"):
        PowerProfile.from_csv(str(tmp_path / "missing.csv"))


def test_regulation_reference():
    beta_r, omega_r, omega_r_dot = ConstantAttitudeReference(np.array([1.0, 0, 0, 0]), np.zeros(3))(12.0)
    np.testing.assert_array_equal(beta_r, [1, 0, 0, 0])
    assert not omega_r.any() and not omega_r_dot.any()
    with pytest.raises(ParameterError, match="beta_r.*unit"):
        ConstantAttitudeReference(np.array([1.0, 1.0, 0, 0]), np.zeros(3))
