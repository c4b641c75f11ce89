"""Random but physically sensible states for the core tests."""

from __future__ import annotations

import numpy as np

from vscmg.core.scenarios import RPM
from vscmg.core.spacecraft import Spacecraft, default_geometry, table_5_1_spacecraft


def random_unit_quaternion(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def random_spacecraft(rng: np.random.Generator, n: int = 4) -> Spacecraft:
    """Table 5.1 inertias with a random full (non-diagonal) I_sc and unequal units."""
    g_g, g_s0 = default_geometry(n)
    A = rng.normal(size=(3, 3)) * 500.0
    I_sc = np.diag([15053.0, 6510.0, 11122.0]) + 0.5 * (A + A.T) * 0.2
    base = table_5_1_spacecraft(g_g, g_s0)
    scale = rng.uniform(0.8, 1.2, size=n)
    return Spacecraft(
        g_g=g_g, g_s0=g_s0, I_sc=I_sc,
        I_Ws=base.I_Ws * scale, I_Wt=base.I_Wt * scale, I_Wg=base.I_Wg * scale,
        I_Gs=base.I_Gs * scale, I_Gt=base.I_Gt * 1.3 * scale, I_Gg=base.I_Gg * scale,
    )


def random_state(rng: np.random.Generator, n: int = 4) -> tuple[np.ndarray, ...]:
    """(beta, omega, gamma, gamma_dot, Omega) with rates typical of the scenarios."""
    return (
        random_unit_quaternion(rng),
        rng.normal(scale=0.05, size=3),
        rng.uniform(-np.pi, np.pi, size=n),
        rng.normal(scale=0.2, size=n),
        rng.uniform(40000.0, 65000.0, size=n) * RPM,
    )


def flow(sc: Spacecraft, x: np.ndarray, t: float, gamma_ddot, Omega_dot, tau_d=None) -> np.ndarray:
    """x(t) with the inputs held, by scipy's DOP853 at tight tolerances (independent of vscmg's integrator)."""
    from scipy.integrate import solve_ivp

    from vscmg.core.dynamics import state_derivative

    if t == 0.0:
        return np.array(x, dtype=float)
    tau = np.zeros(3) if tau_d is None else tau_d
    sol = solve_ivp(lambda _t, y: state_derivative(sc, y, gamma_ddot, Omega_dot, tau), (0.0, t), x,
                    method="DOP853", rtol=1e-13, atol=1e-13)
    assert sol.success
    return sol.y[:, -1]
