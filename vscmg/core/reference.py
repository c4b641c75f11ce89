"""Reference signals: attitude reference and the power profile (SPEC §12.1, §12.3).

The attitude reference gives beta_r (N->R quaternion), omega_r [rad/s] and
omega_r_dot [rad/s^2] in R components; the power profile gives P_ref [W]
(positive = power into the wheels), piecewise linear in time and held after the
last point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .attitude import check_unit_quaternion
from .errors import ParameterError

DEFAULT_POWER_TIMES = (0.0, 300.0, 310.0, 600.0, 610.0, 650.0, 660.0, 900.0, 910.0)
DEFAULT_POWER_LEVELS = (1000.0, 1000.0, -680.0, -680.0, -1500.0, -1500.0, -680.0, -680.0, 1000.0)


@dataclass(frozen=True)
class PowerProfile:
    """Piecewise-linear P_ref(t) [W] through (times [s], power [W]); held outside the table."""

    times: np.ndarray
    power: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=float)
        p = np.asarray(self.power, dtype=float)
        if t.ndim != 1 or t.size == 0 or t.shape != p.shape:
            raise ParameterError("power_time", "needs as many times as power values, at least one")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
            raise ParameterError("power_time", "times and power values must be finite")
        if np.any(np.diff(t) <= 0.0):
            i = int(np.argmax(np.diff(t) <= 0.0))
            raise ParameterError(
                f"power_time[{i + 2}]", f"times must increase strictly; {t[i + 1]:g} follows {t[i]:g}"
            )
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "power", p)

    @classmethod
    def default(cls) -> PowerProfile:
        """The SPEC §12.3 profile: +1000 W sunlight, -680 W eclipse, -1500 W peak."""
        return cls(np.array(DEFAULT_POWER_TIMES), np.array(DEFAULT_POWER_LEVELS))

    @classmethod
    def from_csv(cls, path: str) -> PowerProfile:
        """Read a two-column CSV (time [s], power [W]); a header line is allowed."""
        try:
            data = np.genfromtxt(path, delimiter=",", comments="#", dtype=float)
        except OSError as exc:
            raise ParameterError("power_table", f"cannot read '{path}': {exc}") from None
        data = np.atleast_2d(data)
        data = data[~np.all(np.isnan(data), axis=1)]
        if data.ndim != 2 or data.shape[1] < 2 or data.shape[0] == 0:
            raise ParameterError("power_table", f"'{path}' must have two columns: time, power")
        if np.any(np.isnan(data[:, :2])):
            raise ParameterError("power_table", f"'{path}' has a missing or non-numeric value")
        return cls(data[:, 0], data[:, 1])

    def __call__(self, t: float) -> float:
        return float(np.interp(t, self.times, self.power))


@dataclass(frozen=True)
class ConstantAttitudeReference:
    """Regulation: a fixed attitude beta_r with constant omega_r (zero by default)."""

    beta_r: np.ndarray
    omega_r: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "beta_r", check_unit_quaternion(self.beta_r, "beta_r"))
        w = np.asarray(self.omega_r, dtype=float)
        if w.shape != (3,) or not np.all(np.isfinite(w)):
            raise ParameterError("omega_r", "must be 3 finite numbers")
        if np.any(w != 0.0):
            raise ParameterError(
                "omega_r", "regulation mode holds a fixed attitude, so omega_r must be zero"
            )
        object.__setattr__(self, "omega_r", w)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(beta_r, omega_r [rad/s], omega_r_dot [rad/s^2]) at time t [s]."""
        return self.beta_r.copy(), self.omega_r.copy(), np.zeros(3)
