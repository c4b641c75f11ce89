"""The compiled kernels (kernels.c via native.py) against the Python kernels they transcribe."""

import numpy as np
import pytest

from vscmg.core import native
from vscmg.core.control import ControlGains
from vscmg.core.controller import controller_block
from vscmg.core.dynamics import (
    StateLayout,
    advance,
    advance_torque,
    diagnostics,
    state_derivative,
    torque_diagnostics,
)
from vscmg.core.integrator import DEFAULT_TOLERANCE, IntegrationError, dormand_prince
from vscmg.core.pointing import PointingSingularity, TargetPointing
from vscmg.core.scenarios import Table51, table_5_1_initial_state
from vscmg.core.spacecraft import default_geometry, table_5_1_spacecraft
from vscmg.core.steering import ROBUST_ATTITUDE, ROBUST_NONE, ROBUST_POWER, SteeringGains

PLANT_OUTPUTS = tuple(name for name, _ in native.INTERFACE.layouts["PLANT_OUTPUTS"].fields)
"""The Plant FMU's output order, which vscmg_plant_outputs writes (kernels.h)."""
TORQUE_PLANT_OUTPUTS = tuple(name for name, _ in native.INTERFACE.layouts["TORQUE_PLANT_OUTPUTS"].fields)
"""The TorquePlant FMU's output order, which vscmg_torque_plant_outputs writes (kernels.h)."""


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    path = native.build(tmp_path_factory.mktemp("kernels"), quiet=False)
    assert path is not None, "kernels.c did not compile: a C compiler (cc, gcc or clang) is needed for these tests"
    loaded = native.library(path)
    assert loaded is not None
    return loaded


def _close(a, b, rel):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = np.maximum(np.abs(b), 1.0)
    return float(np.max(np.abs(a - b) / scale)) <= rel


def _state(sc, rng):
    n = sc.n
    init = table_5_1_initial_state(n)
    beta = rng.normal(size=4)
    return StateLayout(n).pack(beta / np.linalg.norm(beta), rng.normal(size=3) * 0.05, rng.uniform(-np.pi, np.pi, n),
                               rng.normal(size=n) * 0.1, init.Omega * rng.uniform(0.5, 1.5, n))


def test_plant_step_and_outputs_equal_the_python_kernels(lib):
    sc = Table51().spacecraft
    n = sc.n
    rng = np.random.default_rng(11)
    for trial in range(20):
        x0 = _state(sc, rng)
        held = np.concatenate([rng.normal(size=n) * 0.01, rng.normal(size=n) * 0.5, rng.normal(size=3) * 0.01])
        x, out = x0.copy(), np.zeros(30 + 5 * n)
        kernel = native.PlantKernel(lib, sc, x, held, out)
        xp, hint = x0.copy(), None
        for _ in range(30):  # the hint carried between steps, as in a run
            xp, hint = advance(sc, xp, held[:n], held[n:2 * n], held[2 * n:], 0.1, DEFAULT_TOLERANCE, hint)
            assert kernel.step(0.1, DEFAULT_TOLERANCE, publish=True)
        # the same method and step-size rule: equal to round-off, far inside the 1e-12 tolerance
        assert _close(x, xp, 1e-13), (trial, np.max(np.abs(x - xp)))
        d = diagnostics(sc, xp, held[:n], held[n:2 * n], held[2 * n:])
        expected = np.concatenate([np.atleast_1d(d[name]) for name in PLANT_OUTPUTS])
        assert out.shape == expected.shape
        assert _close(out, expected, 1e-12), (trial, np.argmax(np.abs(out - expected)))
        published = out.copy()
        kernel.publish()  # the outputs alone, at the same state: what the step wrote
        assert np.array_equal(out, published)


@pytest.mark.slow
@pytest.mark.parametrize("n", [3, 4, 6])
def test_torque_plant_step_and_outputs_equal_the_python_kernels(lib, n):
    from vscmg.core.spacecraft import default_geometry, table_5_1_spacecraft

    sc = table_5_1_spacecraft(*default_geometry(n))
    rng = np.random.default_rng(20 + n)
    for trial in range(4):
        x0 = _state(sc, rng)
        x0[4:7] *= 0.1  # gyroscopic loads of 10-100 N m, as in the scenarios
        load = torque_diagnostics(sc, x0, np.zeros(n), np.zeros(n), np.zeros(3))
        # torques near the loads: gimbal accelerations of ~0.05 rad/s^2, as a servo would give
        u_g = load["u_g_load"] + sc.J_g * rng.normal(size=n) * 0.05
        held = np.concatenate([rng.normal(size=n) * 0.05, u_g, rng.normal(size=3) * 0.01])
        x, out = x0.copy(), np.zeros(30 + 7 * n)
        kernel = native.PlantKernel(lib, sc, x, held, out, torque=True)
        xp, hint = x0.copy(), None
        for _ in range(3):
            xp, hint = advance_torque(sc, xp, held[:n], held[n:2 * n], held[2 * n:], 0.1, DEFAULT_TOLERANCE, hint)
            assert kernel.step(0.1, DEFAULT_TOLERANCE, publish=True)
        # M omega_dot = r is solved by cofactors in C and by LU in numpy, so the two differ by round-off,
        # which the gimbal-wheel coupling amplifies from step to step (1e-13 after 10 steps here)
        assert _close(x, xp, 1e-10), (trial, np.argmax(np.abs(x - xp) / np.maximum(np.abs(xp), 1.0)))
        d = torque_diagnostics(sc, xp, held[:n], held[n:2 * n], held[2 * n:])
        expected = np.concatenate([np.atleast_1d(d[name]) for name in TORQUE_PLANT_OUTPUTS])
        assert out.shape == expected.shape
        assert _close(out, expected, 1e-10), (trial, np.argmax(np.abs(out - expected)))
        # the torques the accelerations need (§5) are the torques given
        assert _close(d["u_s"], held[:n], 1e-10) and _close(d["u_g"], held[n:2 * n], 1e-10)


def test_plant_step_makes_the_derivative_evaluations_of_the_python_integrator(lib):
    sc = Table51().spacecraft
    n = sc.n
    rng = np.random.default_rng(12)
    x0 = _state(sc, rng)
    held = np.concatenate([rng.normal(size=n) * 0.05, rng.normal(size=n), rng.normal(size=3) * 0.1])
    calls = []

    def f(z):
        calls.append(1)
        return state_derivative(sc, z, held[:n], held[n:2 * n], held[2 * n:])

    x = x0.copy()
    kernel = native.PlantKernel(lib, sc, x, held, np.zeros(30 + 5 * n))
    xp, hint = x0.copy(), None
    for _ in range(20):
        xp, hint, _ = dormand_prince(f, xp, 0.1, DEFAULT_TOLERANCE, hint)
        xp[0:4] /= np.linalg.norm(xp[0:4])
        kernel.step(0.1, DEFAULT_TOLERANCE)
    assert kernel.evaluations == len(calls) > 20 * 7  # these inputs need more than one sub-step a step


def test_plant_step_reports_a_diverging_state_as_the_python_kernel_does(lib):
    sc = Table51().spacecraft
    n = sc.n
    x0 = _state(sc, np.random.default_rng(3))
    held = np.concatenate([np.zeros(2 * n), [1e300, 0.0, 0.0]])  # omega overflows within the step
    with pytest.raises(IntegrationError) as python:
        advance(sc, x0.copy(), held[:n], held[n:2 * n], held[2 * n:], 0.1, DEFAULT_TOLERANCE)
    x = x0.copy()
    kernel = native.PlantKernel(lib, sc, x, held, np.zeros(30 + 5 * n))
    with pytest.raises(IntegrationError) as compiled:
        kernel.step(0.1, DEFAULT_TOLERANCE)
    assert str(compiled.value) == str(python.value)
    assert np.array_equal(x, x0)  # a failed step leaves the state as it was


def test_plant_kernel_refuses_buffers_of_the_wrong_size(lib):
    sc = Table51().spacecraft
    with pytest.raises(ValueError, match="buffer sizes"):
        native.PlantKernel(lib, sc, np.zeros(5), np.zeros(2 * sc.n + 3), np.zeros(30 + 5 * sc.n))


def _controller_inputs(rng, n, Omega_scale=1.0, omega_scale=1.0):
    return np.concatenate([rng.normal(size=4), rng.normal(size=3) * 0.01, rng.normal(size=3) * 1e-4,
                           [rng.normal() * 1000.0], rng.normal(size=4), rng.normal(size=3) * 0.05 * omega_scale,
                           rng.uniform(-3, 3, n), rng.normal(size=n) * 0.1, rng.uniform(500, 7000, n) * Omega_scale])


def _python_controller(sc, gains, steering, inp):
    n = sc.n
    return controller_block(sc, gains, steering, inp[11:15], inp[15:18], inp[18:18 + n], inp[18 + n:18 + 2 * n],
                            inp[18 + 2 * n:], inp[0:4], inp[4:7], inp[7:10], float(inp[10]))


@pytest.mark.parametrize("n", [3, 4, 6])
@pytest.mark.parametrize("law", [1, 2])
def test_controller_equals_the_numpy_reference(lib, law, n):
    """The compiled block against the numpy form (controller.controller_commands) for n = 3, 4, 6,
    every branch of the steering law taken: undamped; the power pivot damped (wheels at rest, power
    asked: the compiled block damps it too); the attitude Gram matrix damped (spin axes almost in
    one plane: the compiled block hands it back, CONTROL_GRAM_LOST, and the numpy form damps it; built
    for n = 4 and 6 by turning every spin axis to within 1e-5 rad of the x-y plane, which the three-axis
    cluster's z-gimbal cannot leave)."""
    t51 = Table51()
    sc = table_5_1_spacecraft(*default_geometry(n))
    gains = ControlGains(K=t51.K, k=t51.k, law=law)
    steering = SteeringGains(W_s0=t51.W_s0, W_g0=t51.W_g0, mu=t51.mu, lam=t51.lam)
    layouts = native.INTERFACE.layouts
    inputs, outputs = np.zeros(layouts["CONTROLLER_INPUTS"].size(n)), np.zeros(layouts["CONTROLLER_OUTPUTS"].size(n))
    gamma = layouts["CONTROLLER_INPUTS"].slices(n)["gamma_m"]
    kernel = native.ControllerKernel(lib, sc, gains, steering, inputs, outputs)
    rng = np.random.default_rng(20 + law + 10 * n)
    compiled, reference = set(), set()
    for trial in range(303):
        if trial < 300:
            inputs[:] = _controller_inputs(rng, n)
        else:  # wheels and body at rest (no power can be exchanged); then spin axes within ~1e-5 rad of a plane
            inputs[:] = _controller_inputs(rng, n, Omega_scale=0.0, omega_scale=0.0)
            inputs[4:10] = 0.0
            if trial > 300:
                inputs[gamma] = np.arctan2(-sc.G_s0[2], sc.G_t0[2]) + 1e-5 * rng.normal(size=n)
        status, robust = kernel.compute()
        r = _python_controller(sc, gains, steering, inputs)
        reference.add(r.steering.robust)
        if status == native.CONTROL_GRAM_LOST:  # handed back: the numpy form answers
            continue
        s, e = r.steering, r.error
        expected = np.concatenate([s.gamma_ddot_c, s.Omega_dot_c, s.gamma_dot_d, r.tau_r, (s.delta, s.W_s),
                                   e.beta_error, e.omega_error])
        assert status == native.CONTROL_OK and robust == s.robust, (trial, status, robust, s.robust)
        compiled.add(robust)
        # relative to the largest element of its kind; delta = sqrt(lambda_min(C1 C1^T)) from the closed-form
        # eigenvalues (C) and LAPACK (numpy) differ by ~ eps cond(C1 C1^T), up to 1e5 here: 1e-9
        assert _close(outputs, expected, 1e-9), (trial, np.argmax(np.abs(outputs - expected)))
    assert {ROBUST_NONE, ROBUST_POWER} <= compiled, compiled
    assert n == 3 or any(f & ROBUST_ATTITUDE for f in reference), reference


def test_controller_hands_the_degenerate_cases_back(lib):
    t51 = Table51()
    sc, n = t51.spacecraft, t51.spacecraft.n
    gains = ControlGains(K=t51.K, k=t51.k, law=1)
    steering = SteeringGains(W_s0=t51.W_s0, W_g0=t51.W_g0, mu=t51.mu, lam=t51.lam)
    inputs, outputs = np.zeros(18 + 3 * n), np.full(3 * n + 12, 7.0)
    kernel = native.ControllerKernel(lib, sc, gains, steering, inputs, outputs)
    inputs[:] = _controller_inputs(np.random.default_rng(5), n)
    inputs[11:15] = 1e-4  # |beta_m| below MIN_QUATERNION_NORM: no attitude
    assert kernel.compute()[0] == native.CONTROL_NO_ATTITUDE
    assert _python_controller(sc, gains, steering, inputs) is None
    # wheels, body and reference at rest (D = 0) and every spin axis in the B x-y plane (E of rank 2):
    # C1 C1^T is singular, its smallest eigenvalue is round-off
    inputs[:] = _controller_inputs(np.random.default_rng(6), n, Omega_scale=0.0, omega_scale=0.0)
    inputs[4:10] = 0.0
    inputs[18:18 + n] = np.arctan2(-sc.G_s0[2], sc.G_t0[2])  # g_s,j . z = 0
    assert kernel.compute()[0] == native.CONTROL_GRAM_LOST
    assert np.all(outputs == 7.0)  # nothing written: the caller takes the Python kernel's SVD path
    assert _python_controller(sc, gains, steering, inputs) is not None


def test_library_is_none_when_absent_or_disabled(lib, tmp_path, monkeypatch):
    assert native.library(tmp_path / "missing.so") is None
    monkeypatch.setenv(native.DISABLE_VARIABLE, "0")
    assert native.library() is None


def test_pointing_equals_the_python_reference_over_an_orbit(lib):
    from vscmg.core.orbit import (
        CAPE_CANAVERAL,
        EARTH_RATE,
        IRIDIUM_ELEMENTS,
        IRIDIUM_EPOCH,
        KeplerOrbit,
        julian_date,
        sun_direction,
    )

    orbit = KeplerOrbit(**IRIDIUM_ELEMENTS)
    python = TargetPointing(orbit, np.array(CAPE_CANAVERAL), EARTH_RATE, sun_direction(julian_date(IRIDIUM_EPOCH)))
    compiled = native.CompiledPointing(lib, python)
    for t in np.random.default_rng(8).uniform(0.0, orbit.period, 2000):
        for ours, theirs in zip(compiled(t), python(t), strict=True):  # beta_r, omega_r, omega_r_dot
            assert np.max(np.abs(ours - theirs)) <= 1e-13 * np.max(np.abs(theirs)), t
        r = compiled.position(t)
        assert np.max(np.abs(r - orbit.state(t)[0])) <= 1e-15 * np.linalg.norm(r)
    assert np.array_equal(compiled.position(-1.0), orbit.state(-1.0)[0])  # not the last call's t: Python's


def test_pointing_reports_the_sun_on_the_line_of_sight_as_the_python_reference(lib):
    from vscmg.core.orbit import CAPE_CANAVERAL, EARTH_RATE, IRIDIUM_ELEMENTS, KeplerOrbit, rotating_target

    orbit = KeplerOrbit(**IRIDIUM_ELEMENTS)
    r, _, _ = orbit.state(100.0)
    target, _, _ = rotating_target(np.array(CAPE_CANAVERAL), EARTH_RATE, 100.0)
    python = TargetPointing(orbit, np.array(CAPE_CANAVERAL), EARTH_RATE, (target - r) / np.linalg.norm(target - r))
    with pytest.raises(PointingSingularity) as theirs:
        python(100.0)
    with pytest.raises(PointingSingularity) as ours:
        native.CompiledPointing(lib, python)(100.0)
    assert str(ours.value) == str(theirs.value)


@pytest.mark.slow
def test_torque_plant_conserves_momentum_and_its_energy_rate_is_the_shaft_power(lib):
    """With tau_d = 0 the inertial momentum stays (250 s of held motor torques); with tau_d the
    total kinetic energy changes at sum u_s Omega + u_g gamma_dot + omega.tau_d (docs/model.md §6, §16)."""
    from vscmg.core.dynamics import angular_momentum_inertial, kinetic_energy

    sc = Table51().spacecraft
    n = sc.n
    x0 = table_5_1_initial_state(n).vector()
    held = np.concatenate([np.full(n, 0.05), np.array([0.02, -0.01, 0.015, -0.02]), np.zeros(3)])
    x, out = x0.copy(), np.zeros(30 + 7 * n)
    kernel = native.PlantKernel(lib, sc, x, held, out, torque=True)
    H0 = angular_momentum_inertial(sc, x0)
    drift = 0.0
    for _ in range(2500):
        assert kernel.step(0.1, DEFAULT_TOLERANCE)
        drift = max(drift, float(np.linalg.norm(angular_momentum_inertial(sc, x) - H0)))
    assert drift <= 1e-12 * np.linalg.norm(H0), drift
    assert np.max(np.abs(x[7 + n:7 + 2 * n])) > 1e-3  # the gimbals moved under their torques
    # energy rate, by a central difference of the independent body-by-body kinetic energy
    tau = np.array([0.3, -0.2, 0.1])
    held = np.concatenate([held[:2 * n], tau])
    d = torque_diagnostics(sc, x, held[:n], held[n:2 * n], tau)
    dt = 1e-4
    ahead, _ = advance_torque(sc, x, held[:n], held[n:2 * n], tau, dt, 1e-13)
    behind, _ = advance_torque(sc, x, held[:n], held[n:2 * n], tau, -dt, 1e-13)
    rate = (kinetic_energy(sc, ahead) - kinetic_energy(sc, behind)) / (2 * dt)
    expected = d["P_shaft"] + float(x[4:7] @ tau)
    assert rate == pytest.approx(expected, rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("rate", [0.0, 3e-5, 0.02, 2.0])
def test_mekf_propagation_equals_the_python_estimator(lib, rate):
    """Attitude and covariance over 200 steps of 1 ms and one of 0.1 s, at rates whose w h lies
    below, near and above the series' switch (1e-4), with updates between."""
    from vscmg.core.estimator import AttitudeEstimator

    rng = np.random.default_rng(7)
    settings = dict(sigma_v=2e-5, sigma_u=3e-9, sigma_st=np.array([3e-5, 3e-5, 2e-4]))
    python, compiled = AttitudeEstimator(**settings), AttitudeEstimator(**settings)
    beta0 = rng.normal(size=4)
    python.initialise(beta0, bias=np.array([1e-6, -2e-6, 5e-7]))
    compiled.initialise(beta0, bias=np.array([1e-6, -2e-6, 5e-7]))
    python.P[:], compiled.P[:] = 0.0, 0.0  # perfect knowledge: the first step's P is the noise Q alone
    for k in range(201):
        omega_m = rate * np.array([0.3, -0.5, 0.81]) + rng.normal(0.0, 1e-6, 3)
        h = 0.1 if k == 200 else 1e-3
        python.propagate(omega_m, h)
        native.mekf_propagate(lib, compiled, omega_m, h)
        scale = np.sqrt(np.outer(np.diag(python.P), np.diag(python.P)))  # each element against its variances
        assert _close(compiled.beta, python.beta, 1e-13), k
        assert np.max(np.abs(compiled.P - python.P) / scale) <= 1e-12, k
        if k % 50 == 49:
            beta_m = python.beta + rng.normal(0.0, 1e-5, 4)
            python.update(beta_m)
            compiled.update(beta_m)
    assert np.allclose(compiled.P, compiled.P.T, rtol=0.0, atol=1e-15 * np.max(np.abs(compiled.P)))
