"""Target-pointing reference frame R with exact rates (docs/model.md §12.4).

    l_t = r_T - r_sc,  z_R = l_t/|l_t|,  y_R = z_R x l_s / |z_R x l_s|,  x_R = y_R x z_R
    L_RN = [x_R^T; y_R^T; z_R^T],  dL_RN/dt = -omega_r~ L_RN  (omega_r in R components)

The frame vectors are carried as truncated Taylor jets (value, first and second
time derivative) through the sums, cross products and normalisations above, so
omega_r and omega_r_dot follow analytically from the orbit's exact position,
velocity and acceleration: omega_r~ = -L' L^T and omega_r_dot~ = -L'' L^T - L' L'^T.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .attitude import quaternion_from_dcm
from .errors import WorkbenchError
from .orbit import KeplerOrbit, rotating_target

Vec = tuple[float, float, float]
Jet = tuple[Vec, Vec, Vec]  # value, first and second time derivative

SINGULAR_LIMIT = 1e-6
"""Smallest |z_R x l_s| (sine of the target-sun angle) for which the frame is defined."""


class PointingSingularity(WorkbenchError, ValueError):
    """The sun lies along the line of sight: the R frame is undefined."""


def _x(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _comb(c1: float, a: Vec, c2: float = 0.0, b: Vec = (0.0, 0.0, 0.0), c3: float = 0.0,
          c: Vec = (0.0, 0.0, 0.0)) -> Vec:
    """c1 a + c2 b + c3 c (written out: this runs a dozen times per reference sample)."""
    return (c1 * a[0] + c2 * b[0] + c3 * c[0], c1 * a[1] + c2 * b[1] + c3 * c[1], c1 * a[2] + c2 * b[2] + c3 * c[2])


def _cross(a: Jet, b: Jet) -> Jet:
    """(a x b) and its derivatives by the product rule."""
    return (_x(a[0], b[0]), _comb(1.0, _x(a[1], b[0]), 1.0, _x(a[0], b[1])),
            _comb(1.0, _x(a[2], b[0]), 2.0, _x(a[1], b[1]), 1.0, _x(a[0], b[2])))


def _normalize(a: Jet) -> tuple[Jet, float]:
    """a/|a| as a jet, and |a|."""
    s0 = _dot(a[0], a[0])
    s1 = 2.0 * _dot(a[0], a[1])
    s2 = 2.0 * (_dot(a[1], a[1]) + _dot(a[0], a[2]))
    r0 = s0**-0.5
    r1 = -0.5 * s0**-1.5 * s1
    r2 = 0.75 * s0**-2.5 * s1 * s1 - 0.5 * s0**-1.5 * s2
    return ((_comb(r0, a[0]), _comb(r0, a[1], r1, a[0]), _comb(r0, a[2], 2.0 * r1, a[1], r2, a[0])), s0**0.5)


def singular_pointing(t: float, size: float) -> PointingSingularity:
    """The error for a line of sight within asin(size) of the sun at t [s]."""
    return PointingSingularity(f"the pointing frame is undefined at t = {t:.9g} s: the sun is within "
                               f"{np.degrees(np.arcsin(min(size, 1.0))):.2g} deg of the line of sight to the target")


def _vee(M: np.ndarray) -> np.ndarray:
    """The vector of the skew-symmetric part of M."""
    return 0.5 * np.array([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])


@dataclass(frozen=True)
class TargetPointing:
    """Point z_R at a rotating ground target while keeping the sun in the R x-z plane."""

    orbit: KeplerOrbit
    target: np.ndarray  # target position in N at t = 0 [m]
    earth_rate: float  # [rad/s]
    sun: np.ndarray  # unit vector to the sun in N (held fixed)

    def frame(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """L_RN and its first two time derivatives at t [s]."""
        r, v, a = self.orbit.state(t)
        rt, vt, at = rotating_target(self.target, self.earth_rate, t)
        z, _ = _normalize(((rt - r).tolist(), (vt - v).tolist(), (at - a).tolist()))
        zero = (0.0, 0.0, 0.0)
        y_raw = _cross(z, (tuple(self.sun.tolist()), zero, zero))
        size = _dot(y_raw[0], y_raw[0]) ** 0.5
        if size < SINGULAR_LIMIT:
            raise singular_pointing(t, size)
        y, _ = _normalize(y_raw)
        x = _cross(y, z)
        return tuple(np.array([x[k], y[k], z[k]]) for k in range(3))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(beta_r with b0 >= 0, omega_r [rad/s], omega_r_dot [rad/s^2]), rates in R components."""
        L, L1, L2 = self.frame(t)
        omega = _vee(-L1 @ L.T)
        omega_dot = _vee(-L2 @ L.T - L1 @ L1.T)
        return quaternion_from_dcm(L), omega, omega_dot


def continue_sign(beta: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
    """beta or -beta (the same attitude), whichever is closer to ``previous``."""
    if previous is not None and float(beta @ previous) < 0.0:
        return -beta
    return beta
