"""The interface every master algorithm implements (see the package docstring)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar, Protocol

from vscmg.cosim.exchange import Component


@dataclass(frozen=True)
class InputPlan:
    """One component's inputs for a run: ``early`` are set before its outputs are read at a
    point, ``late`` once every component's outputs are read; each (input, (source, output))."""

    early: list[tuple[str, tuple[str, str]]]
    late: list[tuple[str, tuple[str, str]]]


def propagating_split(component: Component) -> InputPlan:
    """The inputs whose sources are visited earlier are set before the outputs are read (feedthrough
    propagated); the others after."""
    return InputPlan(list(component.early_inputs), list(component.late_inputs))


class Point(Protocol):
    """What an algorithm drives at a communication point (vscmg.cosim.master's exchanger)."""

    def exchange(self, first: bool, timed: bool) -> None:
        """Every component's early inputs and outputs in the visiting order, then the late inputs."""

    def step(self, t: float, h: float, timed: bool, due: Sequence[int] | None = None) -> None:
        """fmi2DoStep(t, h) of the components ``due`` (indices in the visiting order; None: all)."""


class Algorithm:
    """A master algorithm; the defaults are those of feedthrough propagation."""

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    """One line for ``vscmg run --help`` and the README."""
    feedthrough_delay: ClassVar[int] = 0
    """Steps each direct-feedthrough block adds between its input and its output's effect on the
    next block (0: the output at t_k follows the input at t_k)."""

    def split(self, component: Component) -> InputPlan:
        """Which of the component's inputs are set before its outputs are read at t_k (``early``:
        the master found their sources earlier in the visiting order) and which after."""
        return propagating_split(component)

    def start(self, exchange: Callable[[], None], snapshot: Callable[[], object],
              components: int) -> None:
        """The exchange at the start time in Initialization Mode (every FMU leaves it afterwards):
        once, in the visiting order; ``snapshot()`` returns a copy of what was read, to compare
        passes; ``components``: how many there are."""
        exchange()

    def consistent_start(self) -> bool:
        """Whether the start's exchange uses the propagating split (``split`` of Propagate) even
        where this algorithm's own split differs (hosts that step all FMUs at once still make the
        inputs at t0 consistent in Initialization Mode)."""
        return True

    def advance(self, point: Point, k: int, t: float, h: float, timed: bool) -> None:
        """The steps after the exchange at t_k = t: every component from t to t + h."""
        point.step(t, h, timed)
