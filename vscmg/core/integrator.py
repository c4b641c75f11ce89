"""Integration of the plant over one communication step with the inputs held.

Dormand-Prince 5(4) with local error control (the 5th-order solution is kept) and
adaptive sub-steps inside [t, t + h].  The accepted sub-step size is returned as a
hint for the next call, so a smooth trajectory costs one 6-evaluation sub-step
per communication step while fast motion (e.g. nutation of a body carrying large
wheel momentum) is refined automatically.  Each component is held to
|error_i| <= tol (1 + |x_i|): absolute for attitude and rates, relative for the
large wheel speeds.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .errors import WorkbenchError

Derivative = Callable[[np.ndarray], np.ndarray]

DEFAULT_TOLERANCE = 1e-12
"""Local error tolerance per sub-step (mixed absolute/relative, see module docstring)."""
MAX_SUBSTEPS = 100_000

# Dormand & Prince (1980) tableau
_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
    (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
)
# difference of the 5th- and 4th-order weights (the 7th stage is the derivative at the new point)
_E = (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40)


_A_ROWS = np.zeros((7, 7))
for _i, _row in enumerate(_A):
    _A_ROWS[_i, : len(_row)] = _row
_E_ROW = np.array(_E)


class IntegrationError(WorkbenchError, RuntimeError):
    """The error control could not meet the tolerance (step size collapsed)."""


def dormand_prince(
    f: Derivative, x: np.ndarray, h: float, tol: float = DEFAULT_TOLERANCE, hint: float | None = None,
    max_substeps: int = MAX_SUBSTEPS,
) -> tuple[np.ndarray, float, int]:
    """Advance dx/dt = f(x) by h [s]; returns (x(h), next sub-step hint [s], sub-steps taken).

    More than ``max_substeps`` tried sub-steps in one call raise IntegrationError."""
    if h == 0.0:
        return x.copy(), hint or 0.0, 0
    direction = 1.0 if h > 0 else -1.0
    span = abs(h)
    dt = min(abs(hint), span) if hint else span
    done, steps, tries = 0.0, 0, 0
    K = np.empty((7, x.size))  # stage derivatives, one row each
    K[0] = f(x)
    while span - done > 1e-13 * span:
        dt = min(dt, span - done)
        final = dt >= span - done
        s = direction * dt
        for i in range(1, 7):
            y = x + s * (_A_ROWS[i][:i] @ K[:i])
            K[i] = f(y)
        err = s * (_E_ROW @ K)
        scale = tol * (1.0 + np.maximum(np.abs(x), np.abs(y)))
        norm = float(np.max(np.abs(err) / scale))
        tries += 1
        if not math.isfinite(norm) and dt < 1e-9 * span:
            raise IntegrationError(f"the state became non-finite (diverging) within a step of {h:g} s")
        if tries > max_substeps:
            raise IntegrationError(f"more than {max_substeps} sub-steps in a step of {h:g} s")
        grow = 0.2 if not math.isfinite(norm) else 5.0 if norm == 0.0 else min(5.0, max(0.2, 0.9 * norm**-0.2))
        if norm <= 1.0:
            done += dt
            x = y
            K[0] = K[6]
            steps += 1
            # the last sub-step is often cut short by the end of the interval: don't let it shrink the hint
            hint = max(hint or 0.0, dt * grow) if final else dt * grow
            dt *= grow
        else:
            dt *= grow
            hint = dt
    return x, hint, steps
