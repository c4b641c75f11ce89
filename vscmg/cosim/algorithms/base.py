"""The interface every master algorithm implements (see the package docstring)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import ClassVar, Protocol

from vscmg.cosim.exchange import Component
from vscmg.errors import ConfigurationError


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

    def exchange(self, first: bool, timed: bool, due: tuple[int, ...] | None = None) -> None:
        """The early inputs and outputs of the components ``due`` (indices in the visiting order;
        None: all) in the visiting order, then their late inputs; the others' outputs stay in the
        row as they were last read (held)."""

    def step(self, t: float, h: float, timed: bool, due: tuple[int, ...] | None = None) -> None:
        """fmi2DoStep(t, h) of the components ``due`` (None: all)."""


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

    def prepare(self, components: Sequence[str], multiples: Mapping[str, int], steps: int) -> None:
        """Before the start: the components in the visiting order, each one's communication step as
        a multiple of the base step (1 for all unless rates were given) and the run's steps.  A
        single-rate algorithm refuses other multiples."""
        slower = {name: m for name, m in multiples.items() if m != 1}
        if slower:
            listing = ", ".join(f"{name} every {m} steps" for name, m in slower.items())
            raise ConfigurationError(f"mode '{self.name}' steps every component at the base step; rates were given "
                                     f"({listing}): use mode 'multirate'")

    def exchange(self, point: Point, k: int, timed: bool) -> None:
        """The exchange at t_k: every component (the first point in Initialization Mode's split)."""
        point.exchange(k == 0, timed)

    def advance(self, point: Point, k: int, t: float, h: float, timed: bool) -> None:
        """The steps after the exchange at t_k = t: every component from t to t + h."""
        point.step(t, h, timed)
