"""The compiled servo drive (kernels.c vscmg_drive) against the Python one (drives.Servo on the
actuators motor models), step by step over random sequences that reach every limit."""

import zlib

import numpy as np
import pytest

from vscmg.core import native
from vscmg.core.actuators import DcMotor, GainMotor, GearedDcMotor, IdealMotor, MotorLimits
from vscmg.core.drives import Servo, ServoGains

N = 4


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    path = native.build(tmp_path_factory.mktemp("kernels"), quiet=False)
    assert path is not None, "kernels.c did not compile: a C compiler (cc, gcc or clang) is needed for these tests"
    return native.library(path)


def _motor(kind: str, limited: bool, steady: bool):
    inertia = np.array([0.3, 0.35, 0.28, 0.32]) if kind == "geared" else np.array([0.7, 0.72, 0.69, 0.71])
    limits = MotorLimits(torque_max=2.0 if kind == "geared" else 0.3, speed_min=-0.5 if kind == "geared" else 5000.0,
                         speed_max=0.5 if kind == "geared" else 7000.0) if limited else MotorLimits()
    start = {"armature_start": 1.0 if steady else 0.0}
    if kind == "ideal":
        return IdealMotor(inertia, limits)
    if kind == "gain":
        return GainMotor(inertia, limits, {"gain": 0.9})
    if kind == "dc":
        return DcMotor(inertia, limits, {**start, "i_max": 10.0})  # 0.2 N m: the commands below reach it
    return GearedDcMotor(inertia, limits, {**start, "gear_ratio": 160.0, "i_max": 3.0})


CASES = [(kind, limited, steady, K, compensation, desired)
         for kind in ("ideal", "gain", "dc", "geared") for limited in (False, True) for steady in (False, True)
         for K, compensation, desired in ((0.0, False, False), (10.0, True, False), (300.0, True, True))
         if steady is False or kind in ("dc", "geared")]


@pytest.mark.parametrize("kind, limited, steady, K, compensation, desired", CASES)
def test_the_compiled_drive_equals_the_python_servo(lib, kind, limited, steady, K, compensation, desired):
    rng = np.random.default_rng(zlib.crc32(repr((kind, limited, steady, K, compensation, desired)).encode()))
    h = 1e-3
    python = Servo(_motor(kind, limited, steady), ServoGains(K, compensation))
    python.reset()
    command, speed, load, rate = (np.zeros(N) for _ in range(4))
    outputs = np.zeros(native.INTERFACE.layouts["DRIVE_OUTPUTS"].size(N))
    compiled = native.DriveKernel.for_servo(lib, Servo(_motor(kind, limited, steady), ServoGains(K, compensation)),
                                            command, speed, load, rate if desired else None, outputs)
    wheel = kind in ("ideal", "gain", "dc")
    base = np.array([6000.0, -5500.0, 7950.0, 5200.0]) if wheel else np.zeros(N)  # unit 3 near the 160 V limit
    saturated = 0
    for k in range(60):
        command[:] = rng.normal(0.0, 0.6 if wheel else 8.0, N)
        speed[:] = base + rng.normal(0.0, 0.2 if not wheel else 50.0, N)
        load[:] = rng.normal(0.0, 0.05 if wheel else 1.5, N)
        rate[:] = speed + rng.normal(0.0, 0.01, N)
        step = python.step(command, speed, load, h, rate if desired else None)
        compiled.compute(h)
        m = step.motor
        expected = np.concatenate([step.expected, m.torque, m.current, m.voltage, [m.power], step.demand, m.saturated,
                                   m.shortfall])
        low, high = python.motor.torque_range(speed)
        finite = np.isfinite(low) & np.isfinite(high)
        expected = np.concatenate([expected, np.where(finite, low, 0.0), np.where(finite, high, 0.0)])
        scale = np.maximum(np.abs(expected), 1.0)
        assert np.max(np.abs(outputs - expected) / scale) <= 1e-12, (k, outputs - expected)
        saturated += int(m.saturated.any())
        python.advance(command, speed, load, h, rate if desired else None, step)
        compiled.advance(h)
        if isinstance(python.motor, DcMotor):
            assert np.max(np.abs(compiled.state[3:3 + N] - python.motor.current)) <= 1e-12 * max(
                1.0, float(np.max(np.abs(python.motor.current))))
    if limited:
        assert saturated > 0  # the sequence reached a limit (re-anchoring and shortfalls compared too)


def test_an_unknown_motor_model_keeps_its_python(lib):
    class Other(IdealMotor):
        NAME = "other"

    servo = Servo(Other(np.ones(N)), ServoGains())
    buffers = [np.zeros(N) for _ in range(4)]
    outputs = np.zeros(native.INTERFACE.layouts["DRIVE_OUTPUTS"].size(N))
    assert native.DriveKernel.for_servo(lib, servo, *buffers, outputs) is None
