"""Real-time pacing of a run: each communication point waits for its time on the wall clock, so
that an FMU bridging to hardware or another process (hardware in the loop) sees the simulated time
pass as real time does, scaled by ``factor`` (2: twice as fast as real time).

The point t_k is due at ``wall0 + (t_k - t0) / factor``.  A point reached before it is due waits
(sleeps, then spins the last ``SPIN`` seconds for precision); one reached after it is an overrun:
the run has fallen behind by the lateness, and does not try to catch up by skipping work (the
next points are due on the same schedule, so a run that stays behind keeps overrunning).  The
lateness of every point (0 for one on time) gives the jitter's percentiles.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from vscmg.errors import ConfigurationError

SPIN = 0.002
"""Seconds before a point is due that the pacer stops sleeping and spins (a sleep overshoots by
up to a scheduler tick)."""
LATE = 1e-3
"""Lateness [s] from which a point counts as an overrun (below it: jitter)."""


class Pacer:
    """Waits for each point's time; ``summary()`` gives the overruns and the jitter."""

    def __init__(self, factor: float, points: int, on_overrun: Callable[[float, float], None] | None = None,
                 clock: Callable[[], float] = time.perf_counter):
        try:
            factor = float(factor)
        except (TypeError, ValueError):
            raise ConfigurationError(f"--real-time must be a positive factor of real time, got {factor!r}") from None
        if not (math.isfinite(factor) and factor > 0.0):
            raise ConfigurationError(f"--real-time must be a positive factor of real time, got {factor:g}")
        self.factor, self.clock, self.on_overrun = factor, clock, on_overrun
        self.lateness = np.zeros(points)
        self.count = 0
        self.overruns = 0
        self.first_overrun: float | None = None
        self._wall0: float | None = None
        self._t0 = 0.0
        self._last = 0.0

    def wait(self, t: float) -> None:
        """Return when the point at simulated time ``t`` [s] is due (at once, the first time)."""
        clock = self.clock
        if self._wall0 is None:
            self._wall0, self._t0 = clock(), t
        due = self._wall0 + (t - self._t0) / self.factor
        now = clock()
        if now < due:
            if due - now > SPIN:
                time.sleep(due - now - SPIN)
            while (now := clock()) < due:
                pass
        late = now - due  # when the point is released: a few microseconds on time, more when behind
        self._last = now
        if self.count < len(self.lateness):
            self.lateness[self.count] = late
        self.count += 1
        if late >= LATE:
            self.overruns += 1
            if self.first_overrun is None:
                self.first_overrun = t
                if self.on_overrun is not None:
                    self.on_overrun(t, late)

    def summary(self) -> dict:
        """Factor, points, the wall-clock span from the first point to the last [s], overruns
        (count, worst lateness [s], the first one's time) and the lateness' percentiles p50 and p99
        [s] (the jitter: how late a point is released)."""
        late = self.lateness[:min(self.count, len(self.lateness))]
        return {
            "factor": self.factor, "points": self.count,
            "wall_span_s": self._last - self._wall0 if self._wall0 is not None else 0.0,
            "overruns": self.overruns,
            "worst_lateness_s": float(late.max()) if len(late) else 0.0,
            "first_overrun_time_s": self.first_overrun,
            "jitter_p50_s": float(np.percentile(late, 50)) if len(late) else 0.0,
            "jitter_p99_s": float(np.percentile(late, 99)) if len(late) else 0.0,
        }
