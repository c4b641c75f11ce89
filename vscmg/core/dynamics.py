"""Exact nonlinear dynamics of a rigid spacecraft with n VSCMGs (docs/model.md §4-6).

State ``x = [beta(4), omega(3), gamma(n), gamma_dot(n), Omega(n)]`` with beta the
N->B quaternion, omega [rad/s] in B, gimbal angles gamma [rad], gimbal rates
gamma_dot [rad/s] and wheel speeds Omega [rad/s].  Inputs: gimbal accelerations
gamma_ddot [rad/s^2], wheel accelerations Omega_dot [rad/s^2] and the external
torque tau_d [N m] in B.

Total angular momentum about O in B:

    H = I_T omega + sum_j (J_g,j gamma_dot_j g_g,j + I_Ws,j Omega_j g_s,j)

and Euler's law dH/dt|_N = tau_d gives

    I_T omega_dot = tau_d - omega x H
        - sum_j [ (J_s - J_t) gamma_dot (g_t (g_s.omega) + g_s (g_t.omega))
                  + J_g gamma_ddot g_g + I_Ws Omega_dot g_s + I_Ws Omega gamma_dot g_t ]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .attitude import dcm_from_quaternion
from .integrator import dormand_prince
from .spacecraft import Spacecraft


@dataclass(frozen=True)
class StateLayout:
    """Index slices of the flat state vector for n units."""

    n: int

    @property
    def size(self) -> int:
        return 7 + 3 * self.n

    @property
    def beta(self) -> slice:
        return slice(0, 4)

    @property
    def omega(self) -> slice:
        return slice(4, 7)

    @property
    def gamma(self) -> slice:
        return slice(7, 7 + self.n)

    @property
    def gamma_dot(self) -> slice:
        return slice(7 + self.n, 7 + 2 * self.n)

    @property
    def Omega(self) -> slice:
        return slice(7 + 2 * self.n, 7 + 3 * self.n)

    def pack(self, beta, omega, gamma, gamma_dot, Omega) -> np.ndarray:
        """Flat state vector from its parts."""
        return np.concatenate([beta, omega, gamma, gamma_dot, Omega]).astype(float)

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(beta, omega, gamma, gamma_dot, Omega)`` views of a flat state vector."""
        return x[self.beta], x[self.omega], x[self.gamma], x[self.gamma_dot], x[self.Omega]


def angular_momentum_body(sc: Spacecraft, omega, gamma, gamma_dot, Omega) -> np.ndarray:
    """Total angular momentum H [N m s] about O in B components."""
    G_s, G_t = sc.spin_transverse_axes(gamma)
    I_T = sc.total_inertia(G_s, G_t)
    return I_T @ omega + sc.G_g @ (sc.J_g * gamma_dot) + G_s @ (sc.I_Ws * Omega)


def angular_momentum_inertial(sc: Spacecraft, x: np.ndarray) -> np.ndarray:
    """Total angular momentum H_N [N m s] in N components (constant when tau_d = 0)."""
    beta, omega, gamma, gamma_dot, Omega = StateLayout(sc.n).unpack(x)
    return dcm_from_quaternion(beta).T @ angular_momentum_body(sc, omega, gamma, gamma_dot, Omega)


def body_acceleration(
    sc: Spacecraft, omega, gamma, gamma_dot, Omega, gamma_ddot, Omega_dot, tau_d
) -> np.ndarray:
    """Body angular acceleration omega_dot [rad/s^2] in B (docs/model.md §4)."""
    w = _omega_dot(sc, np.asarray(omega, float).tolist(), np.asarray(gamma, float).tolist(),
                   np.asarray(gamma_dot, float).tolist(), np.asarray(Omega, float).tolist(),
                   np.asarray(gamma_ddot, float).tolist(), np.asarray(Omega_dot, float).tolist(),
                   np.asarray(tau_d, float).tolist())
    return np.array(w)


def _omega_dot(sc: Spacecraft, omega, gamma, gamma_dot, Omega, gamma_ddot, Omega_dot, tau_d, axes=None):
    """Euler's equation of docs/model.md §4 solved for omega_dot; plain-float kernel (lists in, list out).

    Unit by unit it accumulates I_T (the constant I_sc + sum J_g g_g g_g^T comes
    precomputed), the relative momentum h = sum (J_g gamma_dot g_g + I_Ws Omega g_s) and
    the internal torque m = sum [(J_s - J_t) gamma_dot (g_t w_s + g_s w_t)
    + J_g gamma_ddot g_g + I_Ws Omega_dot g_s + I_Ws Omega gamma_dot g_t]; then
    I_T omega_dot = tau_d - omega x (I_T omega + h) - m is solved by cofactors.
    For the small n of VSCMG clusters this is several times faster than numpy.
    When ``axes`` is a list, (g_s, g_t, w_s, w_t) of every unit are appended to it
    and (I_T omega, h) are returned after omega_dot, for the plant diagnostics.
    """
    w1, w2, w3 = omega
    k = sc.kernel_constants
    (a11, a12, a13), (_, a22, a23), (_, _, a33) = k.I_fixed
    h1 = h2 = h3 = m1 = m2 = m3 = 0.0
    for j, (s0, t0, g, J_s, J_t, J_g, I_Ws) in enumerate(k.units):
        c, s = math.cos(gamma[j]), math.sin(gamma[j])
        gs1, gs2, gs3 = c * s0[0] + s * t0[0], c * s0[1] + s * t0[1], c * s0[2] + s * t0[2]
        gt1, gt2, gt3 = c * t0[0] - s * s0[0], c * t0[1] - s * s0[1], c * t0[2] - s * s0[2]
        a11 += J_s * gs1 * gs1 + J_t * gt1 * gt1
        a12 += J_s * gs1 * gs2 + J_t * gt1 * gt2
        a13 += J_s * gs1 * gs3 + J_t * gt1 * gt3
        a22 += J_s * gs2 * gs2 + J_t * gt2 * gt2
        a23 += J_s * gs2 * gs3 + J_t * gt2 * gt3
        a33 += J_s * gs3 * gs3 + J_t * gt3 * gt3
        gd = gamma_dot[j]
        h_wheel = I_Ws * Omega[j]
        h_gimbal = J_g * gd
        h1 += h_gimbal * g[0] + h_wheel * gs1
        h2 += h_gimbal * g[1] + h_wheel * gs2
        h3 += h_gimbal * g[2] + h_wheel * gs3
        w_s = w1 * gs1 + w2 * gs2 + w3 * gs3
        w_t = w1 * gt1 + w2 * gt2 + w3 * gt3
        if axes is not None:
            axes.append(((gs1, gs2, gs3), (gt1, gt2, gt3), w_s, w_t))
        rate = (J_s - J_t) * gd
        along_t = rate * w_s + h_wheel * gd
        along_s = rate * w_t + I_Ws * Omega_dot[j]
        along_g = J_g * gamma_ddot[j]
        m1 += along_t * gt1 + along_s * gs1 + along_g * g[0]
        m2 += along_t * gt2 + along_s * gs2 + along_g * g[1]
        m3 += along_t * gt3 + along_s * gs3 + along_g * g[2]
    Iw = (a11 * w1 + a12 * w2 + a13 * w3, a12 * w1 + a22 * w2 + a23 * w3, a13 * w1 + a23 * w2 + a33 * w3)
    H1, H2, H3 = Iw[0] + h1, Iw[1] + h2, Iw[2] + h3
    r1 = tau_d[0] - (w2 * H3 - w3 * H2) - m1
    r2 = tau_d[1] - (w3 * H1 - w1 * H3) - m2
    r3 = tau_d[2] - (w1 * H2 - w2 * H1) - m3
    c11, c12, c13 = a22 * a33 - a23 * a23, a13 * a23 - a12 * a33, a12 * a23 - a13 * a22
    c22, c23, c33 = a11 * a33 - a13 * a13, a12 * a13 - a11 * a23, a11 * a22 - a12 * a12
    inv = 1.0 / (a11 * c11 + a12 * c12 + a13 * c13)
    w_dot = [(c11 * r1 + c12 * r2 + c13 * r3) * inv, (c12 * r1 + c22 * r2 + c23 * r3) * inv,
             (c13 * r1 + c23 * r2 + c33 * r3) * inv]
    if axes is not None:
        return w_dot, Iw, (h1, h2, h3)
    return w_dot


def state_derivative(
    sc: Spacecraft, x: np.ndarray, gamma_ddot: np.ndarray, Omega_dot: np.ndarray, tau_d: np.ndarray
) -> np.ndarray:
    """dx/dt for state x and inputs (gamma_ddot, Omega_dot [rad/s^2], tau_d [N m] in B).

    beta_dot = 1/2 Q(beta) omega, omega_dot from Euler's equation, then
    gamma_dot, gamma_ddot and Omega_dot as given.
    """
    n = sc.n
    xs = x.tolist()
    b0, b1, b2, b3, w1, w2, w3 = xs[:7]
    gamma_dot = xs[7 + n : 7 + 2 * n]
    gdd, Od = gamma_ddot.tolist(), Omega_dot.tolist()
    w_dot = _omega_dot(sc, xs[4:7], xs[7 : 7 + n], gamma_dot, xs[7 + 2 * n :], gdd, Od, tau_d.tolist())
    beta_dot = [0.5 * (-b1 * w1 - b2 * w2 - b3 * w3), 0.5 * (b0 * w1 - b3 * w2 + b2 * w3),
                0.5 * (b3 * w1 + b0 * w2 - b1 * w3), 0.5 * (-b2 * w1 + b1 * w2 + b0 * w3)]
    return np.array(beta_dot + w_dot + gamma_dot + gdd + Od)


def wheel_energy(sc: Spacecraft, Omega: np.ndarray) -> float:
    """Wheel kinetic energy T_W = 1/2 sum I_Ws Omega^2 [J] (thesis 3.37-3.39)."""
    return 0.5 * float(sc.I_Ws @ (Omega * Omega))


def wheel_power(sc: Spacecraft, Omega: np.ndarray, Omega_dot: np.ndarray) -> float:
    """Wheel power P_W = sum I_Ws Omega Omega_dot [W] (thesis 3.40); > 0 charges the wheels."""
    return float(sc.I_Ws @ (Omega * Omega_dot))


def kinetic_energy(sc: Spacecraft, x: np.ndarray) -> float:
    """Total rotational kinetic energy [J] of platform, gimbal structures and wheels.

    Each unit's body (gimbal + wheel) turns at omega + gamma_dot g_g; the wheel
    also spins at Omega about g_s.
    """
    _, omega, gamma, gamma_dot, Omega = StateLayout(sc.n).unpack(x)
    G_s, G_t = sc.spin_transverse_axes(gamma)
    w_s, w_t, w_g = omega @ G_s, omega @ G_t, omega @ sc.G_g
    platform = 0.5 * omega @ sc.I_sc @ omega
    gimbal = 0.5 * np.sum(sc.I_Gs * w_s**2 + sc.I_Gt * w_t**2 + sc.I_Gg * (w_g + gamma_dot) ** 2)
    wheel = 0.5 * np.sum(sc.I_Ws * (w_s + Omega) ** 2 + sc.I_Wt * w_t**2 + sc.I_Wg * (w_g + gamma_dot) ** 2)
    return float(platform + gimbal + wheel)


def motor_torques(
    sc: Spacecraft, omega, gamma, gamma_dot, Omega, omega_dot, gamma_ddot, Omega_dot
) -> tuple[np.ndarray, np.ndarray]:
    """Wheel and gimbal motor torques (u_s, u_g) [N m] that realise the accelerations (docs/model.md §5).

        u_s = I_Ws (Omega_dot + g_s.omega_dot + gamma_dot omega_t)
        u_g = J_g (g_g.omega_dot + gamma_ddot) - (J_s - J_t) omega_s omega_t - I_Ws Omega omega_t
    """
    G_s, G_t = sc.spin_transverse_axes(gamma)
    w_s, w_t = omega @ G_s, omega @ G_t
    u_s = sc.I_Ws * (Omega_dot + omega_dot @ G_s + gamma_dot * w_t)
    u_g = sc.J_g * (omega_dot @ sc.G_g + gamma_ddot) - (sc.J_s - sc.J_t) * w_s * w_t - sc.I_Ws * Omega * w_t
    return u_s, u_g


def torque_accelerations(
    sc: Spacecraft, x: np.ndarray, u_s: np.ndarray, u_g: np.ndarray, tau_d: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(omega_dot, gamma_ddot, Omega_dot) [rad/s^2] that motor torques u_s, u_g [N m] on the spin
    and gimbal axes produce with tau_d [N m] in B (docs/model.md §16: §5 solved for the accelerations).

    With w_s = g_s.omega, w_t = g_t.omega of each unit:

        Omega_dot = Omega_dot* - g_s.omega_dot,    Omega_dot* = u_s / I_Ws - gamma_dot w_t
        gamma_ddot = gamma_ddot* - g_g.omega_dot,  gamma_ddot* = (u_g + (J_s - J_t) w_s w_t + I_Ws Omega w_t) / J_g

    and §4 becomes M omega_dot = r with M = I_T - sum (J_g g_g g_g^T + I_Ws g_s g_s^T) (= I_sc +
    sum (I_Gs g_s g_s^T + J_t g_t g_t^T), positive definite) and r the right-hand side of §4 for
    gamma_ddot*, Omega_dot* (I_T times the omega_dot that §4 gives for them).
    """
    _, omega, gamma, gamma_dot, Omega = StateLayout(sc.n).unpack(x)
    G_s, G_t = sc.spin_transverse_axes(gamma)
    I_T = sc.total_inertia(G_s, G_t)
    w_s, w_t = omega @ G_s, omega @ G_t
    Omega_dot_star = np.asarray(u_s, float) / sc.I_Ws - gamma_dot * w_t
    gamma_ddot_star = (np.asarray(u_g, float) + (sc.J_s - sc.J_t) * w_s * w_t + sc.I_Ws * Omega * w_t) / sc.J_g
    r = I_T @ body_acceleration(sc, omega, gamma, gamma_dot, Omega, gamma_ddot_star, Omega_dot_star, tau_d)
    M = I_T - (sc.G_g * sc.J_g) @ sc.G_g.T - (G_s * sc.I_Ws) @ G_s.T
    omega_dot = np.linalg.solve(M, r)
    return omega_dot, gamma_ddot_star - omega_dot @ sc.G_g, Omega_dot_star - omega_dot @ G_s


def load_torques(sc: Spacecraft, x: np.ndarray, omega_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u_s_load, u_g_load) [N m]: the §5 torques at zero wheel and gimbal acceleration, what each
    motor must overcome besides its own axis inertia (u_s = I_Ws Omega_dot + u_s_load,
    u_g = J_g gamma_ddot + u_g_load; the gyroscopic reaction of the spinning wheel is in u_g_load)."""
    _, omega, gamma, gamma_dot, Omega = StateLayout(sc.n).unpack(x)
    zero = np.zeros(sc.n)
    return motor_torques(sc, omega, gamma, gamma_dot, Omega, np.asarray(omega_dot, float), zero, zero)


def shaft_power(u_s, u_g, gamma_dot, Omega) -> float:
    """Summed electrical (shaft) power of all motors [W]: sum u_s Omega + u_g gamma_dot."""
    return float(np.sum(u_s * Omega + u_g * gamma_dot))


def advance(
    sc: Spacecraft,
    x: np.ndarray,
    gamma_ddot: np.ndarray,
    Omega_dot: np.ndarray,
    tau_d: np.ndarray,
    h: float,
    tol: float,
    hint: float | None = None,
) -> tuple[np.ndarray, float]:
    """State after h [s] with the inputs held, and the sub-step hint for the next call.

    Dormand-Prince 5(4) with error control (see ``integrator``); the quaternion is
    renormalised at the end of the step.
    """
    y, hint, _ = dormand_prince(lambda z: state_derivative(sc, z, gamma_ddot, Omega_dot, tau_d), x, h, tol, hint)
    y[0:4] /= np.linalg.norm(y[0:4])
    return y, hint


def torque_state_derivative(sc: Spacecraft, x: np.ndarray, u_s: np.ndarray, u_g: np.ndarray,
                            tau_d: np.ndarray) -> np.ndarray:
    """dx/dt of the torque-input plant (docs/model.md §16): the accelerations that the motor torques
    u_s, u_g [N m] and tau_d [N m] in B produce (``torque_accelerations``), in ``state_derivative``."""
    _, gamma_ddot, Omega_dot = torque_accelerations(sc, x, u_s, u_g, tau_d)
    return state_derivative(sc, x, gamma_ddot, Omega_dot, tau_d)


def advance_torque(
    sc: Spacecraft, x: np.ndarray, u_s: np.ndarray, u_g: np.ndarray, tau_d: np.ndarray, h: float, tol: float,
    hint: float | None = None,
) -> tuple[np.ndarray, float]:
    """``advance`` for the torque-input plant: motor torques u_s, u_g [N m] held over h [s]."""
    u_s, u_g, tau_d = (np.asarray(v, float) for v in (u_s, u_g, tau_d))
    y, hint, _ = dormand_prince(lambda z: torque_state_derivative(sc, z, u_s, u_g, tau_d), x, h, tol, hint)
    y[0:4] /= np.linalg.norm(y[0:4])
    return y, hint


def torque_diagnostics(sc: Spacecraft, x: np.ndarray, u_s, u_g, tau_d) -> dict[str, np.ndarray | float]:
    """TorquePlant outputs (docs/model.md §15-16) at state x for held torques: ``diagnostics`` at the
    accelerations the torques produce (its u_s, u_g are the torques again), plus those
    accelerations and the load torques ``u_s_load``, ``u_g_load`` at that omega_dot."""
    omega_dot, gamma_ddot, Omega_dot = torque_accelerations(sc, x, u_s, u_g, tau_d)
    d = diagnostics(sc, x, gamma_ddot, Omega_dot, tau_d)
    d["u_s_load"], d["u_g_load"] = load_torques(sc, x, omega_dot)
    d["gamma_ddot"], d["Omega_dot"] = gamma_ddot, Omega_dot
    return d


def diagnostics(sc: Spacecraft, x: np.ndarray, gamma_ddot, Omega_dot, tau_d) -> dict[str, np.ndarray | float]:
    """Plant outputs of docs/model.md §4-5 at state x for the given inputs (names as in docs/model.md §15).

    One pass of the dynamics kernel gives omega_dot, I_T omega, the relative momentum
    h and every unit's axes; the motor torques follow docs/model.md §5 and the total kinetic
    energy is T = 1/2 w.I_T w + w.h + 1/2 sum(J_g gamma_dot^2 + I_Ws Omega^2) (a test
    checks it against the body-by-body sum of ``kinetic_energy``).
    """
    n = sc.n
    xs = x.tolist()
    omega, gamma, gamma_dot, Omega = xs[4:7], xs[7 : 7 + n], xs[7 + n : 7 + 2 * n], xs[7 + 2 * n :]
    gdd, Od = np.asarray(gamma_ddot, float).tolist(), np.asarray(Omega_dot, float).tolist()
    axes: list = []
    w_dot, Iw, h = _omega_dot(sc, omega, gamma, gamma_dot, Omega, gdd, Od, np.asarray(tau_d, float).tolist(), axes)
    u_s, u_g = [], []
    T_W = T_g = P_W = P_shaft = 0.0
    for j, ((gs, _, w_s, w_t), (_, _, g, J_s, J_t, J_g, I_Ws)) in enumerate(zip(axes, sc.kernel_constants.units,
                                                                                strict=True)):
        us = I_Ws * (Od[j] + _dot3(w_dot, gs) + gamma_dot[j] * w_t)
        ug = J_g * (_dot3(w_dot, g) + gdd[j]) - (J_s - J_t) * w_s * w_t - I_Ws * Omega[j] * w_t
        u_s.append(us)
        u_g.append(ug)
        T_W += 0.5 * I_Ws * Omega[j] ** 2
        T_g += 0.5 * J_g * gamma_dot[j] ** 2
        P_W += I_Ws * Omega[j] * Od[j]
        P_shaft += us * Omega[j] + ug * gamma_dot[j]
    H_B = np.array([Iw[0] + h[0], Iw[1] + h[1], Iw[2] + h[2]])
    beta = x[0:4]
    return {
        "beta": beta, "omega": x[4:7], "gamma": x[7 : 7 + n], "gamma_dot": x[7 + n : 7 + 2 * n],
        "Omega": x[7 + 2 * n :], "omega_dot": np.array(w_dot), "H_B": H_B,
        "H_N": dcm_from_quaternion(beta).T @ H_B, "H_norm": math.sqrt(float(H_B @ H_B)), "T_W": T_W,
        "P_W": P_W, "T_total": 0.5 * _dot3(omega, Iw) + _dot3(omega, h) + T_g + T_W,
        "P_shaft": P_shaft, "u_s": np.array(u_s), "u_g": np.array(u_g),
        "I_T": sc.total_inertia(*sc.spin_transverse_axes(x[7 : 7 + n])).ravel(),  # row-major
    }


def _dot3(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
