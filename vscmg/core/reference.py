"""Reference signals: attitude reference and the power profile (docs/model.md §12.1, §12.3).

The attitude reference gives beta_r (N->R quaternion), omega_r [rad/s] and
omega_r_dot [rad/s^2] in R components; the power profile gives P_ref [W]
(positive = power into the wheels), piecewise linear in time and held after the
last point.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .attitude import check_unit_quaternion
from .csvfile import check_covers, header_line, read_columns, read_series, table_time
from .errors import ParameterError

ATTITUDE_MODES = ("regulation", "orbit", "table")
"""The Reference's attitude modes, in the order of their FMI codes (code = position + 1)."""
POWER_MODES = ("profile", "orbit", "table")
"""The Reference's P_ref sources, in the order of their FMI codes."""

DEFAULT_POWER_TIMES = (0.0, 300.0, 310.0, 600.0, 610.0, 650.0, 660.0, 900.0, 910.0)
DEFAULT_POWER_LEVELS = (1000.0, 1000.0, -680.0, -680.0, -1500.0, -1500.0, -680.0, -680.0, 1000.0)


@dataclass(frozen=True)
class PowerProfile:
    """Piecewise-linear P(t) [W] through (times [s], power [W]); held outside the table.

    ``prefix`` names the parameters in error messages (``<prefix>_time``, ``<prefix>_table``):
    'power' for the Reference's P_ref, 'load' for the PowerSystem's loads."""

    times: np.ndarray
    power: np.ndarray
    prefix: str = "power"
    lines: tuple[int, ...] | None = None
    """Each row's line in the file it was read from (None: not read from a file)."""

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=float)
        p = np.asarray(self.power, dtype=float)
        name = f"{self.prefix}_time"
        if t.ndim != 1 or t.size == 0 or t.shape != p.shape:
            raise ParameterError(name, "needs as many times as power values, at least one")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
            raise ParameterError(name, "times and power values must be finite")
        if np.any(np.diff(t) <= 0.0):
            i = int(np.argmax(np.diff(t) <= 0.0))
            raise ParameterError(
                f"{name}[{i + 2}]", f"times must increase strictly; {t[i + 1]:g} follows {t[i]:g}"
            )
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "power", p)

    @classmethod
    def default(cls) -> PowerProfile:
        """The docs/model.md §12.3 profile: +1000 W sunlight, -680 W eclipse, -1500 W peak."""
        return cls(np.array(DEFAULT_POWER_TIMES), np.array(DEFAULT_POWER_LEVELS))

    @classmethod
    def from_csv(cls, path: str, prefix: str = "power") -> PowerProfile:
        """Read a two-column CSV (time [s], power [W]); a header line is allowed.  ``lines`` keeps
        each row's line in the file, for messages."""
        times, power, lines = read_series(path, f"{prefix}_table", f"{prefix} table", "power")
        profile = cls(times, power, prefix)
        object.__setattr__(profile, "lines", tuple(lines))
        return profile

    def covers(self, start: float, stop: float | None, parameter: str, what: str) -> PowerProfile:
        """This profile, or ParameterError naming ``parameter`` where a table read from a file does
        not cover the run [start, stop] (it would be held past its end without a word)."""
        check_covers(np.asarray(self.times, dtype=float), start, start if stop is None else stop, parameter, what)
        return self

    def __call__(self, t: float) -> float:
        """np.interp's formula in plain floats (the same result; a run calls it every step)."""
        times, power = self.__dict__.get("_floats") or self._plain()
        if not t > times[0]:
            return power[0]
        if not t < times[-1]:
            return power[-1]
        j = bisect.bisect_right(times, t) - 1
        slope = (power[j + 1] - power[j]) / (times[j + 1] - times[j])
        return slope * (t - times[j]) + power[j]

    def _plain(self) -> tuple[list[float], list[float]]:
        floats = (self.times.tolist(), self.power.tolist())
        object.__setattr__(self, "_floats", floats)
        return floats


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


TABLE_COLUMNS = ("time", "beta_r[0]", "beta_r[1]", "beta_r[2]", "beta_r[3]", "omega_r[1]", "omega_r[2]",
                 "omega_r[3]", "omega_r_dot[1]", "omega_r_dot[2]", "omega_r_dot[3]")
"""Columns of a reference table (docs/model.md §15 names); an optional ``P_ref`` column may follow."""

TABLE_UNIT_TOLERANCE = 1e-6


@dataclass(frozen=True)
class TableReference:
    """A reference from a table (thesis §4.1 'user data'): linear interpolation of the rates
    and P_ref, normalised linear interpolation of the quaternion (sign made continuous)."""

    time: np.ndarray
    beta_r: np.ndarray  # (m, 4)
    omega_r: np.ndarray  # (m, 3)
    omega_r_dot: np.ndarray  # (m, 3)
    P_ref: np.ndarray | None = None
    source: str = "table"

    @classmethod
    def from_csv(cls, path: str) -> TableReference:
        """Read a CSV with a header naming the columns (any order; extra columns ignored)."""
        col = read_columns(path, "table", "reference table", TABLE_COLUMNS, "and optionally P_ref")
        where = f"reference table '{path}'"
        time = col["time"]
        beta = np.column_stack([col[f"beta_r[{i}]"] for i in range(4)])
        norms = np.linalg.norm(beta, axis=1)
        if np.any(np.abs(norms - 1.0) > TABLE_UNIT_TOLERANCE):
            bad = int(np.argmax(np.abs(norms - 1.0) > TABLE_UNIT_TOLERANCE))
            raise ParameterError("table", f"{where} line {bad + 2}: beta_r must be a unit quaternion "
                                          f"(|beta_r| = {norms[bad]:.9g})")
        beta = beta / norms[:, None]
        for k in range(1, len(beta)):  # q and -q are the same attitude: make the sign continuous
            if beta[k] @ beta[k - 1] < 0.0:
                beta[k] = -beta[k]
        return cls(
            time=time, beta_r=beta,
            omega_r=np.column_stack([col[f"omega_r[{i}]"] for i in (1, 2, 3)]),
            omega_r_dot=np.column_stack([col[f"omega_r_dot[{i}]"] for i in (1, 2, 3)]),
            P_ref=col.get("P_ref"), source=str(path),
        )

    def covers(self, start: float, stop: float) -> None:
        """Raise ParameterError when [start, stop] is not inside the table."""
        check_covers(self.time, start, stop, "table", f"reference table '{self.source}'")

    def _locate(self, t: float) -> tuple[int, float]:
        t = table_time(t, self.time, f"reference table '{self.source}'")
        k = min(int(np.searchsorted(self.time, t, side="right")) - 1, len(self.time) - 2)
        return k, (t - self.time[k]) / (self.time[k + 1] - self.time[k])

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k, f = self._locate(t)
        beta = (1.0 - f) * self.beta_r[k] + f * self.beta_r[k + 1]
        lerp = lambda a: (1.0 - f) * a[k] + f * a[k + 1]  # noqa: E731
        return beta / np.linalg.norm(beta), lerp(self.omega_r), lerp(self.omega_r_dot)

    def power(self, t: float) -> float:
        """P_ref(t) [W] from the table's P_ref column."""
        if self.P_ref is None:
            raise ParameterError("power_mode", f"reference table '{self.source}' has no P_ref column")
        k, f = self._locate(t)
        return float((1.0 - f) * self.P_ref[k] + f * self.P_ref[k + 1])


def write_reference_table(path: str, time: np.ndarray, beta_r: np.ndarray, omega_r: np.ndarray,
                          omega_r_dot: np.ndarray, P_ref: np.ndarray | None = None,
                          between_chunks: Callable[[], None] | None = None) -> None:
    """Write a reference table that ``TableReference.from_csv`` reads back; ``between_chunks()``
    is called after every 65536 rows (it may raise to stop the writing: an interrupt)."""
    columns = list(TABLE_COLUMNS) + (["P_ref"] if P_ref is not None else [])
    parts = [time[:, None], beta_r, omega_r, omega_r_dot] + ([P_ref[:, None]] if P_ref is not None else [])
    table = np.hstack(parts)
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(header_line(columns))
        for first in range(0, len(table), 65536):
            np.savetxt(f, table[first:first + 65536], delimiter=",", fmt="%.17g")
            if between_chunks is not None:
                between_chunks()


@dataclass(frozen=True)
class EclipsePower:
    """P_ref = P_sunlight in sunlight, P_eclipse in the cylindrical Earth shadow (orbit mode)."""

    position: object  # t -> spacecraft position in N [m]
    sun: np.ndarray
    P_sunlight: float = 1000.0
    P_eclipse: float = -680.0
    radius: float = 6378137.0

    def __call__(self, t: float) -> float:
        from .orbit import in_shadow

        return self.P_eclipse if in_shadow(self.position(t), self.sun, self.radius) else self.P_sunlight
