import numpy as np
import pytest

from vscmg.core.dynamics import angular_momentum_inertial
from vscmg.core.errors import ParameterError
from vscmg.core.scenarios import Table51
from vscmg.core.spacecraft import (
    Spacecraft,
    default_geometry,
    pyramid_geometry,
    table_5_1_spacecraft,
    three_axis_geometry,
)

from .helpers import random_spacecraft


def test_table_5_1_momentum_magnitude():
    t51 = Table51()
    H = angular_momentum_inertial(t51.spacecraft, t51.initial.vector())
    assert np.linalg.norm(H) == pytest.approx(7646.6, abs=0.1)


@pytest.mark.parametrize("n", [3, 4, 5, 6])
def test_default_geometries_are_orthonormal(n):
    g_g, g_s0 = default_geometry(n)
    sc = table_5_1_spacecraft(g_g, g_s0)
    assert sc.n == n
    for j in range(n):
        frame = np.column_stack([sc.G_s0[:, j], sc.G_t0[:, j], sc.G_g[:, j]])
        np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-15)
        assert np.linalg.det(frame) == pytest.approx(1.0)


def test_pyramid_matches_spec_table():
    g_g, g_s0 = pyramid_geometry()
    c, s = np.cos(np.radians(54.75)), np.sin(np.radians(54.75))
    np.testing.assert_allclose(g_g[2], [0, c, s])
    np.testing.assert_allclose(g_s0[3], [-1, 0, 0])
    g_g3, g_s03 = three_axis_geometry()
    np.testing.assert_allclose(g_s03, [[0, 1, 0], [0, 0, 1], [1, 0, 0]])


def test_gimbal_frame_relations():
    sc = table_5_1_spacecraft()
    gamma = np.array([0.3, -1.2, 2.0, 0.0])
    G_s, G_t = sc.spin_transverse_axes(gamma)
    np.testing.assert_allclose(np.cross(sc.G_g.T, G_s.T).T, G_t, atol=1e-15)
    h = 1e-6
    G_s2, _ = sc.spin_transverse_axes(gamma + h)
    G_s1, _ = sc.spin_transverse_axes(gamma - h)
    np.testing.assert_allclose((G_s2 - G_s1) / (2 * h), G_t, atol=1e-9)  # dg_s/dgamma = g_t


def test_inertia_rate_is_the_derivative_of_total_inertia():
    rng = np.random.default_rng(5)
    sc = random_spacecraft(rng)
    gamma, gamma_dot = rng.uniform(-3, 3, 4), rng.normal(size=4)
    h = 1e-4  # the units' part is O(1) kg m^2; subtract the constant I_sc to keep round-off small
    I_plus = sc.total_inertia(*sc.spin_transverse_axes(gamma + h * gamma_dot)) - sc.I_sc
    I_minus = sc.total_inertia(*sc.spin_transverse_axes(gamma - h * gamma_dot)) - sc.I_sc
    np.testing.assert_allclose(
        (I_plus - I_minus) / (2 * h), sc.inertia_rate(*sc.spin_transverse_axes(gamma), gamma_dot), atol=1e-7
    )


def _kwargs(**override):
    g_g, g_s0 = pyramid_geometry()
    base = dict(g_g=g_g, g_s0=g_s0, I_sc=np.diag([1.0, 2.0, 3.0]), I_Ws=np.full(4, 0.7), I_Wt=np.full(4, 0.2),
                I_Wg=np.full(4, 0.2), I_Gs=np.full(4, 0.1), I_Gt=np.full(4, 0.1), I_Gg=np.full(4, 0.1))
    base.update(override)
    return base


@pytest.mark.parametrize(
    "override, pattern",
    [
        (dict(g_g=pyramid_geometry()[0] * 1.01), r"g_g\[1,1\.\.3\].*unit vector"),
        (dict(g_s0=np.array([[0, 1, 0], [0, -1, 0], [1, 0, 0], [0, 0, 1.0]])), r"g_s0\[4,1\.\.3\].*perpendicular"),
        (dict(I_sc=np.diag([1.0, -2.0, 3.0])), r"I_sc.*positive definite"),
        (dict(I_sc=np.array([[1.0, 0.5, 0], [0, 2, 0], [0, 0, 3]])), r"I_sc.*symmetric"),
        (dict(I_Ws=np.full(3, 0.7)), r"I_Ws.*one value per unit \(n = 4\)"),
        (dict(I_Wt=np.array([0.2, 0.2, 0.0, 0.2])), r"I_Wt\[3\].*positive"),
        (dict(I_Gg=np.array([0.1, -0.1, 0.1, 0.1])), r"I_Gg\[2\].*not be negative"),
        (dict(g_g=np.eye(3)[:2], g_s0=np.eye(3)[1:]), r"at least 3 VSCMGs"),
        (dict(g_s0=np.ones((3, 3))), r"g_s0.*shape \(4, 3\)"),
    ],
)
def test_bad_parameters_name_the_variable_and_rule(override, pattern):
    with pytest.raises(ParameterError, match=pattern):
        Spacecraft(**_kwargs(**override))


def test_massless_gimbal_structure_is_allowed():
    sc = Spacecraft(**_kwargs(I_Gs=np.zeros(4), I_Gt=np.zeros(4), I_Gg=np.zeros(4)))
    np.testing.assert_allclose(sc.J_s, 0.7)
