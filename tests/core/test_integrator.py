"""The plant integrator: Dormand-Prince 5(4) with error control."""

import numpy as np
import pytest

from vscmg.core.dynamics import advance, angular_momentum_inertial
from vscmg.core.integrator import IntegrationError, dormand_prince
from vscmg.core.scenarios import Table51


def test_harmonic_oscillator_to_the_tolerance():
    f = lambda x: np.array([x[1], -x[0]])  # noqa: E731
    x, hint, steps = dormand_prince(f, np.array([1.0, 0.0]), 10.0, tol=1e-12)
    np.testing.assert_allclose(x, [np.cos(10.0), -np.sin(10.0)], atol=1e-10)
    assert steps > 10 and hint > 0.0
    back, _, _ = dormand_prince(f, x, -10.0, tol=1e-12)  # backwards in time
    np.testing.assert_allclose(back, [1.0, 0.0], atol=1e-10)


def test_the_hint_makes_smooth_steps_single():
    f = lambda x: -0.01 * x  # noqa: E731
    x, hint, steps = dormand_prince(f, np.ones(3), 0.1, tol=1e-12)
    assert steps == 1 and hint >= 0.1
    np.testing.assert_allclose(x, np.exp(-0.001), rtol=1e-14)


def test_a_diverging_solution_is_reported_naming_the_step():
    """x' = 1/(1 - x) reaches its pole at t = 0.5: the step cannot be completed.  Whether the
    state overflows first or the sub-step size collapses first depends on the last bits of the
    rounding near the pole, so only what must hold everywhere is asserted: an IntegrationError
    that names the step, after a bounded amount of work."""
    calls = []

    def f(x):
        calls.append(1)
        return 1.0 / (1.0 - x)

    with np.errstate(divide="ignore", invalid="ignore"), pytest.raises(IntegrationError, match="step of 2 s"):
        dormand_prince(f, np.array([0.0]), 2.0, tol=1e-12, max_substeps=5000)
    assert len(calls) <= 1 + 6 * 5001


def test_a_non_finite_derivative_is_reported_as_such():
    """A derivative that is not finite anywhere leaves nothing to refine: the message says so."""
    with pytest.raises(IntegrationError, match="non-finite.*step of 0.5 s"):
        dormand_prince(lambda x: np.full_like(x, np.inf), np.array([1.0, 2.0]), 0.5, tol=1e-12)


def test_a_collapsing_step_size_is_reported():
    """A stiff problem (time constant 1e-9 s) needs far more sub-steps than the budget allows."""
    with pytest.raises(IntegrationError, match="more than 2000 sub-steps in a step of 1 s"):
        dormand_prince(lambda x: -1e9 * x, np.array([1.0]), 1.0, tol=1e-12, max_substeps=2000)


@pytest.mark.slow
def test_free_nutation_keeps_inertial_momentum_within_budget():
    """Open loop, a 0.01 rad/s body rate across the 7600 N m s of wheel momentum nutates at ~1 rad/s:
    the error control refines the 0.1 s steps so that H_N still drifts < 1e-10 over 1000 s."""
    t51 = Table51()
    sc = t51.spacecraft
    x = t51.initial.vector()
    x[4], x[12] = 0.01, 0.05  # omega_1 and gamma_dot_2
    zero = np.zeros(4)
    H0 = angular_momentum_inertial(sc, x)
    hint, worst = None, 0.0
    for k in range(10000):
        x, hint = advance(sc, x, zero, zero, np.zeros(3), 0.1, 1e-12, hint)
        if k % 50 == 0:
            worst = max(worst, np.linalg.norm(angular_momentum_inertial(sc, x) - H0))
    assert worst / np.linalg.norm(H0) < 1e-10
    assert hint < 0.1  # the nutation did force sub-steps
