"""The plain-float Controller kernel against the numpy form of the same equations."""

import numpy as np
import pytest

from vscmg.core.control import ControlGains
from vscmg.core.controller import controller_commands
from vscmg.core.controller_kernel import controller_kernel
from vscmg.core.scenarios import Table51
from vscmg.core.spacecraft import default_geometry, table_5_1_spacecraft
from vscmg.core.steering import SteeringGains


def unit(v):
    return v / np.linalg.norm(v)


@pytest.mark.parametrize("law", [1, 2])
@pytest.mark.parametrize("n", [3, 4, 6])
def test_kernel_equals_the_numpy_controller(law, n):
    rng = np.random.default_rng(10 * law + n)
    sc = table_5_1_spacecraft(*default_geometry(n))
    t51 = Table51()
    for trial in range(25):
        K = np.diag(rng.uniform(300, 2000, 3))
        gains = ControlGains(K, float(rng.uniform(10, 400)), law)
        steering = SteeringGains(W_s0=float(rng.uniform(1, 100)), W_g0=float(rng.uniform(0.5, 2)),
                                 mu=float(rng.uniform(0, 1e-3)), lam=float(rng.uniform(0.5, 2)))
        args = (unit(rng.normal(size=4)), rng.normal(scale=0.05, size=3), rng.uniform(-3, 3, n),
                rng.normal(scale=0.1, size=n), rng.uniform(4000, 7000, n), unit(rng.normal(size=4)),
                rng.normal(scale=1e-3, size=3), rng.normal(scale=1e-5, size=3), float(rng.uniform(-1500, 1500)))
        if trial == 0:  # the Table 5.1 start
            args = (t51.initial.beta, np.zeros(3), t51.initial.gamma if n == 4 else np.zeros(n), np.zeros(n),
                    np.resize(t51.initial.Omega, n), t51.beta_r, np.zeros(3), np.zeros(3), 1000.0)
        ref = controller_commands(sc, gains, steering, *args)
        fast = controller_kernel(sc, gains, steering, *args)
        np.testing.assert_allclose(fast.tau_r, ref.tau_r, rtol=1e-11, atol=1e-9)
        for name in ("gamma_ddot_c", "Omega_dot_c", "gamma_dot_d"):
            a, b = getattr(fast.steering, name), getattr(ref.steering, name)
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-11 * (1 + np.abs(b).max()), err_msg=name)
        assert fast.steering.delta == pytest.approx(ref.steering.delta, rel=1e-11)
        assert fast.steering.W_s == pytest.approx(ref.steering.W_s, rel=1e-11)
        assert fast.steering.robust == ref.steering.robust
        np.testing.assert_allclose(fast.error.beta_error, ref.error.beta_error, atol=1e-15)
        np.testing.assert_allclose(fast.error.omega_error, ref.error.omega_error, atol=1e-15)


def test_kernel_guards_like_the_numpy_form_at_rest_wheels():
    sc = table_5_1_spacecraft()
    gains, steering = ControlGains(np.eye(3) * 700, 35.0, 1), SteeringGains()
    args = (np.array([0.5, 0.5, 0.5, 0.5]), np.zeros(3), np.zeros(4), np.zeros(4), np.zeros(4),
            np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3), 100.0)
    ref, fast = controller_commands(sc, gains, steering, *args), controller_kernel(sc, gains, steering, *args)
    assert fast.steering.robust == ref.steering.robust
    np.testing.assert_allclose(fast.steering.gamma_dot_d, ref.steering.gamma_dot_d, rtol=1e-9, atol=1e-12)
