"""Small dense linear algebra for 3x3 matrices in plain floats.

numpy's general routines cost microseconds of call overhead for a 3x3 problem;
these closed forms are exact to round-off and much cheaper.  Tested against numpy.
"""

from __future__ import annotations

import math

import numpy as np


def inverse3(A: np.ndarray) -> np.ndarray:
    """Inverse of a non-singular 3x3 matrix."""
    (a, b, c), (d, e, f), (g, h, i) = A.tolist()
    c00, c01, c02 = e * i - f * h, f * g - d * i, d * h - e * g
    inv = 1.0 / (a * c00 + b * c01 + c * c02)
    return np.array([
        [c00 * inv, (c * h - b * i) * inv, (b * f - c * e) * inv],
        [c01 * inv, (a * i - c * g) * inv, (c * d - a * f) * inv],
        [c02 * inv, (b * g - a * h) * inv, (a * e - b * d) * inv],
    ])


def symmetric_eigenvalues3(A: np.ndarray) -> tuple[float, float, float]:
    """Eigenvalues (ascending) of a symmetric 3x3 matrix (trigonometric closed form)."""
    (a, b, c), (_, d, e), (_, _, f) = A.tolist()
    p1 = b * b + c * c + e * e
    q = (a + d + f) / 3.0
    if p1 <= 1e-30 * (a * a + d * d + f * f):
        return tuple(sorted((a, d, f)))
    p2 = (a - q) ** 2 + (d - q) ** 2 + (f - q) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    # B = (A - q I) / p, r = det(B) / 2
    a_, d_, f_ = (a - q) / p, (d - q) / p, (f - q) / p
    b_, c_, e_ = b / p, c / p, e / p
    r = 0.5 * (a_ * (d_ * f_ - e_ * e_) - b_ * (b_ * f_ - e_ * c_) + c_ * (b_ * e_ - d_ * c_))
    r = min(1.0, max(-1.0, r))
    phi = math.acos(r) / 3.0
    high = q + 2.0 * p * math.cos(phi)
    low = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    return low, 3.0 * q - high - low, high
