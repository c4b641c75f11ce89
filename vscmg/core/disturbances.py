"""External disturbance torques tau_d [N m] in B (SPEC §11).

``none``: zero.  ``constant``: tau_d = offset.  ``sinusoidal``: per axis
tau_d,i = offset_i + amplitude_i sin(2 pi frequency_i t + phase_i) with t [s],
frequency [Hz] and phase [rad].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import ParameterError

MODELS = ("none", "constant", "sinusoidal")


@dataclass(frozen=True)
class Disturbance:
    """A disturbance torque model; arrays are per body axis (3,)."""

    model: str = "none"
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    amplitude: np.ndarray = field(default_factory=lambda: np.zeros(3))
    frequency: np.ndarray = field(default_factory=lambda: np.zeros(3))
    phase: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ParameterError("model", f"must be one of {', '.join(MODELS)}; got '{self.model}'")
        for name in ("offset", "amplitude", "frequency", "phase"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise ParameterError(name, "must be 3 finite numbers (one per body axis)")
            object.__setattr__(self, name, value)
        if np.any(self.frequency < 0.0):
            raise ParameterError("frequency", "must not be negative")

    def torque(self, t: float) -> np.ndarray:
        """tau_d(t) [N m] in B."""
        if self.model == "none":
            return np.zeros(3)
        if self.model == "constant":
            return self.offset.copy()
        return self.offset + self.amplitude * np.sin(2.0 * np.pi * self.frequency * t + self.phase)
