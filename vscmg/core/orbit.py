"""Two-body Kepler orbit, rotating ground target and a low-precision sun direction (docs/model.md §12.4).

Positions in N (an Earth-centred inertial frame, equator and equinox axes) in metres.
Kepler's equation is solved by Newton's method to machine precision; velocity and
acceleration are the exact two-body values, so derivatives of the pointing frame
can be formed analytically.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np

from .errors import ParameterError

MU_EARTH = 3.986004418e14
"""Earth's gravitational parameter [m^3/s^2] (398600.4418 km^3/s^2)."""
EARTH_RATE = 7.2921159e-5
"""Earth's rotation rate about N's z axis [rad/s]."""
EARTH_RADIUS = 6378137.0
"""Equatorial radius [m] used for the cylindrical shadow."""
REV_PER_DAY = 2.0 * math.pi / 86400.0
"""One revolution per day in rad/s."""

# Iridium 25578 at 1999-05-23 00:16:12.24 UTC (docs/model.md §12.4)
IRIDIUM_EPOCH = "1999-05-23T00:16:12.24Z"
IRIDIUM_ELEMENTS = dict(
    mean_motion=14.57788549 * REV_PER_DAY,
    eccentricity=0.0021622,
    inclination=math.radians(86.5318),
    raan=math.radians(132.8782),
    arg_perigee=math.radians(125.5766),
    mean_anomaly=math.radians(234.7460),
)
CAPE_CANAVERAL = (-5386.525298e3, 1572.798194e3, 3021.709804e3)
"""Ground target position in N at t = 0 [m]."""


def julian_date(epoch: str) -> float:
    """Julian date (UTC) of an ISO 8601 time such as '1999-05-23T00:16:12.24Z'."""
    text = epoch.strip().replace("Z", "+00:00")
    try:
        moment = datetime.fromisoformat(text)
    except ValueError:
        raise ParameterError("epoch", f"must be an ISO 8601 UTC time like {IRIDIUM_EPOCH}; got '{epoch}'") from None
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=UTC)
    return 2440587.5 + moment.timestamp() / 86400.0


def sun_direction(jd: float) -> np.ndarray:
    """Unit vector to the sun in N (Astronomical Almanac low-precision formula, ~0.01 deg)."""
    n = jd - 2451545.0
    L = math.radians((280.460 + 0.9856474 * n) % 360.0)
    g = math.radians((357.528 + 0.9856003 * n) % 360.0)
    lam = L + math.radians(1.915) * math.sin(g) + math.radians(0.020) * math.sin(2.0 * g)
    eps = math.radians(23.439 - 0.0000004 * n)
    return np.array([math.cos(lam), math.cos(eps) * math.sin(lam), math.sin(eps) * math.sin(lam)])


@dataclass(frozen=True)
class KeplerOrbit:
    """Classical elements at t = 0: mean motion [rad/s], e, i, RAAN, argument of perigee and
    mean anomaly [rad]; mu [m^3/s^2]."""

    mean_motion: float
    eccentricity: float
    inclination: float
    raan: float
    arg_perigee: float
    mean_anomaly: float
    mu: float = MU_EARTH

    def __post_init__(self) -> None:
        for name in ("mean_motion", "eccentricity", "inclination", "raan", "arg_perigee", "mean_anomaly", "mu"):
            if not math.isfinite(getattr(self, name)):
                raise ParameterError(name, "must be finite")
        if self.mean_motion <= 0.0:
            raise ParameterError("mean_motion", f"must be positive; got {self.mean_motion:g} rad/s")
        if not 0.0 <= self.eccentricity < 1.0:
            raise ParameterError("eccentricity", f"must be in [0, 1) for a closed orbit; got {self.eccentricity:g}")
        if self.mu <= 0.0:
            raise ParameterError("mu_earth", f"must be positive; got {self.mu:g}")
        if not 0.0 <= self.inclination <= math.pi:
            raise ParameterError("inclination", f"must be in [0, pi] rad; got {self.inclination:g}")
        cO, sO = math.cos(self.raan), math.sin(self.raan)
        cw, sw = math.cos(self.arg_perigee), math.sin(self.arg_perigee)
        ci, si = math.cos(self.inclination), math.sin(self.inclination)
        object.__setattr__(self, "_P", np.array([cO * cw - sO * sw * ci, sO * cw + cO * sw * ci, sw * si]))
        object.__setattr__(self, "_Q", np.array([-cO * sw - sO * cw * ci, -sO * sw + cO * cw * ci, cw * si]))
        a = self.semi_major_axis
        # plain-float copies for state(), which runs at every step of a run
        object.__setattr__(self, "_constants", (a, math.sqrt(1.0 - self.eccentricity**2), math.sqrt(self.mu * a),
                                                tuple(self._P.tolist()), tuple(self._Q.tolist())))

    @property
    def semi_major_axis(self) -> float:
        """a = (mu / n^2)^(1/3) [m]."""
        return (self.mu / self.mean_motion**2) ** (1.0 / 3.0)

    @property
    def period(self) -> float:
        """Orbital period [s]."""
        return 2.0 * math.pi / self.mean_motion

    def eccentric_anomaly(self, t: float) -> float:
        """E with E - e sin E = M0 + n t, to machine precision (Newton's method)."""
        e = self.eccentricity
        M = math.remainder(self.mean_anomaly + self.mean_motion * t, 2.0 * math.pi)
        sM = math.sin(M)
        E = M + e * sM * (1.0 + e * math.cos(M))  # second order in e: Newton then needs one or two steps
        for _ in range(50):
            step = (E - e * math.sin(E) - M) / (1.0 - e * math.cos(E))
            E -= step
            if abs(step) <= 4e-16 * max(1.0, abs(E)):
                break
        return E

    def position(self, t: float) -> tuple[float, float, float]:
        """Position [m] in N at time t [s] after the epoch, as plain floats (the part of
        :meth:`state` a block needs every step)."""
        a, root, _, P, Q = self._constants
        e = self.eccentricity
        E = self.eccentric_anomaly(t)
        x, y = a * (math.cos(E) - e), a * root * math.sin(E)
        return (x * P[0] + y * Q[0], x * P[1] + y * Q[1], x * P[2] + y * Q[2])

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [m], velocity [m/s] and acceleration [m/s^2] in N at time t [s] after the epoch
        (read-only arrays: the last instant's are kept for the next caller at the same t)."""
        last = self.__dict__.get("_last_state")
        if last is not None and last[0] == t:
            return last[1]
        a, root, h, P, Q = self._constants
        e = self.eccentricity
        E = self.eccentric_anomaly(t)
        cE, sE = math.cos(E), math.sin(E)
        x, y = a * (cE - e), a * root * sE
        r = a * (1.0 - e * cE)
        k, vx, vy = h / r, -sE, root * cE
        g = -self.mu / r**3
        r_vec = np.array([x * P[0] + y * Q[0], x * P[1] + y * Q[1], x * P[2] + y * Q[2]])
        v_vec = np.array([k * (vx * P[0] + vy * Q[0]), k * (vx * P[1] + vy * Q[1]), k * (vx * P[2] + vy * Q[2])])
        state = (r_vec, v_vec, g * r_vec)
        for vector in state:
            vector.flags.writeable = False
        object.__setattr__(self, "_last_state", (t, state))
        return state


def rotating_target(r0: np.ndarray, rate: float, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration in N of a point fixed on the Earth, turning at ``rate``
    [rad/s] about N's z axis from ``r0`` [m] at t = 0."""
    c, s = math.cos(rate * t), math.sin(rate * t)
    r = np.array([c * r0[0] - s * r0[1], s * r0[0] + c * r0[1], r0[2]])
    v = rate * np.array([-r[1], r[0], 0.0])
    return r, v, rate * np.array([-v[1], v[0], 0.0])


def in_shadow(r, sun, radius: float = EARTH_RADIUS) -> bool:
    """Cylindrical Earth shadow: behind the Earth (r . s < 0) and within one radius of the shadow
    axis (|r - (r . s) s| < radius); ``sun`` a unit vector, both in N (plain-float arithmetic)."""
    r1, r2, r3 = float(r[0]), float(r[1]), float(r[2])
    s1, s2, s3 = float(sun[0]), float(sun[1]), float(sun[2])
    along = r1 * s1 + r2 * s2 + r3 * s3
    if not along < 0.0:
        return False
    d1, d2, d3 = r1 - along * s1, r2 - along * s2, r3 - along * s3
    return d1 * d1 + d2 * d2 + d3 * d3 < radius * radius
