"""Sensor models (SPEC §10).  ``ideal``: the measurement equals the true state."""

from __future__ import annotations

import numpy as np

from .errors import ParameterError

MODELS = ("ideal",)


def check_model(model: str) -> str:
    """Validate a sensor model name."""
    if model not in MODELS:
        raise ParameterError("model", f"must be one of {', '.join(MODELS)}; got '{model}'")
    return model


def measure(model: str, beta, omega, gamma, gamma_dot, Omega) -> tuple[np.ndarray, ...]:
    """Measured (beta, omega, gamma, gamma_dot, Omega) for the true state."""
    check_model(model)
    return tuple(np.array(v, dtype=float) for v in (beta, omega, gamma, gamma_dot, Omega))
