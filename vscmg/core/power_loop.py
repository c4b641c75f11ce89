"""Electrical power loop of the Controller: the wheels' drawn power tracks P_ref.

The steering law's null motion makes the wheels' *mechanical* power equal the power it is
given (docs/model.md §8).  Real drives draw more while charging and return less while discharging:
copper loss, friction and the work against the body's reaction.  The loop gives the steering
law the reference plus an integral correction on the measured electrical power P_meas [W]
(WheelMotors.P_elec; > 0 drawn from the bus)::

    P_cmd(t)     = P_ref(t) + x(t)
    x(t + h)     = clip(x(t) + (1 - exp(-lambda h)) (P_ref(t) - P_meas(t)), -x_max, x_max)

P_meas(t) is the power the motors draw over [t, t + h] for the commands of t, so P_cmd(t)
depends on x(t) only (no algebraic loop with the motors).  With P_meas = P_cmd + loss the
correction obeys x(k+1) - x* = exp(-lambda h) (x(k) - x*), x* = -loss: the drawn power's error
decays as exp(-lambda t) at any step h (the step gain 1 - exp(-lambda h) ~ lambda h for
lambda h << 1 never exceeds dead-beat), so a longer step cannot make the loop unstable.  The clip
(anti-windup) keeps x inside what the losses can plausibly be: near a singular configuration the
null motion cannot deliver the power at all, and an unbounded integrator would then wind up.
lambda = 0: no loop (P_cmd = P_ref, the thesis' feed-forward).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import ParameterError


@dataclass(frozen=True)
class PowerLoopGains:
    """Integral gain lambda [1/s] (0 = no loop) and the correction's bound x_max [W]."""

    gain: float = 0.0
    correction_max: float = 100.0

    def check(self) -> None:
        """ParameterError naming ``power_gain`` / ``power_correction_max`` when unusable."""
        if not (math.isfinite(self.gain) and self.gain >= 0.0):
            raise ParameterError("power_gain", f"must be finite and not negative; got {self.gain:g}")
        if not (math.isfinite(self.correction_max) and self.correction_max >= 0.0):
            raise ParameterError("power_correction_max", f"must be finite and not negative; got "
                                 f"{self.correction_max:g}")


class PowerLoop:
    """The loop's state x [W] (see the module docstring)."""

    def __init__(self, gains: PowerLoopGains):
        gains.check()
        self.gains = gains
        self.correction = 0.0

    @property
    def active(self) -> bool:
        return self.gains.gain > 0.0

    def reset(self) -> None:
        self.correction = 0.0

    def command(self, P_ref: float) -> float:
        """P_cmd [W] the steering law is given for the reference P_ref [W]."""
        return P_ref + self.correction

    def advance(self, P_ref: float, P_meas: float, h: float) -> None:
        """Integrate the error of the step [t, t + h] (P_ref, P_meas at t) [W]."""
        if not self.active:
            return
        x_max = self.gains.correction_max
        x = self.correction - math.expm1(-self.gains.gain * h) * (P_ref - P_meas)
        self.correction = min(max(x, -x_max), x_max)
