"""Jacobi exchange: every input is set from the outputs as they were read right after the
previous step, i.e. without re-evaluating feedthrough at t_k (one step of delay per feedthrough
block), as hosts that step every FMU at once do.  The inputs at t0 are consistent: in
Initialization Mode the exchange is repeated to a fixed point, as libcosim and ecos do, so that an
output whose initial value follows inputs set after it was read (the Plant's power and torques at
t0, fed back through the PowerSystem) is read again (at most one pass per component).  fmpy's
``simulate_ssp`` starts its connections at zero instead."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from vscmg.cosim.algorithms.base import Algorithm, InputPlan
from vscmg.cosim.exchange import Component


class Jacobi(Algorithm):
    name = "jacobi"
    summary = "Jacobi exchange: every input from the previous step's outputs"
    feedthrough_delay = 1

    def split(self, component: Component) -> InputPlan:
        return InputPlan([], list(component.early_inputs) + list(component.late_inputs))

    def start(self, exchange: Callable[[], None], snapshot: Callable[[], object], components: int) -> None:
        exchange()
        for _ in range(components):
            before = snapshot()
            exchange()
            if np.array_equal(before, snapshot()):
                break
