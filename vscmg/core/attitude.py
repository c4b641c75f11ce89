"""Attitude kinematics with Euler parameters (unit quaternion, scalar first).

Conventions (docs/model.md §1): ``beta = [b0, b1, b2, b3]`` is the rotation from N to B,
``L_BN(beta)`` maps N components to B components and ``beta_dot = 1/2 Q(beta) omega``
with ``omega`` the body rate relative to N in B components.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import ParameterError

UNIT_TOLERANCE = 1e-6
"""Largest accepted deviation of |beta| from one for a user-given quaternion."""


def skew(x: np.ndarray) -> np.ndarray:
    """Skew matrix ``x~`` such that ``x~ @ y == cross(x, y)``."""
    return np.array(
        [[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]]
    )


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (faster than ``np.cross`` for one pair)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def q_matrix(beta: np.ndarray) -> np.ndarray:
    """The 4x3 matrix Q(beta) of ``beta_dot = 1/2 Q(beta) omega`` (thesis 3.23-3.24)."""
    b0, b1, b2, b3 = beta
    return np.array(
        [[-b1, -b2, -b3], [b0, -b3, b2], [b3, b0, -b1], [-b2, b1, b0]]
    )


def dcm_from_quaternion(beta: np.ndarray) -> np.ndarray:
    """Direction cosine matrix L_BN(beta): N components -> B components."""
    b0 = beta[0]
    bv = np.asarray(beta[1:4])
    return (b0 * b0 - bv @ bv) * np.eye(3) + 2.0 * np.outer(bv, bv) - 2.0 * b0 * skew(bv)


def quaternion_from_dcm(dcm: np.ndarray) -> np.ndarray:
    """Euler parameters of a rotation matrix (Shepperd's method), with b0 >= 0."""
    c = np.asarray(dcm, dtype=float)
    trace = np.trace(c)
    squares = np.array(
        [
            (1.0 + trace) / 4.0,
            (1.0 + 2.0 * c[0, 0] - trace) / 4.0,
            (1.0 + 2.0 * c[1, 1] - trace) / 4.0,
            (1.0 + 2.0 * c[2, 2] - trace) / 4.0,
        ]
    )
    i = int(np.argmax(squares))
    b = np.empty(4)
    b[i] = np.sqrt(squares[i])
    # Off-diagonal combinations of L_BN (transposed sign convention of docs/model.md §1).
    p01 = (c[1, 2] - c[2, 1]) / 4.0
    p02 = (c[2, 0] - c[0, 2]) / 4.0
    p03 = (c[0, 1] - c[1, 0]) / 4.0
    p12 = (c[0, 1] + c[1, 0]) / 4.0
    p13 = (c[2, 0] + c[0, 2]) / 4.0
    p23 = (c[1, 2] + c[2, 1]) / 4.0
    if i == 0:
        b[1], b[2], b[3] = p01 / b[0], p02 / b[0], p03 / b[0]
    elif i == 1:
        b[0], b[2], b[3] = p01 / b[1], p12 / b[1], p13 / b[1]
    elif i == 2:
        b[0], b[1], b[3] = p02 / b[2], p12 / b[2], p23 / b[2]
    else:
        b[0], b[1], b[2] = p03 / b[3], p13 / b[3], p23 / b[3]
    if b[0] < 0.0:
        b = -b
    return b / np.linalg.norm(b)


def relative_quaternion(beta: np.ndarray, beta_r: np.ndarray) -> np.ndarray:
    """Quaternion of L_BR = L_BN L_RN^T (docs/model.md §7), sign chosen so that db0 >= 0."""
    bv = np.asarray(beta[1:4])
    rv = np.asarray(beta_r[1:4])
    d = np.empty(4)
    d[0] = float(np.dot(beta, beta_r))
    d[1:4] = beta_r[0] * bv - beta[0] * rv + cross(bv, rv)
    if d[0] < 0.0:
        d = -d
    return d


def check_unit_quaternion(beta: np.ndarray, name: str) -> np.ndarray:
    """Return ``beta`` normalised; raise ParameterError when |beta| is not one."""
    beta = np.asarray(beta, dtype=float)
    if beta.shape != (4,) or not np.all(np.isfinite(beta)):
        raise ParameterError(name, "must be 4 finite numbers [b0, b1, b2, b3]")
    norm = float(np.linalg.norm(beta))
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        raise ParameterError(
            name, f"must be a unit quaternion (|beta| = 1 within {UNIT_TOLERANCE:g}); got |beta| = {norm:.9g}"
        )
    return beta / norm


def rotation_angle(beta_error: np.ndarray) -> float:
    """Principal rotation angle [rad] of an error quaternion, in [0, pi]: 2 atan2(|dbv|, |db0|),
    accurate for small angles too (an arccos of db0 loses half the digits there)."""
    b = np.asarray(beta_error, dtype=float)
    return 2.0 * math.atan2(math.sqrt(float(b[1:] @ b[1:])), abs(float(b[0])))


NO_ATTITUDE_NORM = 1e-3
"""A quaternion input shorter than this means 'no attitude available' (a host that starts its
connections at zero): the Controller commands nothing, the realistic Sensors measure nothing."""


def _error_parts(beta: np.ndarray, beta_r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(|db0|, dbv with the sign of the shorter rotation) of the quaternion of L_BR, by rows."""
    beta, beta_r = np.atleast_2d(beta), np.atleast_2d(beta_r)
    d0 = np.sum(beta * beta_r, axis=1)
    dv = beta_r[:, :1] * beta[:, 1:] - beta[:, :1] * beta_r[:, 1:] + np.cross(beta[:, 1:], beta_r[:, 1:])
    return np.abs(d0), dv * np.where(d0 < 0.0, -1.0, 1.0)[:, None]


def error_rotation_vectors(beta: np.ndarray, beta_r: np.ndarray) -> np.ndarray:
    """Rotation vectors [rad] (angle x axis, B components) from R to B of rows of unit quaternions
    (N->B and N->R, scalar first): the quaternion of L_BR (docs/model.md §7), the shorter rotation.  The
    same whatever control law ran; its norm is the attitude error angle in [0, pi]."""
    d0, dv = _error_parts(beta, beta_r)
    size = np.sqrt(np.sum(dv * dv, axis=1))
    angle = 2.0 * np.arctan2(size, d0)
    scale = np.divide(angle, size, out=np.full_like(size, 2.0), where=size > 0.0)  # angle / |dv|, 2 at zero
    return dv * scale[:, None]


def error_angles(beta: np.ndarray, beta_r: np.ndarray) -> np.ndarray:
    """Attitude error angles [rad] in [0, pi] of rows of unit quaternions (see error_rotation_vectors)."""
    d0, dv = _error_parts(beta, beta_r)
    return 2.0 * np.arctan2(np.sqrt(np.sum(dv * dv, axis=1)), d0)
