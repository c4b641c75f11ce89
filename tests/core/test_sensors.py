"""Sensor models (docs/model.md §10): statistics and shapes against their definitions."""

import math

import numpy as np
import pytest

from vscmg.core.attitude import relative_quaternion, rotation_angle
from vscmg.core.errors import ParameterError
from vscmg.core.sensors import (
    DEG_PER_HOUR,
    DEG_PER_ROOT_HOUR,
    FLICKER_FLOOR,
    SENSORS,
    IdealSensors,
    Measurement,
    RealisticSensors,
)


def state(n=4, beta=(1.0, 0.0, 0.0, 0.0), gamma=None):
    return Measurement(np.array(beta), np.zeros(3), np.zeros(n) if gamma is None else np.asarray(gamma, float),
                       np.zeros(n), np.full(n, 5000.0))


def run(model, steps, h, truth=lambda k: state()):
    model.reset(0.0, truth(0))
    out = []
    for k in range(steps):
        s = truth(k)
        out.append(model.measure(s, k * h))
        model.advance(s, k * h, h)
    return out


def overlapping_adev(rate: np.ndarray, h: float, m: int) -> float:
    """Overlapping Allan deviation of rate samples (interval h) at tau = m h (IEEE Std 952)."""
    theta = np.concatenate(([0.0], np.cumsum(rate) * h))
    d = theta[2 * m:] - 2.0 * theta[m:-m] + theta[:-2 * m]
    return math.sqrt(float(np.mean(d * d)) / (2.0 * (m * h) ** 2))


def test_ideal_sensors_copy_the_state():
    s = state()
    for got, want in zip(IdealSensors(4).measure(s, 0.0).values(), s.values(), strict=True):
        np.testing.assert_array_equal(got, want)
    assert SENSORS.names() == ("ideal", "realistic")
    with pytest.raises(ParameterError, match="'model'"):
        SENSORS.get("noisy")


def test_realistic_with_every_effect_off_is_ideal():
    s = state(gamma=[0.1, 0.2, 0.3, 0.4])
    m = RealisticSensors(4)
    m.reset(0.0, s)
    for got, want in zip(m.measure(s, 0.0).values(), s.values(), strict=True):
        np.testing.assert_array_equal(got, want)


@pytest.mark.slow
def test_gyro_allan_deviation_shows_its_datasheet_figures():
    """ARW at tau = 1 s and the bias-instability floor 0.664 B, each within 10 %."""
    arw, bias_instability, T, h = 0.03, 3.0, 50.0, 1.0  # deg/sqrt(h), deg/h, s, s
    m = RealisticSensors(4, {"gyro_arw": arw, "gyro_bias_instability": bias_instability, "gyro_bias_time": T},
                         seed=11, h=h)
    rate = np.array([y.omega for y in run(m, 40000, h)])
    adev_1s = np.mean([overlapping_adev(rate[:, i], h, 1) for i in range(3)])
    assert adev_1s == pytest.approx(arw * DEG_PER_ROOT_HOUR, rel=0.10)
    taus = np.unique(np.logspace(1, 3, 25).astype(int))  # 10 .. 1000 s: the floor around 1.89 T
    adev = [np.mean([overlapping_adev(rate[:, i], h, int(m_)) for i in range(3)]) for m_ in taus]
    assert max(adev) == pytest.approx(FLICKER_FLOOR * bias_instability * DEG_PER_HOUR, rel=0.10)


def test_same_seed_same_run_other_seed_or_instance_other_run():
    params = {"gyro_arw": 0.1, "star_tracker_noise_xy": 5.0, "Omega_noise": 0.1}

    def omegas(seed, stream=0):
        return np.array([y.omega for y in run(RealisticSensors(4, params, seed=seed, stream=stream), 50, 0.1)])

    np.testing.assert_array_equal(omegas(3), omegas(3))
    assert not np.array_equal(omegas(3), omegas(4))
    assert not np.array_equal(omegas(3, stream=1), omegas(3, stream=2))


def test_switching_one_effect_on_leaves_the_other_streams_alone():
    a = run(RealisticSensors(4, {"gyro_arw": 0.1}, seed=5), 20, 0.1)
    b = run(RealisticSensors(4, {"gyro_arw": 0.1, "Omega_noise": 1.0}, seed=5), 20, 0.1)
    np.testing.assert_array_equal([y.omega for y in a], [y.omega for y in b])


def test_star_tracker_stays_unit_with_the_given_error_and_holds_between_updates():
    sigma = 20.0  # arcsec, every axis
    m = RealisticSensors(4, {"star_tracker_noise_xy": sigma, "star_tracker_noise_z": sigma, "star_tracker_rate": 5.0},
                         seed=2)
    truth = state(beta=(0.5, 0.5, 0.5, 0.5))
    ys = run(m, 4000, 0.1, lambda k: truth)
    betas = np.array([y.beta for y in ys])
    np.testing.assert_allclose(np.linalg.norm(betas, axis=1), 1.0, atol=1e-15)
    assert np.array_equal(betas[0], betas[1]) and not np.array_equal(betas[1], betas[2])  # 5 Hz at 10 Hz steps
    angles = np.array([rotation_angle(relative_quaternion(b, truth.beta)) for b in betas[::2]])
    # the angle of a 3-axis Gaussian rotation is Maxwell distributed: rms = sqrt(3) sigma
    rms = math.sqrt(float(np.mean(angles**2)))
    assert rms == pytest.approx(math.sqrt(3.0) * math.radians(sigma / 3600.0), rel=0.05)


def test_small_rotation_composes_like_direction_cosine_matrices():
    from vscmg.core.attitude import dcm_from_quaternion
    from vscmg.core.sensors import small_rotation

    rng = np.random.default_rng(4)
    for _ in range(10):
        beta = rng.normal(size=4)
        beta /= np.linalg.norm(beta)
        angles = rng.normal(size=3) * 1e-3
        angle = np.linalg.norm(angles)
        delta = np.concatenate(([math.cos(angle / 2)], math.sin(angle / 2) * angles / angle))
        np.testing.assert_allclose(dcm_from_quaternion(small_rotation(beta, angles)),
                                   dcm_from_quaternion(delta) @ dcm_from_quaternion(beta), atol=1e-14)


def test_encoder_quantisation():
    q = 2.0 * math.pi / 4096
    m = RealisticSensors(4, {"gamma_quantum": q})
    gamma = np.array([0.1234567, -1.0, 2.5, q * 3.4])
    m.reset(0.0, state(gamma=gamma))
    got = m.measure(state(gamma=gamma), 0.0).gamma
    np.testing.assert_allclose(got / q, np.round(got / q), atol=1e-9)
    assert np.all(np.abs(got - gamma) <= q / 2.0 + 1e-15)


@pytest.mark.parametrize("effect", ["hysteresis", "backlash"])
def test_hysteresis_and_backlash_loops_have_their_width(effect):
    width = 0.02
    m = RealisticSensors(4, {f"gamma_{effect}": width})
    sweep = np.concatenate([np.linspace(0.0, 0.1, 51), np.linspace(0.1, -0.1, 101), np.linspace(-0.1, 0.1, 101)])
    ys = run(m, len(sweep), 0.1, lambda k: state(gamma=np.full(4, sweep[k])))
    out = np.array([y.gamma[0] for y in ys])
    rising = out[151:][np.isclose(sweep[151:], 0.05)]
    falling = out[51:152][np.isclose(sweep[51:152], 0.05)]
    assert falling[0] - rising[0] == pytest.approx(width, rel=1e-9)
    if effect == "backlash":  # after the reversal at 0.1 the output stays until the play is taken up
        assert np.all(out[51:61] == out[50])


def test_saturation():
    m = RealisticSensors(4, {"Omega_max": 1000.0})
    m.reset(0.0, state())
    assert np.all(m.measure(state(), 0.0).Omega == 1000.0)


def test_negative_parameters_are_refused():
    with pytest.raises(ParameterError, match="'gyro_arw'"):
        RealisticSensors(4, {"gyro_arw": -1.0})


def test_turn_on_bias_is_constant():
    m = RealisticSensors(4, {"gyro_bias_turn_on": 10.0}, seed=9)
    rates = np.array([y.omega for y in run(m, 10, 0.1)])
    np.testing.assert_array_equal(rates, np.broadcast_to(rates[0], rates.shape))
    assert 0.0 < np.abs(rates[0]).max() < 10.0 * DEG_PER_HOUR * 6


@pytest.mark.parametrize("model", ["ideal", "realistic"])
def test_measure_into_writes_what_measure_returns(model):
    from vscmg.core.sensors import SENSORS, Measurement

    n = 4
    rng = np.random.default_rng(9)
    params = {"gyro_arw": 0.03, "gamma_noise": 1e-4, "star_tracker_noise_xy": 5.0} if model == "realistic" else {}
    sensor = SENSORS.create(model, n, params, seed=3)
    state = np.concatenate([[0.5, 0.5, 0.5, 0.5], rng.normal(size=3 + 3 * n)])
    sensor.reset(0.0, Measurement.from_block(state, n))
    out = np.zeros_like(state)
    sensor.measure_into(state, 0.0, out)
    expected = np.concatenate(sensor.measure(Measurement.from_block(state, n), 0.0).values())
    np.testing.assert_array_equal(out, expected)


def test_each_channels_stages_act_on_that_channel_alone():
    """Stages set on different channels at once give each channel what it gives alone (the
    shaped channels are processed as one block with a parameter per element)."""
    effects = {"omega": ("max", 0.004), "gamma": ("hysteresis", 0.02), "gamma_dot": ("backlash", 0.01),
               "Omega": ("quantum", 0.5)}
    sweep = np.concatenate([np.linspace(0.0, 0.1, 41), np.linspace(0.1, -0.1, 81), np.linspace(-0.1, 0.1, 81)])

    def truth(k):
        x = sweep[k]
        return Measurement(np.array([1.0, 0.0, 0.0, 0.0]), np.full(3, 0.1 * x), np.full(4, x), np.full(4, 0.5 * x),
                           np.full(4, 5000.0 + 10.0 * x))

    together = run(RealisticSensors(4, {f"{c}_{k}": v for c, (k, v) in effects.items()}), len(sweep), 0.1, truth)
    for channel, (key, value) in effects.items():
        alone = run(RealisticSensors(4, {f"{channel}_{key}": value}), len(sweep), 0.1, truth)
        got = np.array([getattr(y, channel) for y in together])
        want = np.array([getattr(y, channel) for y in alone])
        np.testing.assert_array_equal(got, want, err_msg=channel)
        true = np.array([getattr(truth(k), channel) for k in range(len(sweep))])
        assert np.any(want != true), f"{channel}: the {key} changed nothing"
