"""Invariants and independent checks of the plant equations (docs/model.md §4-6)."""

import numpy as np
import pytest

from vscmg.core.attitude import dcm_from_quaternion
from vscmg.core.dynamics import (
    StateLayout,
    angular_momentum_body,
    angular_momentum_inertial,
    body_acceleration,
    kinetic_energy,
    load_torques,
    motor_torques,
    shaft_power,
    torque_accelerations,
    wheel_energy,
    wheel_power,
)

from .helpers import flow, random_spacecraft, random_state


def _trajectory(sc, x0, inputs, h, tau_d=np.zeros(3)):
    """Integrate with piecewise-constant (gamma_ddot, Omega_dot) inputs; returns the states."""
    xs = [x0]
    x = x0
    for gdd, Od in inputs:
        x = flow(sc, x, h, gdd, Od, tau_d)
        xs.append(x)
    return np.array(xs)


@pytest.mark.parametrize("n", [3, 4, 6])
def test_inertial_momentum_is_conserved_for_any_motor_inputs(n):
    rng = np.random.default_rng(10 + n)
    sc = random_spacecraft(rng, n)
    x0 = StateLayout(n).pack(*random_state(rng, n))
    inputs = [(rng.normal(scale=0.5, size=n), rng.normal(scale=2.0, size=n)) for _ in range(50)]
    xs = _trajectory(sc, x0, inputs, h=0.1)
    H = np.array([angular_momentum_inertial(sc, x) for x in xs])
    drift = np.max(np.linalg.norm(H - H[0], axis=1)) / np.linalg.norm(H[0])
    assert drift < 1e-12
    # ... while the body-frame momentum does change (the test is not vacuous)
    HB = [angular_momentum_body(sc, *StateLayout(n).unpack(x)[1:]) for x in (xs[0], xs[-1])]
    assert np.linalg.norm(HB[1] - HB[0]) > 1.0


def test_quaternion_stays_unit_without_renormalisation():
    rng = np.random.default_rng(11)
    sc = random_spacecraft(rng)
    xs = _trajectory(sc, StateLayout(4).pack(*random_state(rng)), [(rng.normal(size=4), rng.normal(size=4))] * 20, 0.1)
    norms = np.linalg.norm(xs[:, :4], axis=1)
    assert np.max(np.abs(norms - 1.0)) < 1e-10


def _case(seed: int):
    """A random spacecraft, its state layout, a random state and random motor inputs."""
    rng = np.random.default_rng(seed)
    sc = random_spacecraft(rng)
    lay = StateLayout(4)
    return sc, lay, lay.pack(*random_state(rng)), rng.normal(size=4), rng.normal(size=4)


def test_inertial_momentum_rate_equals_external_torque():
    """dH_N/dt by central differences of H_N(x(t)) equals L_NB tau_d."""
    sc, lay, x, gdd, Od = _case(12)
    tau = np.array([3.0, -2.0, 5.0])
    h = 1e-3
    H_plus = angular_momentum_inertial(sc, flow(sc, x, h, gdd, Od, tau))
    H_minus = angular_momentum_inertial(sc, flow(sc, x, -h, gdd, Od, tau))
    expected = dcm_from_quaternion(x[:4]).T @ tau
    np.testing.assert_allclose((H_plus - H_minus) / (2 * h), expected, atol=1e-6)


def test_wheel_energy_rate_is_wheel_power():
    sc, lay, x, gdd, Od = _case(13)
    h = 1e-2
    dT = wheel_energy(sc, flow(sc, x, h, gdd, Od)[lay.Omega]) - wheel_energy(sc, flow(sc, x, -h, gdd, Od)[lay.Omega])
    # T_W is quadratic in time for constant Omega_dot: the central difference is exact up to round-off
    assert dT / (2 * h) == pytest.approx(wheel_power(sc, x[lay.Omega], Od), rel=1e-9)


def test_kinetic_energy_rate_equals_shaft_power_plus_external_work():
    """dT/dt = sum(u_s Omega + u_g gamma_dot) + omega . tau_d (docs/model.md §6), in joules over a short interval."""
    sc, lay, x, gdd, Od = _case(14)
    tau = np.array([20.0, -10.0, 15.0])

    def power(y):
        _, w, g, gd, Om = lay.unpack(y)
        wd = body_acceleration(sc, w, g, gd, Om, gdd, Od, tau)
        u_s, u_g = motor_torques(sc, w, g, gd, Om, wd, gdd, Od)
        return shaft_power(u_s, u_g, gd, Om) + w @ tau

    # energy change over [0, T] versus Simpson's rule on the power along the same trajectory
    T, m = 0.2, 40
    xs = [x]
    for _ in range(m):
        xs.append(flow(sc, xs[-1], T / m, gdd, Od, tau))
    p = np.array([power(y) for y in xs])
    work = T / m / 3 * (p[0] + p[-1] + 4 * p[1:-1:2].sum() + 2 * p[2:-1:2].sum())
    dE = kinetic_energy(sc, xs[-1]) - kinetic_energy(sc, xs[0])
    assert abs(p).max() > 100.0  # a real energy exchange
    assert dE == pytest.approx(work, abs=1e-6 * abs(p).max() * T + 1e-6)


def test_motor_torques_are_the_axis_momentum_rates():
    """u_s = g_s . dh_wheel/dt and u_g = g_g . dh_assembly/dt (inertial derivatives, central differences)."""
    sc, lay, x, gdd, Od = _case(15)
    def momenta_N(y):
        """Inertial momentum of each wheel and of each gimbal+wheel assembly (N components, 3 x n)."""
        beta, w, g, gd, Om = lay.unpack(y)
        G_s, G_t = sc.spin_transverse_axes(g)
        ws, wt, wg = w @ G_s, w @ G_t, w @ sc.G_g
        wheel = G_s * (sc.I_Ws * (ws + Om)) + G_t * (sc.I_Wt * wt) + sc.G_g * (sc.I_Wg * (wg + gd))
        assembly = wheel + G_s * (sc.I_Gs * ws) + G_t * (sc.I_Gt * wt) + sc.G_g * (sc.I_Gg * (wg + gd))
        L_NB = dcm_from_quaternion(beta).T
        return L_NB @ wheel, L_NB @ assembly, L_NB @ G_s, L_NB @ sc.G_g

    h = 1e-5
    wp, ap, _, _ = momenta_N(flow(sc, x, h, gdd, Od))
    wm, am, _, _ = momenta_N(flow(sc, x, -h, gdd, Od))
    _, _, gs_N, gg_N = momenta_N(x)
    beta, w, g, gd, Om = lay.unpack(x)
    wd = body_acceleration(sc, w, g, gd, Om, gdd, Od, np.zeros(3))
    u_s, u_g = motor_torques(sc, w, g, gd, Om, wd, gdd, Od)
    np.testing.assert_allclose(np.sum(gs_N * (wp - wm), axis=0) / (2 * h), u_s, atol=1e-6)
    np.testing.assert_allclose(np.sum(gg_N * (ap - am), axis=0) / (2 * h), u_g, atol=1e-6)


def test_thesis_matrix_form_equals_euler_form():
    """tau = I_T omega_dot + omega~ I_T omega + B gdd + D_s gd + E Od + F Omega (thesis 3.12)."""
    rng = np.random.default_rng(16)
    sc = random_spacecraft(rng)
    beta, w, g, gd, Om = random_state(rng)
    gdd, Od, tau = rng.normal(size=4), rng.normal(size=4), rng.normal(size=3)
    wd = body_acceleration(sc, w, g, gd, Om, gdd, Od, tau)
    G_s, G_t = sc.spin_transverse_axes(g)
    I_T = sc.total_inertia(G_s, G_t)
    B = sc.G_g * sc.J_g
    E = G_s * sc.I_Ws
    dJ = sc.J_s - sc.J_t
    D_s = np.column_stack([
        sc.I_Ws[j] * Om[j] * G_t[:, j] + dJ[j] * (G_t[:, j] * (G_s[:, j] @ w) + G_s[:, j] * (G_t[:, j] @ w))
        + sc.J_g[j] * np.cross(w, sc.G_g[:, j]) for j in range(4)
    ])
    F = np.cross(w, E.T).T
    rhs = I_T @ wd + np.cross(w, I_T @ w) + B @ gdd + D_s @ gd + E @ Od + F @ Om
    np.testing.assert_allclose(rhs, tau, atol=1e-9)



def test_diagnostics_agree_with_the_separate_definitions():
    from vscmg.core.dynamics import diagnostics

    sc, lay, x, gdd, Od = _case(17)
    tau = np.random.default_rng(18).normal(size=3)
    d = diagnostics(sc, x, gdd, Od, tau)
    _, w, g, gd, Om = lay.unpack(x)
    wd = body_acceleration(sc, w, g, gd, Om, gdd, Od, tau)
    u_s, u_g = motor_torques(sc, w, g, gd, Om, wd, gdd, Od)
    np.testing.assert_allclose(d["omega_dot"], wd, rtol=1e-13)
    np.testing.assert_allclose(d["u_s"], u_s, rtol=1e-12)
    np.testing.assert_allclose(d["u_g"], u_g, rtol=1e-12)
    np.testing.assert_allclose(d["H_N"], angular_momentum_inertial(sc, x), rtol=1e-13)
    assert d["T_total"] == pytest.approx(kinetic_energy(sc, x), rel=1e-14)
    assert d["T_W"] == pytest.approx(wheel_energy(sc, Om), rel=1e-15)
    assert d["P_W"] == pytest.approx(wheel_power(sc, Om, Od), rel=1e-14)
    assert d["P_shaft"] == pytest.approx(shaft_power(u_s, u_g, gd, Om), rel=1e-12)


@pytest.mark.parametrize("n", [3, 4, 6])
def test_torques_of_known_accelerations_give_back_those_accelerations(n):
    """The torque-input form (docs/model.md §16) against the acceleration-input plant: the §5 torques of
    random accelerations, fed to torque_accelerations, reproduce them and §4's omega_dot."""
    rng = np.random.default_rng(160 + n)
    for _ in range(20):
        sc = random_spacecraft(rng, n)
        lay = StateLayout(n)
        x = lay.pack(*random_state(rng, n))
        _, w, g, gd, Om = lay.unpack(x)
        gdd, Od = rng.normal(scale=0.5, size=n), rng.normal(scale=20.0, size=n)
        tau = rng.normal(scale=10.0, size=3)
        wd = body_acceleration(sc, w, g, gd, Om, gdd, Od, tau)
        u_s, u_g = motor_torques(sc, w, g, gd, Om, wd, gdd, Od)
        wd2, gdd2, Od2 = torque_accelerations(sc, x, u_s, u_g, tau)
        np.testing.assert_allclose(wd2, wd, rtol=0, atol=1e-12 * (1.0 + np.abs(wd).max()))
        np.testing.assert_allclose(gdd2, gdd, rtol=0, atol=1e-10)
        np.testing.assert_allclose(Od2, Od, rtol=0, atol=1e-9)
        # the load torques: what the motors overcome besides their axis inertia
        u_s_load, u_g_load = load_torques(sc, x, wd)
        np.testing.assert_allclose(u_s, sc.I_Ws * Od + u_s_load, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(u_g, sc.J_g * gdd + u_g_load, rtol=1e-12, atol=1e-12)


def test_zero_torques_leave_a_gimbal_free_and_its_load_is_the_gyroscopic_reaction():
    """With u_g = 0 the gimbal accelerates under the wheel's gyroscopic reaction alone:
    J_g (gamma_ddot + g_g.omega_dot) = (J_s - J_t) w_s w_t + I_Ws Omega w_t (docs/model.md §5, u_g = 0)."""
    rng = np.random.default_rng(7)
    sc = random_spacecraft(rng, 4)
    lay = StateLayout(4)
    x = lay.pack(*random_state(rng, 4))
    _, w, g, gd, Om = lay.unpack(x)
    wd, gdd, Od = torque_accelerations(sc, x, np.zeros(4), np.zeros(4), np.zeros(3))
    G_s, G_t = sc.spin_transverse_axes(g)
    w_s, w_t = w @ G_s, w @ G_t
    np.testing.assert_allclose(sc.J_g * (gdd + wd @ sc.G_g), (sc.J_s - sc.J_t) * w_s * w_t + sc.I_Ws * Om * w_t,
                               rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(Od + wd @ G_s, -gd * w_t, rtol=1e-10, atol=1e-12)  # u_s = 0: no spin torque
