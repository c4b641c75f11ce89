"""The Controller's electrical power loop (core/power_loop.py) against its closed form."""

import math

import pytest

from vscmg.core.errors import ParameterError
from vscmg.core.power_loop import PowerLoop, PowerLoopGains


def _run(loop: PowerLoop, P_ref: float, loss: float, h: float, steps: int) -> list[float]:
    """Drives whose drawn power is what they are given plus a constant loss [W]."""
    drawn = []
    for _ in range(steps):
        P_meas = loop.command(P_ref) + loss
        drawn.append(P_meas)
        loop.advance(P_ref, P_meas, h)
    return drawn


def test_without_gain_the_steering_law_gets_the_reference():
    loop = PowerLoop(PowerLoopGains(gain=0.0))
    assert _run(loop, 1000.0, 40.0, 1e-3, 50)[-1] == 1040.0
    assert loop.command(-500.0) == -500.0


@pytest.mark.parametrize("gain, h", [(100.0, 1e-3), (10.0, 0.1), (1500.0, 1e-3), (100.0, 0.1)])
def test_the_drawn_power_error_decays_as_exp_minus_lambda_t_at_any_step(gain, h):
    """x(k) = -L (1 - exp(-lambda h k)): the drawn power's error L exp(-lambda t_k), also where
    lambda h is far above 2 (a forward-Euler integrator would diverge there)."""
    loop = PowerLoop(PowerLoopGains(gain=gain, correction_max=1e3))
    loss = 40.0
    drawn = _run(loop, 1000.0, loss, h, 30)
    for k, P in enumerate(drawn):
        assert P - 1000.0 == pytest.approx(loss * math.exp(-gain * h * k), rel=1e-9, abs=1e-9)


def test_the_correction_stops_at_its_bound():
    """A loss the loop may not make up (a singular configuration): no wind-up past x_max."""
    loop = PowerLoop(PowerLoopGains(gain=100.0, correction_max=100.0))
    drawn = _run(loop, 1000.0, 500.0, 1e-3, 200)
    assert loop.correction == -100.0
    assert drawn[-1] == pytest.approx(1400.0)
    _run(loop, 1000.0, 40.0, 1e-3, 200)  # the loss falls back: the loop recovers at once
    assert loop.correction == pytest.approx(-40.0, abs=1e-6)


@pytest.mark.parametrize("gains, name", [
    (PowerLoopGains(gain=-1.0), "power_gain"),
    (PowerLoopGains(gain=float("nan")), "power_gain"),
    (PowerLoopGains(gain=1.0, correction_max=-1.0), "power_correction_max"),
])
def test_unusable_gains_name_the_parameter(gains, name):
    with pytest.raises(ParameterError, match=name):
        gains.check()
