"""Disturbance models (docs/model.md §11) against closed forms."""

import math

import numpy as np
import pytest

from vscmg.core.attitude import dcm_from_quaternion
from vscmg.core.disturbances import (
    DISTURBANCES,
    DisturbanceInputs,
    DisturbanceSum,
    TorqueTable,
    WheelImbalance,
    gravity_gradient_torque,
)
from vscmg.core.errors import ParameterError
from vscmg.core.orbit import MU_EARTH
from vscmg.core.spacecraft import table_5_1_spacecraft

AXES = dict(offset=np.zeros(3), amplitude=np.zeros(3), frequency=np.zeros(3), phase=np.zeros(3))


def inputs(beta=(1.0, 0, 0, 0), r_N=(7.0e6, 0, 0), I_T=np.eye(3), n=4, Omega=None, gamma=None):
    return DisturbanceInputs(beta=np.array(beta, float), r_N=np.array(r_N, float), I_T=np.asarray(I_T, float),
                             gamma=np.zeros(n) if gamma is None else np.asarray(gamma, float),
                             Omega=np.zeros(n) if Omega is None else np.asarray(Omega, float))


def test_time_models():
    x = inputs()
    assert np.all(DISTURBANCES.create("none", {}).torque(5.0, 0.1, x) == 0.0)
    const = DISTURBANCES.create("constant", {**AXES, "offset": np.array([1.0, 2, 3])})
    np.testing.assert_array_equal(const.torque(7.0, 0.1, x), [1, 2, 3])
    sine = DISTURBANCES.create("sinusoidal", {**AXES, "offset": np.ones(3), "amplitude": np.array([2.0, 0, 0]),
                                              "frequency": np.array([0.25, 0, 0])})
    np.testing.assert_allclose(sine.torque(1.0, 0.1, x), [3.0, 1.0, 1.0])
    with pytest.raises(ParameterError, match="'frequency'"):
        DISTURBANCES.create("sinusoidal", {**AXES, "frequency": np.array([-1.0, 0, 0])})


def random_quaternion(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def test_gravity_gradient_matches_the_principal_axis_closed_form():
    """In principal axes: tau = 3 mu/r^3 [(I3-I2) c2 c3, (I1-I3) c3 c1, (I2-I1) c1 c2]."""
    rng = np.random.default_rng(1)
    principal = np.array([15053.0, 6510.0, 11122.0])
    for _ in range(20):
        R = dcm_from_quaternion(random_quaternion(rng))  # principal frame P -> B
        I_T = R @ np.diag(principal) @ R.T
        beta = random_quaternion(rng)
        r_N = rng.normal(size=3) * 7e6
        r = np.linalg.norm(r_N)
        c = R.T @ (dcm_from_quaternion(beta) @ r_N / r)  # unit position in P
        I1, I2, I3 = principal
        tau_P = 3 * MU_EARTH / r**3 * np.array([(I3 - I2) * c[1] * c[2], (I1 - I3) * c[2] * c[0],
                                                (I2 - I1) * c[0] * c[1]])
        np.testing.assert_allclose(gravity_gradient_torque(MU_EARTH, beta, r_N, I_T), R @ tau_P, rtol=1e-10,
                                   atol=1e-15)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_gravity_gradient_vanishes_with_a_principal_axis_along_r(axis):
    I_T = np.diag([15053.0, 6510.0, 11122.0])
    beta = np.array([1.0, 0, 0, 0])
    r_N = np.zeros(3)
    r_N[axis] = 7.1e6
    tau = DISTURBANCES.create("gravity_gradient", {"mu_earth": MU_EARTH}).torque(0.0, 0.1, inputs(beta, r_N, I_T))
    assert np.all(np.abs(tau) < 1e-18)
    with pytest.raises(ValueError, match="r_N"):
        gravity_gradient_torque(MU_EARTH, beta, np.zeros(3), I_T)


def imbalance(U_s=0.0, U_d=0.0, r_W=None, n=4):
    sc = table_5_1_spacecraft()
    params = {"U_s": np.full(n, U_s), "U_d": np.full(n, U_d), "theta_init": np.zeros(n),
              "r_W": np.zeros(3 * n) if r_W is None else np.ravel(r_W)}
    model = WheelImbalance(params, sc)
    model.reset(0.0)
    return model, sc


def test_dynamic_imbalance_torque_amplitude_and_frequency():
    """A wheel at constant Omega: |tau| = U_d Omega^2 (times sinc(Omega h/2) for the step mean),
    rotating at Omega / 2 pi in the plane normal to the spin axis."""
    U_d, Omega, h = 1e-5, 300.0, 1e-4
    model, sc = imbalance(U_d=U_d)
    speeds = np.array([Omega, 0.0, 0.0, 0.0])
    x = inputs(Omega=speeds)
    taus = []
    for k in range(20000):  # 2 s
        taus.append(model.torque(k * h, h, x))
        model.advance(k * h, h, x)
    taus = np.array(taus)
    sinc = math.sin(Omega * h / 2) / (Omega * h / 2)
    np.testing.assert_allclose(np.linalg.norm(taus, axis=1), U_d * Omega**2 * sinc, rtol=1e-9)
    g_s = sc.spin_transverse_axes(np.zeros(4))[0][:, 0]
    assert np.max(np.abs(taus @ g_s)) < 1e-12 * U_d * Omega**2  # normal to the spin axis
    spectrum = np.abs(np.fft.rfft(taus[:, np.argmax(np.abs(taus).max(axis=0))]))
    frequency = np.fft.rfftfreq(len(taus), h)[np.argmax(spectrum)]
    assert frequency == pytest.approx(Omega / (2 * math.pi), abs=1.0 / (len(taus) * h))


def test_step_mean_gives_the_exact_angular_impulse_at_a_coarse_step():
    U_d, Omega = 2e-5, 5000.0
    coarse, _ = imbalance(U_d=U_d)
    fine, _ = imbalance(U_d=U_d)
    x = inputs(Omega=np.full(4, Omega))
    impulse_coarse = coarse.torque(0.0, 0.1, x) * 0.1
    impulse_fine = np.zeros(3)
    for k in range(1000):
        impulse_fine += fine.torque(k * 1e-4, 1e-4, x) * 1e-4
        fine.advance(k * 1e-4, 1e-4, x)
    np.testing.assert_allclose(impulse_coarse, impulse_fine, rtol=1e-9, atol=1e-15)


def test_static_imbalance_acts_through_its_lever_arm():
    U_s, Omega = 1e-4, 200.0
    r_W = np.zeros((4, 3))
    r_W[0] = [1.0, 0.0, 0.0]
    model, _ = imbalance(U_s=U_s, r_W=r_W)
    tau = model.torque(0.0, 0.0, inputs(Omega=np.array([Omega, 0, 0, 0])))
    assert np.linalg.norm(tau) <= U_s * Omega**2 * 1.0 + 1e-15
    assert np.linalg.norm(tau) > 0.0 and abs(tau[0]) < 1e-15  # r_W x F is normal to r_W
    no_arm, _ = imbalance(U_s=U_s)
    assert np.all(no_arm.torque(0.0, 0.0, inputs(Omega=np.array([Omega, 0, 0, 0]))) == 0.0)


def test_torque_table(tmp_path):
    f = tmp_path / "tau.csv"
    f.write_text("time,tau_d[1],tau_d[2],tau_d[3]\n0,0,1,2\n10,1,1,0\n")
    table = TorqueTable.from_csv(str(f))
    np.testing.assert_allclose(table(5.0), [0.5, 1.0, 1.0])
    model = DISTURBANCES.create("table", {"table_data": table})
    np.testing.assert_allclose(model.torque(2.5, 0.1, inputs()), [0.25, 1.0, 1.5])
    with pytest.raises(ValueError, match="outside"):
        table(11.0)
    f.write_text("time,tau_d[1],tau_d[2]\n0,0,1\n10,1,1\n")
    with pytest.raises(ParameterError, match=r"'table'.*lacks the column\(s\) tau_d\[3\]"):
        TorqueTable.from_csv(str(f))


def test_models_add_up_and_duplicates_are_refused():
    x = inputs(I_T=np.diag([3.0, 2.0, 1.0]), r_N=(5e6, 5e6, 0.0))
    gg = DISTURBANCES.create("gravity_gradient", {"mu_earth": MU_EARTH})
    const = DISTURBANCES.create("constant", {**AXES, "offset": np.array([1.0, 0, 0])})
    total = DisturbanceSum([gg, const, DISTURBANCES.create("none", {})])
    np.testing.assert_allclose(total.torque(0.0, 0.1, x), gg.torque(0.0, 0.1, x) + [1.0, 0, 0])
    with pytest.raises(ParameterError, match="selected twice"):
        DisturbanceSum([const, const])
    sine = DISTURBANCES.create("sinusoidal", AXES)
    with pytest.raises(ParameterError, match="already adds 'offset'"):
        DisturbanceSum([const, sine])
