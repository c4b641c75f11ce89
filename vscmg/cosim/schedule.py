"""When each block is visited and stepped: the communication grid, the feedthrough order of the
components (algebraic loops refused), the visiting order, and the delay from the power command
to the plant's power."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from vscmg.cosim.exchange import Component
from vscmg.errors import AlgebraicLoopError, ConfigurationError

MAX_STEPS = 10**9
"""Most communication steps in one run (10^9 steps of the workbench take days)."""
Sources = Mapping[tuple[str, str], tuple[str, str]]
"""(destination component, input) -> (source component, output), one entry per connection."""


@dataclass(frozen=True)
class Grid:
    """The communication grid of a run: t_k = start + k step, k = 0 .. steps; rows every ``every``."""

    start: float
    stop: float
    step: float
    steps: int
    every: int

    @property
    def rows(self) -> int:
        """Recorded rows: every ``every``-th point and the final point."""
        return self.steps // self.every + 1 + (1 if self.steps % self.every else 0)


def experiment_grid(start: float, stop: float | None, step: float | None,
                    output_interval: float | None = None) -> Grid:
    """Check the experiment settings (one place for every front end) and return the grid."""
    def number(name, value):
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ConfigurationError(f"{name} must be a number of seconds, got {value!r}") from None
        if not math.isfinite(value):
            raise ConfigurationError(f"{name} must be finite, got {value:g}")
        return value

    if stop is None or step is None:
        raise ConfigurationError("stop time and step must be given (the SSP has no defaults)")
    start, stop, step = number("start time", start), number("stop time", stop), number("step", step)
    if step <= 0.0:
        raise ConfigurationError(f"step must be positive, got {step:g}")
    if stop <= start:
        raise ConfigurationError(f"stop time {stop:g} must be after the start time {start:g}")
    ratio = (stop - start) / step
    if ratio > MAX_STEPS:
        raise ConfigurationError(f"a step of {step:g} s from {start:g} to {stop:g} s is {ratio:.3g} communication "
                                 f"steps; at most {MAX_STEPS:.0e} are supported")
    steps = int(round(ratio))
    if abs(start + steps * step - stop) > 1e-9 * max(1.0, abs(stop)):
        raise ConfigurationError(f"stop time {stop:g} is not a whole number of steps of {step:g}")
    if start + step == start or stop - step == stop:
        raise ConfigurationError(f"step {step:g} s is below the resolution of the times {start:g} .. {stop:g} s")
    every = 1
    if output_interval is not None:
        interval = number("output interval", output_interval)
        every = int(round(interval / step)) if interval > 0 else 0
        if every < 1 or abs(every * step - interval) > 1e-9 * interval:
            raise ConfigurationError(
                f"output interval {interval:g} must be a positive multiple of the step {step:g}")
    return Grid(start, stop, step, steps, every)


def feedthrough_order(components: Mapping[str, Component], sources: Sources) -> list[str]:
    """Component order for propagation: each after the sources of its feedthrough inputs;
    AlgebraicLoopError on a feedthrough cycle (``sources``: (component, input) -> (component,
    output), one entry per connection)."""
    # variable-level graph: (comp, output) -> outputs depending on it through a connection
    deps: dict[tuple[str, str], set[tuple[str, str]]] = {}
    for name, comp in components.items():
        for out, inputs in comp.dependencies.items():
            node = (name, out)
            deps.setdefault(node, set())
            for i in inputs:
                if (name, i) in sources:
                    deps[node].add(sources[(name, i)])
    check_cycles(deps)
    edges = {name: set() for name in components}
    for (dc, di), (sc_, _) in sources.items():
        if di in components[dc].feedthrough_inputs and sc_ != dc:
            edges[dc].add(sc_)
    from graphlib import CycleError, TopologicalSorter

    try:  # each component after its predecessors (the sources of its feedthrough inputs)
        return list(TopologicalSorter({name: sorted(edges[name]) for name in components}).static_order())
    except CycleError as exc:
        cycle = list(reversed(exc.args[1]))
        raise AlgebraicLoopError("components form a direct-feedthrough cycle that this master cannot order: "
                                 + " -> ".join(cycle)) from None


def check_cycles(deps: dict[tuple[str, str], set[tuple[str, str]]]) -> None:
    """AlgebraicLoopError naming the variables of a cycle in the variable-level feedthrough graph."""
    state: dict[tuple[str, str], int] = {}
    stack: list[tuple[str, str]] = []

    def dfs(node):
        state[node] = 1
        stack.append(node)
        for nxt in deps.get(node, ()):
            if state.get(nxt) == 1:
                loop = stack[stack.index(nxt):] + [nxt]
                comps = sorted({c for c, _ in loop})
                raise AlgebraicLoopError(
                    f"algebraic loop through {', '.join(comps)}: "
                    + " -> ".join(f"{c}.{v}" for c, v in reversed(loop)))
            if state.get(nxt) is None:
                dfs(nxt)
        stack.pop()
        state[node] = 2

    for node in list(deps):
        if state.get(node) is None:
            dfs(node)


def visiting_order(order: list[str], components: Mapping[str, Component]) -> list[str]:
    """The order the components are visited in at each point: those without direct
    feedthrough first (their outputs at t_k depend on no input, so they can be read before
    any input is set), then the others in ``order``.  Every input whose source is visited
    earlier is set with the block's other early inputs in one call; the Plant, visited
    first, gets all of its inputs in the late pass: one call per block either way."""
    free = [name for name in order if not components[name].feedthrough_inputs]
    return free + [name for name in order if name not in free]


def power_lag(sources: Sources, components: Mapping[str, Component], plant: str | None,
              power_command: str | None, feedthrough_delay: int = 0) -> int | None:
    """Steps between the power command and the plant's P_W it commands (see vscmg.results.metrics), or None;
    ``feedthrough_delay``: the steps the algorithm adds per feedthrough block (its ``feedthrough_delay``)."""
    if power_command is None or plant not in components:
        return None
    start = tuple(power_command.split(".", 1))
    best: dict[tuple[str, str], int] = {start: 0}
    frontier = [start]
    while frontier:
        node = frontier.pop(0)
        for (dc, di), src in sources.items():
            if src != node:
                continue
            if dc == plant:
                return 1 + best[node]
            extra = feedthrough_delay
            for out, inputs in components[dc].dependencies.items():
                nxt = (dc, out)
                if di in inputs and nxt not in best:
                    best[nxt] = best[node] + extra
                    frontier.append(nxt)
    return None
