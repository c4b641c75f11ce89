"""Actuator geometry and mass properties of a rigid spacecraft with n VSCMGs.

docs/model.md §2-3.  Unit j has a body-fixed gimbal axis ``g_g,j`` and a reference spin
axis ``g_s0,j`` (unit vectors in B, perpendicular); ``g_t0,j = g_g,j x g_s0,j``.
The gimbal angle is absolute:

    g_s(gamma) =  cos(gamma) g_s0 + sin(gamma) g_t0
    g_t(gamma) = -sin(gamma) g_s0 + cos(gamma) g_t0

Inertias per unit are principal values in the gimbal frame G_j [kg m^2]:
wheel ``I_W = diag(I_Ws, I_Wt, I_Wg)``, gimbal structure ``I_G = diag(I_Gs, I_Gt, I_Gg)``;
``J = I_W + I_G``.  ``I_sc`` [kg m^2] is the platform plus point-mass inertia about O
in B.  Total inertia (thesis 3.13):

    I_T = I_sc + sum_j (J_s g_s g_s^T + J_t g_t g_t^T + J_g g_g g_g^T)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .errors import ParameterError

AXIS_TOLERANCE = 1e-9
"""Tolerance for unit length and perpendicularity of the gimbal geometry."""

PYRAMID_ANGLE_DEG = 54.75
"""Default pyramid angle [deg] between the b1-b2 plane and each gimbal axis."""


def pyramid_geometry(theta_deg: float = PYRAMID_ANGLE_DEG) -> tuple[np.ndarray, np.ndarray]:
    """Four-unit pyramid (docs/model.md §2). Returns ``(g_g, g_s0)``, each of shape (4, 3)."""
    c, s = np.cos(np.radians(theta_deg)), np.sin(np.radians(theta_deg))
    g_g = np.array([[c, 0, s], [-c, 0, s], [0, c, s], [0, -c, s]], dtype=float)
    g_s0 = np.array([[0, 1, 0], [0, -1, 0], [1, 0, 0], [-1, 0, 0]], dtype=float)
    return g_g, g_s0


def three_axis_geometry() -> tuple[np.ndarray, np.ndarray]:
    """Three units on the body axes (thesis Fig. 6.16): g_g,j = b_j, g_s0,j = b_(j+1)."""
    eye = np.eye(3)
    return eye.copy(), np.roll(eye, -1, axis=0)


def _as_matrix(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != shape:
        raise ParameterError(name, f"must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ParameterError(name, "must be finite")
    return array


def check_inertia(matrix, name: str) -> np.ndarray:
    """Validate a 3x3 inertia: finite, symmetric and positive definite."""
    m = _as_matrix(matrix, (3, 3), name)
    scale = max(float(np.max(np.abs(m))), 1e-300)
    if np.max(np.abs(m - m.T)) > 1e-9 * scale:
        raise ParameterError(name, "must be symmetric (I[i,j] == I[j,i])")
    eig = np.linalg.eigvalsh(0.5 * (m + m.T))
    if eig[0] <= 0.0:
        raise ParameterError(name, f"must be positive definite; smallest eigenvalue {eig[0]:.6g}")
    return 0.5 * (m + m.T)


@dataclass(frozen=True)
class KernelConstants:
    """I_sc + sum J_g g_g g_g^T (3x3 nested tuples) and per unit (g_s0, g_t0, g_g, J_s, J_t, J_g, I_Ws)."""

    I_fixed: tuple
    units: tuple


@dataclass(frozen=True)
class Spacecraft:
    """Geometry and mass properties of the spacecraft and its n VSCMGs.

    Vectors per unit are rows of (n, 3) arrays in B; inertias per unit are (n,)
    arrays in kg m^2.  Derived 3 x n matrices (columns = units) are cached.
    """

    g_g: np.ndarray
    g_s0: np.ndarray
    I_sc: np.ndarray
    I_Ws: np.ndarray
    I_Wt: np.ndarray
    I_Wg: np.ndarray
    I_Gs: np.ndarray
    I_Gt: np.ndarray
    I_Gg: np.ndarray
    # derived, filled in __post_init__
    G_g: np.ndarray = field(init=False, repr=False)
    G_s0: np.ndarray = field(init=False, repr=False)
    G_t0: np.ndarray = field(init=False, repr=False)
    J_s: np.ndarray = field(init=False, repr=False)
    J_t: np.ndarray = field(init=False, repr=False)
    J_g: np.ndarray = field(init=False, repr=False)
    gimbal_inertia_B: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        g_g = np.asarray(self.g_g, dtype=float)
        if g_g.ndim != 2 or g_g.shape[1] != 3:
            raise ParameterError("g_g", f"must have shape (n, 3), got {g_g.shape}")
        n = g_g.shape[0]
        if n < 3:
            raise ParameterError("g_g", f"at least 3 VSCMGs are needed for 3-axis control, got n = {n}")
        g_s0 = _as_matrix(self.g_s0, (n, 3), "g_s0")
        g_g = _as_matrix(g_g, (n, 3), "g_g")
        for j in range(n):
            for name, axis in (("g_g", g_g[j]), ("g_s0", g_s0[j])):
                norm = float(np.linalg.norm(axis))
                if abs(norm - 1.0) > AXIS_TOLERANCE:
                    raise ParameterError(
                        f"{name}[{j + 1},1..3]",
                        f"must be a unit vector (|{name}| = 1 within {AXIS_TOLERANCE:g}); got {norm:.12g}",
                    )
            dot = float(g_g[j] @ g_s0[j])
            if abs(dot) > AXIS_TOLERANCE:
                raise ParameterError(
                    f"g_s0[{j + 1},1..3]",
                    f"must be perpendicular to g_g[{j + 1},1..3] (|g_g.g_s0| <= {AXIS_TOLERANCE:g}); got {dot:.3g}",
                )
        set_ = object.__setattr__
        set_(self, "g_g", g_g)
        set_(self, "g_s0", g_s0)
        set_(self, "I_sc", check_inertia(self.I_sc, "I_sc"))
        for name in ("I_Ws", "I_Wt", "I_Wg", "I_Gs", "I_Gt", "I_Gg"):
            values = np.asarray(getattr(self, name), dtype=float)
            if values.shape != (n,):
                raise ParameterError(name, f"needs one value per unit (n = {n}), got shape {values.shape}")
            if not np.all(np.isfinite(values)):
                raise ParameterError(name, "must be finite")
            wheel = name.startswith("I_W")  # a wheel needs inertia; a gimbal frame may be massless
            for j, v in enumerate(values):
                if (wheel and v <= 0.0) or v < 0.0:
                    rule = "must be positive" if wheel else "must not be negative"
                    raise ParameterError(f"{name}[{j + 1}]", f"{rule}; got {v:g}")
            set_(self, name, values)
        set_(self, "G_g", g_g.T.copy())
        set_(self, "G_s0", g_s0.T.copy())
        set_(self, "G_t0", np.cross(g_g, g_s0).T.copy())
        set_(self, "J_s", self.I_Ws + self.I_Gs)
        set_(self, "J_t", self.I_Wt + self.I_Gt)
        set_(self, "J_g", self.I_Wg + self.I_Gg)
        set_(self, "gimbal_inertia_B", (self.G_g * self.J_g) @ self.G_g.T)

    @cached_property
    def kernel_constants(self) -> KernelConstants:
        """Plain-float copies of the constants the dynamics kernel needs (computed once)."""
        units = tuple(
            (tuple(self.G_s0[:, j].tolist()), tuple(self.G_t0[:, j].tolist()), tuple(self.G_g[:, j].tolist()),
             float(self.J_s[j]), float(self.J_t[j]), float(self.J_g[j]), float(self.I_Ws[j]))
            for j in range(self.n)
        )
        return KernelConstants(tuple(map(tuple, (self.I_sc + self.gimbal_inertia_B).tolist())), units)

    @property
    def n(self) -> int:
        """Number of VSCMG units."""
        return self.g_g.shape[0]

    def spin_transverse_axes(self, gamma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Spin and transverse axes (3 x n, columns in B) at gimbal angles gamma [rad]."""
        c, s = np.cos(gamma), np.sin(gamma)
        return self.G_s0 * c + self.G_t0 * s, self.G_t0 * c - self.G_s0 * s

    def total_inertia(self, G_s: np.ndarray, G_t: np.ndarray) -> np.ndarray:
        """I_T [kg m^2] in B for the spin/transverse axes of the current gimbal angles."""
        return self.I_sc + (G_s * self.J_s) @ G_s.T + (G_t * self.J_t) @ G_t.T + self.gimbal_inertia_B

    def inertia_rate(self, G_s: np.ndarray, G_t: np.ndarray, gamma_dot: np.ndarray) -> np.ndarray:
        """dI_T/dt [kg m^2/s] = sum_j (J_s - J_t) gamma_dot_j (g_s g_t^T + g_t g_s^T)."""
        a = (G_s * ((self.J_s - self.J_t) * gamma_dot)) @ G_t.T
        return a + a.T


def ring_pyramid_geometry(n: int, theta_deg: float = PYRAMID_ANGLE_DEG) -> tuple[np.ndarray, np.ndarray]:
    """n units with gimbal axes spread evenly in azimuth at elevation theta; spin axes horizontal."""
    az = 2.0 * np.pi * np.arange(n) / n
    c, s = np.cos(np.radians(theta_deg)), np.sin(np.radians(theta_deg))
    g_g = np.column_stack([c * np.cos(az), c * np.sin(az), np.full(n, s)])
    g_s0 = np.column_stack([-np.sin(az), np.cos(az), np.zeros(n)])
    return g_g, g_s0


def default_geometry(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Default mounting for n units: the docs/model.md §2 pyramid (4), three-axis (3), else an even ring pyramid."""
    if n == 4:
        return pyramid_geometry()
    if n == 3:
        return three_axis_geometry()
    if n < 3:
        raise ParameterError("n", f"at least 3 VSCMGs are needed for 3-axis control, got {n}")
    return ring_pyramid_geometry(n)


def table_5_1_spacecraft(g_g: np.ndarray | None = None, g_s0: np.ndarray | None = None) -> Spacecraft:
    """The Table 5.1 spacecraft (docs/model.md §12.1); the the docs/model.md §2 pyramid unless axes are given."""
    if g_g is None or g_s0 is None:
        g_g, g_s0 = pyramid_geometry()
    n = len(g_g)
    return Spacecraft(
        g_g=g_g,
        g_s0=g_s0,
        I_sc=np.diag([15053.0, 6510.0, 11122.0]),
        I_Ws=np.full(n, 0.70),
        I_Wt=np.full(n, 0.20),
        I_Wg=np.full(n, 0.20),
        I_Gs=np.full(n, 0.10),
        I_Gt=np.full(n, 0.10),
        I_Gg=np.full(n, 0.10),
    )
