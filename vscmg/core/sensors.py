"""Sensor models (docs/model.md §10): true state -> measured (beta, omega, gamma, gamma_dot, Omega).

``SENSORS`` holds two models:

* ``ideal``: the measurement equals the true state;
* ``realistic``: every effect below, each off when its parameter is 0.
  - Gyro (omega), Farrenkopf's model: ``omega_m = omega + b_0 + b_rrw + b_gm + n_v``
    with angle random walk ``n_v`` (white rate noise of density N = ``gyro_arw``,
    deg/sqrt(h)), rate random walk ``b_rrw`` (density K = ``gyro_rrw``, deg/h/sqrt(h)),
    bias instability B = ``gyro_bias_instability`` (deg/h) as a first-order Gauss-Markov
    bias ``b_gm`` of correlation time ``gyro_bias_time`` whose Allan-deviation peak is
    the flicker floor 0.664 B of IEEE Std 952, and a turn-on bias ``b_0`` drawn once
    per axis with 1 sigma ``gyro_bias_turn_on`` (deg/h).
  - Star tracker (beta): a small random rotation (1 sigma ``star_tracker_noise_xy``
    about B x and y, ``star_tracker_noise_z`` about the boresight B z, arcsec) applied
    to beta, which stays a unit quaternion; sampled at ``star_tracker_rate`` [Hz]
    (0 = every step) and held in between.
  - Every other channel c of omega, gamma (encoders), gamma_dot, Omega (tachometers):
    white noise ``c_noise`` (1 sigma), then backlash (play of width ``c_backlash``),
    hysteresis (the output is x -/+ w/2 on the rising/falling branch, loop width
    ``c_hysteresis``), saturation at +-``c_max`` and quantisation to steps of
    ``c_quantum``, in that order, in the channel's SI unit.

Random numbers come from the model's own generator, seeded from the seed and the
instance (``numpy.random.SeedSequence``), one independent stream per sensor, so the
same seed gives the same run and switching one effect on does not change the others.
Samples are drawn at the start and in ``advance``: reading the outputs twice in a step
gives the same values.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .attitude import NO_ATTITUDE_NORM
from .errors import ParameterError
from .registry import ModelInput, ModelRegistry, ParameterInfo, positive

SENSORS = ModelRegistry("sensor")

CHANNELS = ("beta", "omega", "gamma", "gamma_dot", "Omega")
SHAPED = ("omega", "gamma", "gamma_dot", "Omega")
"""Channels with noise, backlash, hysteresis, saturation and quantisation."""
CHANNEL_UNITS = {"omega": "rad/s", "gamma": "rad", "gamma_dot": "rad/s", "Omega": "rad/s"}

DEG = math.pi / 180.0
ARCSEC = DEG / 3600.0
DEG_PER_HOUR = DEG / 3600.0
DEG_PER_ROOT_HOUR = DEG / 60.0  # deg/sqrt(h) -> rad/sqrt(s)
DEG_PER_HOUR_ROOT_HOUR = DEG_PER_HOUR / 60.0  # deg/h/sqrt(h) -> rad/s/sqrt(s)
FLICKER_FLOOR = math.sqrt(2.0 * math.log(2.0) / math.pi)
"""Allan-deviation floor of flicker rate noise per unit bias instability (IEEE Std 952): 0.664."""


def gauss_markov_allan_variance(tau, sigma: float, T: float):
    """Allan variance of a first-order Gauss-Markov process (std sigma, correlation time T)."""
    x = np.asarray(tau, dtype=float) / T
    e = -np.expm1(-x)  # 1 - exp(-x)
    return sigma**2 * ((2.0 / x) * (1.0 - e / x) - (e / x) ** 2)


GAUSS_MARKOV_PEAK = float(np.sqrt(gauss_markov_allan_variance(1.8926704, 1.0, 1.0)))
"""Largest Allan deviation of a unit Gauss-Markov process (at tau = 1.89 T): 0.617."""


@dataclass
class Measurement:
    """One set of measured values (arrays)."""

    beta: np.ndarray
    omega: np.ndarray
    gamma: np.ndarray
    gamma_dot: np.ndarray
    Omega: np.ndarray

    def values(self) -> tuple[np.ndarray, ...]:
        return tuple(getattr(self, c) for c in CHANNELS)

    @classmethod
    def from_block(cls, block: np.ndarray, n: int) -> Measurement:
        """The channels (views) of one array holding them one after another in CHANNELS order."""
        return cls(block[0:4], block[4:7], block[7:7 + n], block[7 + n:7 + 2 * n], block[7 + 2 * n:7 + 3 * n])


class SensorModel:
    """A sensor set for n units.  ``measure`` is pure; ``advance`` commits the step."""

    NAME = ""
    PARAMETERS: dict[str, ParameterInfo] = {}
    INPUTS: dict[str, ModelInput] = {}
    """Inputs the model reads beyond the true state (the Sensors FMU declares the union of every
    model's; their values are in ``self.inputs`` by name, as of the last communication point: they
    are not direct feedthrough)."""
    STATEFUL = True
    """False for a model whose ``advance`` has nothing to do (the caller may skip it)."""

    def __init__(self, n: int, params: Mapping[str, float] | None = None, seed: int = 0, stream: int = 0,
                 h: float = 0.1):
        self.n = n
        params = dict(params or {})
        self.params = {key: float(params.get(key, info.default)) for key, info in self.PARAMETERS.items()}
        self.seed, self.stream, self.h = int(seed), int(stream), float(h)
        self.inputs: Mapping[str, np.ndarray] = {}
        self.check()

    def check(self) -> None:
        """Validate ``self.params``."""

    def reset(self, t0: float, state: Measurement) -> None:
        """Start a run at t0 with the true state ``state``."""

    def measure(self, state: Measurement, t: float) -> Measurement:
        raise NotImplementedError

    def measure_into(self, state: np.ndarray, t: float, out: np.ndarray) -> None:
        """``measure`` on blocks: the true channels one after another (CHANNELS order) in, the
        measured ones, in the same layout, written into ``out``."""
        out[:] = np.concatenate(self.measure(Measurement.from_block(state, self.n), t).values())

    def advance(self, state: Measurement, t: float, h: float) -> None:
        """Commit the measurement at t and draw what the next one needs."""


@SENSORS.register
class IdealSensors(SensorModel):
    """Measurement = true state."""

    NAME = "ideal"
    CODE = 1
    STATEFUL = False
    gyro_bias = np.zeros(3)

    def measure(self, state: Measurement, t: float) -> Measurement:
        return Measurement(*(np.array(v, dtype=float) for v in state.values()))

    def measure_into(self, state: np.ndarray, t: float, out: np.ndarray) -> None:
        out[:] = state


def bias_instability_sigma(instability_deg_h: float) -> float:
    """Stationary 1 sigma [rad/s] of the Gauss-Markov bias whose Allan deviation floor is
    0.664 x the bias instability B [deg/h]."""
    return FLICKER_FLOOR * instability_deg_h * DEG_PER_HOUR / GAUSS_MARKOV_PEAK


def _channel_parameters() -> dict[str, ParameterInfo]:
    out = {
        "gyro_arw": ParameterInfo(0.0, "deg/sqrt(h)", "Gyro angle random walk N [deg/sqrt(h)]"),
        "gyro_rrw": ParameterInfo(0.0, "deg/h/sqrt(h)", "Gyro rate random walk K [deg/h/sqrt(h)]"),
        "gyro_bias_instability": ParameterInfo(0.0, "deg/h", "Gyro bias instability B [deg/h] (Allan floor 0.664 B)"),
        "gyro_bias_time": ParameterInfo(300.0, "s", "Correlation time of the bias-instability process [s]"),
        "gyro_bias_turn_on": ParameterInfo(0.0, "deg/h", "1 sigma of the gyro's constant turn-on bias per axis "
                                           "[deg/h]"),
        "star_tracker_noise_xy": ParameterInfo(0.0, "arcsec", "Star tracker 1 sigma error about B x and y "
                                               "(cross-boresight) [arcsec]"),
        "star_tracker_noise_z": ParameterInfo(0.0, "arcsec", "Star tracker 1 sigma error about B z (boresight) "
                                              "[arcsec]"),
        "star_tracker_rate": ParameterInfo(0.0, "Hz", "Star tracker update rate [Hz]; held between updates "
                                           "(0 = every step)"),
    }
    what = {"omega": "body rate", "gamma": "gimbal angle (encoder)", "gamma_dot": "gimbal rate",
            "Omega": "wheel speed (tachometer)"}
    for c in SHAPED:
        u, w = CHANNEL_UNITS[c], what[c]
        out[f"{c}_noise"] = ParameterInfo(0.0, u, f"White noise 1 sigma on the measured {w} [{u}]")
        out[f"{c}_backlash"] = ParameterInfo(0.0, u, f"Backlash (play) width of the measured {w} [{u}]")
        out[f"{c}_hysteresis"] = ParameterInfo(0.0, u, f"Hysteresis loop width of the measured {w} [{u}]")
        out[f"{c}_max"] = ParameterInfo(0.0, u, f"Saturation: |measured {w}| <= max [{u}] (0 = none)")
        out[f"{c}_quantum"] = ParameterInfo(0.0, u, f"Quantisation step of the measured {w} [{u}] (0 = none)")
    return out


def attitude_input(beta) -> np.ndarray | None:
    """The true attitude input as an array, or None for 'no attitude available' (shorter than
    NO_ATTITUDE_NORM: a host that starts its connections at zero sets one before the Plant's first
    output); ValueError naming the input when it is not finite."""
    beta = np.array(beta, dtype=float)
    if not np.all(np.isfinite(beta)):
        raise ValueError(f"input beta[0..3] = {beta.tolist()} is not finite")
    return beta if float(np.sqrt(beta @ beta)) >= NO_ATTITUDE_NORM else None


def small_rotation(beta: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """beta followed by a rotation of ``angles`` [rad] about the B axes (L_B'N = L(angles) L_BN),
    a unit quaternion with the sign of beta."""
    angle = float(np.linalg.norm(angles))
    if angle == 0.0:
        return np.array(beta, dtype=float)
    s = math.sin(angle / 2.0) / angle
    d0, d1, d2, d3 = math.cos(angle / 2.0), s * angles[0], s * angles[1], s * angles[2]
    b0, b1, b2, b3 = (float(v) for v in beta)
    # Euler-parameter composition L(out) = L(delta) L(beta) (Schaub & Junkins, scalar first)
    out = np.array([d0 * b0 - d1 * b1 - d2 * b2 - d3 * b3,
                    d1 * b0 + d0 * b1 + d3 * b2 - d2 * b3,
                    d2 * b0 - d3 * b1 + d0 * b2 + d1 * b3,
                    d3 * b0 + d2 * b1 - d1 * b2 + d0 * b3])
    out /= math.sqrt(float(out @ out))
    return out if out @ beta >= 0.0 else -out


@SENSORS.register
class RealisticSensors(SensorModel):
    """Gyro, star tracker, encoders and tachometers with the errors of the module docstring."""

    NAME = "realistic"
    CODE = 2
    PARAMETERS = _channel_parameters()
    STREAMS = ("gyro", "star_tracker", *SHAPED)

    def check(self) -> None:
        for key, value in self.params.items():
            positive(key, value, allow_zero=True)
        positive("gyro_bias_time", self.params["gyro_bias_time"])
        p = self.params
        self.arw = p["gyro_arw"] * DEG_PER_ROOT_HOUR  # rad/sqrt(s)
        self.rrw = p["gyro_rrw"] * DEG_PER_HOUR_ROOT_HOUR  # rad/s/sqrt(s)
        self.gm_sigma = bias_instability_sigma(p["gyro_bias_instability"])
        self.star_sigma = np.array([p["star_tracker_noise_xy"]] * 2 + [p["star_tracker_noise_z"]]) * ARCSEC
        self._block_parameters()

    def _block_parameters(self) -> None:
        """Per element of the shaped block (omega, gamma, gamma_dot, Omega one after another):
        each stage's parameter, and which stages any element uses (the others are skipped)."""
        p = self.params
        sizes = {c: 3 if c == "omega" else self.n for c in SHAPED}

        def per_element(key: str) -> np.ndarray:
            return np.concatenate([np.full(sizes[c], p[f"{c}_{key}"]) for c in SHAPED])

        self.noise = per_element("noise")
        backlash, hysteresis = per_element("backlash"), per_element("hysteresis")
        limit, quantum = per_element("max"), per_element("quantum")
        self.half_play = backlash / 2.0
        self.hysteresis_on, self.half_loop = hysteresis > 0.0, hysteresis / 2.0
        self.limit = np.where(limit > 0.0, limit, np.inf)  # clip(y, -inf, inf) is y
        self.quantum_on, self.quantum = quantum > 0.0, np.where(quantum > 0.0, quantum, 1.0)
        self.uses = {"backlash": bool(np.any(backlash > 0.0)), "hysteresis": bool(np.any(self.hysteresis_on)),
                     "max": bool(np.any(limit > 0.0)), "quantum": bool(np.any(self.quantum_on))}

    def reset(self, t0: float, state: Measurement) -> None:
        root = np.random.SeedSequence([self.seed & 0xFFFFFFFF, self.stream & 0xFFFFFFFF])
        self.rng = {name: np.random.default_rng(s) for name, s in zip(self.STREAMS, root.spawn(len(self.STREAMS)),
                                                                      strict=True)}
        gyro = self.rng["gyro"]
        self.bias_turn_on = gyro.standard_normal(3) * self.params["gyro_bias_turn_on"] * DEG_PER_HOUR
        self.bias_rrw = np.zeros(3)
        self.bias_gm = gyro.standard_normal(3) * self.gm_sigma  # stationary from the start
        self.star_next = t0
        self.star_held: np.ndarray | None = None
        # per element of the shaped block: last input, direction of motion, backlash output
        self.last = self._shaped(state)
        self.direction = np.zeros(len(self.last))
        self.play = self.last.copy()
        self._draw()

    @property
    def gyro_bias(self) -> np.ndarray:
        """The gyro's true bias now [rad/s, B]: turn-on + rate random walk + bias instability."""
        return self.bias_turn_on + self.bias_rrw + self.bias_gm

    @staticmethod
    def _shaped(state: Measurement) -> np.ndarray:
        """The shaped channels of a state as one block (a new float array)."""
        return np.concatenate([np.asarray(getattr(state, c), dtype=float) for c in SHAPED])

    def _draw(self) -> None:
        """Unit normal samples for the next measurement (each channel from its own stream)."""
        self.white = np.concatenate([self.rng[c].standard_normal(3 if c == "omega" else self.n) for c in SHAPED])
        self.arw_draw = self.rng["gyro"].standard_normal(3)
        self.star_draw = self.rng["star_tracker"].standard_normal(3)

    def _star_due(self, t: float) -> bool:
        return self.star_held is None or t >= self.star_next - 1e-9 * max(1.0, abs(t))

    def _stages(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(backlash output, direction, measured) of the shaped block for its noisy input x:
        backlash, hysteresis, saturation, quantisation, each where its parameter is set."""
        y = np.clip(self.play, x - self.half_play, x + self.half_play) if self.uses["backlash"] else x
        play = y
        direction = self.direction
        if self.uses["hysteresis"]:
            move = np.sign(y - self.last)
            direction = np.where(self.hysteresis_on & (move != 0.0), move, direction)
            y = np.where(self.hysteresis_on, y - direction * self.half_loop, y)
        if self.uses["max"]:
            y = np.clip(y, -self.limit, self.limit)
        if self.uses["quantum"]:
            y = np.where(self.quantum_on, self.quantum * np.round(y / self.quantum), y)
        return play, direction, y

    def _noisy(self, shaped: np.ndarray) -> np.ndarray:
        """The shaped block with the gyro's bias and rate noise and every channel's white noise."""
        x = shaped.copy()
        x[:3] = x[:3] + self.bias_turn_on + self.bias_rrw + self.bias_gm + self.arw / math.sqrt(self.h) * self.arw_draw
        return x + self.noise * self.white

    def _attitude(self, beta, t: float) -> np.ndarray:
        """The measured attitude: the star tracker's sample when one is due, else the held one."""
        beta = attitude_input(beta)
        if beta is None and self.star_held is None:  # nothing to measure yet: no attitude either
            return np.zeros(4)
        if self._star_due(t) and beta is not None:
            return small_rotation(beta, self.star_sigma * self.star_draw)
        return self.star_held

    def measure(self, state: Measurement, t: float) -> Measurement:
        y = self._stages(self._noisy(self._shaped(state)))[2]
        n = self.n
        return Measurement(beta=self._attitude(state.beta, t), omega=y[:3], gamma=y[3:3 + n],
                           gamma_dot=y[3 + n:3 + 2 * n], Omega=y[3 + 2 * n:])

    def measure_into(self, state: np.ndarray, t: float, out: np.ndarray) -> None:
        out[:4] = self._attitude(state[0:4], t)
        out[4:] = self._stages(self._noisy(np.asarray(state[4:], dtype=float)))[2]

    def advance(self, state: Measurement, t: float, h: float) -> None:
        self.play, self.direction, _ = self._stages(self._noisy(self._shaped(state)))
        self.last = self.play
        beta = attitude_input(state.beta)
        if self._star_due(t) and beta is not None:  # no attitude: the first real one is sampled at once
            self.star_held = small_rotation(beta, self.star_sigma * self.star_draw)
            rate = self.params["star_tracker_rate"]
            self.star_next = t + (1.0 / rate if rate > 0.0 else 0.0)
        gyro = self.rng["gyro"]
        self.bias_rrw = self.bias_rrw + self.rrw * math.sqrt(h) * gyro.standard_normal(3)
        phi = math.exp(-h / self.params["gyro_bias_time"])
        self.bias_gm = phi * self.bias_gm + self.gm_sigma * math.sqrt(1.0 - phi * phi) * gyro.standard_normal(3)
        self.h = h
        self._draw()


__all__ = ["SENSORS", "CHANNELS", "Measurement", "SensorModel", "ParameterError"]
