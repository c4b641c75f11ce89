"""The Controller block in plain floats: the same equations as ``control.required_torque`` and
``steering.steer`` (SPEC §7-8, thesis 3.32/3.35 and 3.34-3.52), without numpy.

For the 3 x 2n matrices of a VSCMG cluster numpy's per-call overhead costs more than the
arithmetic; this kernel computes, unit by unit, the axes g_s, g_t, I_T, the errors and tau_r,
then C1 = [E D] column by column, its Gram matrices C1 C1^T and C1 W C1^T (3x3), the
singularity measure delta = sqrt(lambda_min(C1 C1^T)), the weighted minimum-norm solution
u0 = W C1^T (C1 W C1^T)^-1 F_pv and the null-motion power correction
u = u0 + P_N C2^T (C2 P_N C2^T)^-1 (P_ref - C2 u0), with the same guards as ``steer``.
``tests/core/test_controller_kernel.py`` checks it against the numpy form.
"""

from __future__ import annotations

import math

import numpy as np

from .control import ControlGains, TrackingError
from .steering import (
    CONDITION_LIMIT,
    POWER_PIVOT_LIMIT,
    ROBUST_ATTITUDE,
    ROBUST_NONE,
    ROBUST_POWER,
    SteeringGains,
    SteeringResult,
)


def _eigen_extremes(a, b, c, d, e, f) -> tuple[float, float]:
    """(lowest, highest) eigenvalue of the symmetric [[a b c] [b d e] [c e f]]."""
    p1 = b * b + c * c + e * e
    q = (a + d + f) / 3.0
    if p1 <= 1e-30 * (a * a + d * d + f * f):
        return min(a, d, f), max(a, d, f)
    p = math.sqrt(((a - q) ** 2 + (d - q) ** 2 + (f - q) ** 2 + 2.0 * p1) / 6.0)
    a_, d_, f_, b_, c_, e_ = (a - q) / p, (d - q) / p, (f - q) / p, b / p, c / p, e / p
    r = 0.5 * (a_ * (d_ * f_ - e_ * e_) - b_ * (b_ * f_ - e_ * c_) + c_ * (b_ * e_ - d_ * c_))
    phi = math.acos(min(1.0, max(-1.0, r))) / 3.0
    return q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0), q + 2.0 * p * math.cos(phi)


def _solve_sym(a, b, c, d, e, f, r1, r2, r3) -> tuple[float, float, float]:
    """x of [[a b c] [b d e] [c e f]] x = r (cofactors)."""
    c11, c12, c13 = d * f - e * e, c * e - b * f, b * e - c * d
    c22, c23, c33 = a * f - c * c, b * c - a * e, a * d - b * b
    inv = 1.0 / (a * c11 + b * c12 + c * c13)
    return ((c11 * r1 + c12 * r2 + c13 * r3) * inv, (c12 * r1 + c22 * r2 + c23 * r3) * inv,
            (c13 * r1 + c23 * r2 + c33 * r3) * inv)


def _dcm(b0, b1, b2, b3):
    """L_BN(beta) as 3 row tuples."""
    return ((b0 * b0 + b1 * b1 - b2 * b2 - b3 * b3, 2.0 * (b1 * b2 + b0 * b3), 2.0 * (b1 * b3 - b0 * b2)),
            (2.0 * (b1 * b2 - b0 * b3), b0 * b0 - b1 * b1 + b2 * b2 - b3 * b3, 2.0 * (b2 * b3 + b0 * b1)),
            (2.0 * (b1 * b3 + b0 * b2), 2.0 * (b2 * b3 - b0 * b1), b0 * b0 - b1 * b1 - b2 * b2 + b3 * b3))


def controller_kernel(sc, gains: ControlGains, steering: SteeringGains, beta, omega, gamma, gamma_dot, Omega,
                      beta_r, omega_r, omega_r_dot, P_ref: float):
    """Required torque and steering solution: a ``controller.ControllerOutput`` (matrices left out)."""
    from .controller import ControllerOutput

    b0, b1, b2, b3 = (float(x) for x in beta)
    r0, r1, r2, r3 = (float(x) for x in beta_r)
    w1, w2, w3 = (float(x) for x in omega)
    wr = [float(x) for x in omega_r]
    wrd = [float(x) for x in omega_r_dot]
    gamma, gamma_dot, Omega = list(map(float, gamma)), list(map(float, gamma_dot)), list(map(float, Omega))
    k = sc.kernel_constants
    (a11, a12, a13), (_, a22, a23), (_, _, a33) = k.I_fixed
    axes = []
    for j, (s0, t0, _g, J_s, J_t, _J_g, _I_Ws) in enumerate(k.units):
        c, s = math.cos(gamma[j]), math.sin(gamma[j])
        gs = (c * s0[0] + s * t0[0], c * s0[1] + s * t0[1], c * s0[2] + s * t0[2])
        gt = (c * t0[0] - s * s0[0], c * t0[1] - s * s0[1], c * t0[2] - s * s0[2])
        axes.append((gs, gt))
        a11 += J_s * gs[0] * gs[0] + J_t * gt[0] * gt[0]
        a12 += J_s * gs[0] * gs[1] + J_t * gt[0] * gt[1]
        a13 += J_s * gs[0] * gs[2] + J_t * gt[0] * gt[2]
        a22 += J_s * gs[1] * gs[1] + J_t * gt[1] * gt[1]
        a23 += J_s * gs[1] * gs[2] + J_t * gt[1] * gt[2]
        a33 += J_s * gs[2] * gs[2] + J_t * gt[2] * gt[2]

    def I_T(x1, x2, x3):
        return (a11 * x1 + a12 * x2 + a13 * x3, a12 * x1 + a22 * x2 + a23 * x3, a13 * x1 + a23 * x2 + a33 * x3)

    Iw = I_T(w1, w2, w3)
    gyro = (w2 * Iw[2] - w3 * Iw[1], w3 * Iw[0] - w1 * Iw[2], w1 * Iw[1] - w2 * Iw[0])
    K = gains.K.tolist()
    if gains.law == 1:
        dw = (w1 - wr[0], w2 - wr[1], w3 - wr[2])
        qtr = (-b1 * r0 + b0 * r1 + b3 * r2 - b2 * r3, -b2 * r0 - b3 * r1 + b0 * r2 + b1 * r3,
               -b3 * r0 + b2 * r1 - b1 * r2 + b0 * r3)
        Iwrd = I_T(*wrd)
        tau = [K[i][0] * dw[0] + K[i][1] * dw[1] + K[i][2] * dw[2] - gains.k * qtr[i] - Iwrd[i] - gyro[i]
               for i in range(3)]
        beta_error = np.array([b0 - r0, b1 - r1, b2 - r2, b3 - r3])
        error = TrackingError(beta_error, np.array(dw), np.eye(3), np.asarray(omega_r, dtype=float),
                              np.asarray(omega_r_dot, dtype=float))
    else:
        LB, LR = _dcm(b0, b1, b2, b3), _dcm(r0, r1, r2, r3)
        L = [[sum(LB[i][m] * LR[j][m] for m in range(3)) for j in range(3)] for i in range(3)]  # L_BN L_RN^T
        wrB = [L[i][0] * wr[0] + L[i][1] * wr[1] + L[i][2] * wr[2] for i in range(3)]
        wrdB = [L[i][0] * wrd[0] + L[i][1] * wrd[1] + L[i][2] * wrd[2] for i in range(3)]
        dw = (w1 - wrB[0], w2 - wrB[1], w3 - wrB[2])
        d = [b0 * r0 + b1 * r1 + b2 * r2 + b3 * r3,
             r0 * b1 - b0 * r1 + (b2 * r3 - b3 * r2),
             r0 * b2 - b0 * r2 + (b3 * r1 - b1 * r3),
             r0 * b3 - b0 * r3 + (b1 * r2 - b2 * r1)]
        if d[0] < 0.0:
            d = [-x for x in d]
        Iwrd = I_T(*wrdB)
        wxwr = (w2 * wrB[2] - w3 * wrB[1], w3 * wrB[0] - w1 * wrB[2], w1 * wrB[1] - w2 * wrB[0])
        Iwxwr = I_T(*wxwr)
        tau = [K[i][0] * dw[0] + K[i][1] * dw[1] + K[i][2] * dw[2] + gains.k * d[i + 1] - gyro[i] - Iwrd[i]
               + Iwxwr[i] for i in range(3)]
        error = TrackingError(np.array(d), np.array(dw), np.array(L), np.array(wrB), np.array(wrdB))

    # C1 = [E D] column by column, F Omega = omega x (E Omega), R from the rate error
    cols = []
    e1 = e2 = e3 = 0.0  # E Omega
    for j, ((gs, _gt), unit) in enumerate(zip(axes, k.units, strict=True)):
        I_Ws = unit[6]
        cols.append((gs[0] * I_Ws, gs[1] * I_Ws, gs[2] * I_Ws))
        e1 += gs[0] * I_Ws * Omega[j]
        e2 += gs[1] * I_Ws * Omega[j]
        e3 += gs[2] * I_Ws * Omega[j]
    for j, ((gs, gt), (_s0, _t0, g, J_s, J_t, J_g, I_Ws)) in enumerate(zip(axes, k.units, strict=True)):
        dJ = J_s - J_t
        w_s = w1 * gs[0] + w2 * gs[1] + w3 * gs[2]
        w_t = w1 * gt[0] + w2 * gt[1] + w3 * gt[2]
        e_s = dw[0] * gs[0] + dw[1] * gs[1] + dw[2] * gs[2]
        e_t = dw[0] * gt[0] + dw[1] * gt[1] + dw[2] * gt[2]
        along_t = I_Ws * Omega[j] + dJ * w_s - 0.5 * dJ * e_s
        along_s = dJ * w_t - 0.5 * dJ * e_t
        wxg = (w2 * g[2] - w3 * g[1], w3 * g[0] - w1 * g[2], w1 * g[1] - w2 * g[0])
        cols.append(tuple(gt[i] * along_t + gs[i] * along_s + wxg[i] * J_g for i in range(3)))
    F_pv = (tau[0] - (w2 * e3 - w3 * e2), tau[1] - (w3 * e1 - w1 * e3), tau[2] - (w1 * e2 - w2 * e1))

    n = sc.n
    g11 = g12 = g13 = g22 = g23 = g33 = 0.0
    for x, y, z in cols:
        g11 += x * x
        g12 += x * y
        g13 += x * z
        g22 += y * y
        g23 += y * z
        g33 += z * z
    low, high = _eigen_extremes(g11, g12, g13, g22, g23, g33)
    if low > 1e-8 * high:
        delta = math.sqrt(low)
    else:  # the Gram matrix has lost the digits: as steer does
        delta = float(np.linalg.svd(np.array(cols).T, compute_uv=False)[-1])
    W_s = steering.W_s0 * math.exp(-steering.mu * delta)
    weights = [W_s] * n + [steering.W_g0] * n
    A = [0.0] * 6
    for w, (x, y, z) in zip(weights, cols, strict=True):
        A[0] += w * x * x
        A[1] += w * x * y
        A[2] += w * x * z
        A[3] += w * y * y
        A[4] += w * y * z
        A[5] += w * z * z
    robust = ROBUST_NONE
    a_low, a_high = _eigen_extremes(*A)
    a_high = max(a_high, 1e-300)
    if not a_low > a_high / CONDITION_LIMIT:
        damp = a_high / CONDITION_LIMIT
        A[0] += damp
        A[3] += damp
        A[5] += damp
        robust |= ROBUST_ATTITUDE
    y = _solve_sym(*A, *F_pv)
    u0 = [w * (x * y[0] + yy * y[1] + z * y[2]) for w, (x, yy, z) in zip(weights, cols, strict=True)]
    C2 = [I_Ws * Omega[j] for j, (*_, I_Ws) in enumerate(k.units)] + [0.0] * n
    c1c2 = [sum(cols[j][i] * C2[j] for j in range(n)) for i in range(3)]
    z_ = _solve_sym(*A, *c1c2)
    v = [C2[c] - weights[c] * (cols[c][0] * z_[0] + cols[c][1] * z_[1] + cols[c][2] * z_[2]) for c in range(2 * n)]
    pivot = sum(C2[c] * v[c] for c in range(n))
    scale = sum(x * x for x in C2[:n])
    P_m = P_ref - sum(C2[c] * u0[c] for c in range(n))
    if scale == 0.0:
        u = u0
        robust |= ROBUST_POWER if P_m != 0.0 else 0
    else:
        if not pivot > POWER_PIVOT_LIMIT * scale:
            pivot += POWER_PIVOT_LIMIT * scale
            robust |= ROBUST_POWER
        f = P_m / pivot
        u = [u0[c] + v[c] * f for c in range(2 * n)]
    gamma_dot_d = u[n:]
    result = SteeringResult(
        gamma_ddot_c=np.array([steering.lam * (gamma_dot_d[j] - gamma_dot[j]) for j in range(n)]),
        Omega_dot_c=np.array(u[:n]), gamma_dot_d=np.array(gamma_dot_d), delta=delta, W_s=W_s, robust=robust)
    return ControllerOutput(tau_r=np.array(tau), steering=result, error=error)
