"""Wheel and gimbal motor models (SPEC §9): commanded -> delivered acceleration.

Models: ``ideal`` (delivered = command) and ``gain`` (delivered = g x command).
Optional limits apply to every model: |motor torque| <= tau_max [N m] (the
acceleration is scaled down to respect it), |gamma_dot| <= gamma_dot_max [rad/s]
for gimbals and Omega in [Omega_min, Omega_max] [rad/s] for wheels (an acceleration
that would drive the speed further past a limit is cut to zero).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError

MODELS = ("ideal", "gain")


@dataclass(frozen=True)
class MotorModel:
    """One motor set: model name, gain, axis inertias [kg m^2] and limits (inf = none)."""

    model: str
    inertia: np.ndarray  # I_Ws per wheel or J_g per gimbal [kg m^2]
    gain: float = 1.0
    torque_max: float = np.inf
    speed_min: float = -np.inf
    speed_max: float = np.inf

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ParameterError("model", f"must be one of {', '.join(MODELS)}; got '{self.model}'")
        if not np.isfinite(self.gain):
            raise ParameterError("gain", "must be finite")
        if not self.torque_max > 0.0:
            raise ParameterError("torque_max", f"must be positive (inf for no limit); got {self.torque_max:g}")
        if not self.speed_min < self.speed_max:
            raise ParameterError("speed_min", "must be below speed_max")
        inertia = np.asarray(self.inertia, dtype=float)
        if np.any(inertia <= 0.0):
            raise ParameterError("inertia", "axis inertias must be positive")
        object.__setattr__(self, "inertia", inertia)

    @property
    def uses_speed(self) -> bool:
        """True when the output depends on the axis speed input (speed limits set)."""
        return bool(np.isfinite(self.speed_min) or np.isfinite(self.speed_max))

    def deliver(self, command: np.ndarray, speed: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Delivered acceleration [rad/s^2] and motor torque about the axis [N m].

        The torque is the axis inertia times the delivered acceleration relative to
        the gimbal (or the platform), i.e. the inertial part of the motor torque.
        """
        accel = command * (self.gain if self.model == "gain" else 1.0)
        torque = self.inertia * accel
        if np.isfinite(self.torque_max):
            scale = np.minimum(1.0, self.torque_max / np.maximum(np.abs(torque), 1e-300))
            accel = accel * scale
            torque = torque * scale
        if speed is not None and self.uses_speed:
            blocked = ((speed >= self.speed_max) & (accel > 0.0)) | ((speed <= self.speed_min) & (accel < 0.0))
            accel = np.where(blocked, 0.0, accel)
            torque = np.where(blocked, 0.0, torque)
        return accel, torque
