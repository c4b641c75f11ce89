"""What the master exchanges with each FMU: the instantiated component, its bound calls (outputs
read straight into the master's row, inputs gathered from it and set with one call per set) and
one communication point's exchange.  The activity codes say which call is under way (a
supervisor reads them when a call hangs)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vscmg.cosim.fmi import Slave


@dataclass
class Component:
    """One instantiated FMU and what the master exchanges with it."""

    name: str
    slave: Slave
    fmu_path: Path
    outputs: list[str]  # Real outputs first, then Integer/Boolean flags (recorded only)
    n_real: int
    dependencies: dict[str, list[str]]  # output -> inputs it depends on (ModelStructure)
    early_inputs: list[tuple[str, tuple[str, str]]] = field(default_factory=list)  # (input, (src comp, src var))
    late_inputs: list[tuple[str, tuple[str, str]]] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def feedthrough_inputs(self) -> set[str]:
        return {i for inputs in self.dependencies.values() for i in inputs}


ACTIVITY_SLOTS = 2
TIMING_EVERY = 8
"""The FMI calls of every 8th communication point are timed (the time shares per FMU are
estimated from them: a clock around each of the ~21 calls of every point cost ~5 % of a run)."""
CALLS = ("fmi2Instantiate", "initialisation", "fmi2SetReal", "fmi2GetReal", "fmi2DoStep", "fmi2ExitInitializationMode")
"""What a component may be doing when the master records its activity (see Master.activity)."""
CALL_CODES = {name: i for i, name in enumerate(CALLS)}


def activity_code(component_index: int, call: str) -> float:
    """One number for (component, FMI call): the activity slot the master writes before a call."""
    return float(component_index * 8 + CALL_CODES[call])


def decode_activity(code: float) -> tuple[int, str]:
    """(component index, call) of an activity code."""
    index, call = divmod(int(code), 8)
    return index, CALLS[call]


class Exchange:
    """The bound calls of one component for a run: its outputs are read straight into their
    columns of the master's row; its inputs are gathered from the row and set with one call
    per set (value references and buffers are resolved once, before the first step).

    ``early``: the inputs set before its outputs are read (their sources were read before it:
    propagate mode); ``late``: the inputs set once every output is read (from components read
    after it; in Jacobi mode every input)."""

    def __init__(self, comp: Component, row: np.ndarray, offset: int, column_of: dict[tuple[str, str], int],
                 early: list, late: list, index: int):
        slave = comp.slave
        self.comp = comp
        self.code_set, self.code_get, self.code_step = (activity_code(index, c) for c in
                                                        ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep"))
        self.read_real = slave.real_reader(slave.value_references(comp.outputs[:comp.n_real]),
                                           row[offset:offset + comp.n_real])
        n_flags = len(comp.outputs) - comp.n_real
        self.flags = np.zeros(n_flags, dtype=np.int32)
        self.read_flags = (slave.integer_reader(slave.value_references(comp.outputs[comp.n_real:]), self.flags)
                           if n_flags else None)
        self.flag_columns = slice(offset + comp.n_real, offset + len(comp.outputs))
        self.early = self._writer(early, column_of)
        self.late = self._writer(late, column_of)
        self.step = slave.stepper()

    def _writer(self, inputs, column_of):
        if not inputs:
            return None
        columns = np.array([column_of[src] for _, src in inputs], dtype=np.intp)
        buffer = np.zeros(len(inputs))
        write = self.comp.slave.real_writer(self.comp.slave.value_references(i for i, _ in inputs), buffer)
        return columns, buffer, write


def bind(components: Mapping[str, Component], order: list[str], visiting: list[str], row: np.ndarray,
         split, index: Mapping[str, int]) -> list[Exchange]:
    """Each component's exchange on ``row`` (columns: time, then the outputs in ``order``),
    in the ``visiting`` order; ``split(component)`` says which inputs are early and late (an
    algorithm's InputPlan); ``index``: each component's number in its activity codes."""
    column_of, offset, offsets = {}, 1, {}
    for name in order:
        comp = components[name]
        offsets[name] = offset
        for i, out in enumerate(comp.outputs):
            column_of[(name, out)] = offset + i
        offset += len(comp.outputs)
    exchanges = []
    for name in visiting:
        plan = split(components[name])
        exchanges.append(Exchange(components[name], row, offsets[name], column_of, plan.early, plan.late, index[name]))
    return exchanges

def _set_inputs(ex: Exchange, writer, row: np.ndarray, clock) -> None:
    """One of the component's input sets from ``row``: gathered, then set with one call."""
    columns, buffer, write = writer
    row.take(columns, out=buffer)
    if clock is None:
        write()
    else:
        t0 = clock()
        write()
        ex.comp.seconds += clock() - t0


def exchange(exchanges: list[Exchange], row: np.ndarray, activity, clock=None) -> None:
    """One communication point: each component's early inputs, then its outputs, in the
    visiting order; then every late input (see Exchange).  ``activity[1]`` says which call is
    under way; with a ``clock`` (``time.perf_counter``) each component's FMI calls are timed into
    its ``seconds``."""
    for ex in exchanges:
        if ex.early is not None:
            activity[1] = ex.code_set
            _set_inputs(ex, ex.early, row, clock)
        activity[1] = ex.code_get
        t0 = None if clock is None else clock()
        ex.read_real()
        if ex.read_flags is not None:
            ex.read_flags()
        if t0 is not None:
            ex.comp.seconds += clock() - t0
        if ex.read_flags is not None:
            row[ex.flag_columns] = ex.flags
    for ex in exchanges:
        if ex.late is not None:
            activity[1] = ex.code_set
            _set_inputs(ex, ex.late, row, clock)


def step(exchanges: list[Exchange], t: float, h: float, activity, clock=None, due: Sequence[int] | None = None) -> None:
    """fmi2DoStep(t, h) of each exchange's component in the visiting order (``due``: only those
    indices); timed into ``seconds`` with a ``clock``."""
    for i in range(len(exchanges)) if due is None else due:
        ex = exchanges[i]
        activity[1] = ex.code_step
        if clock is None:
            ex.step(t, h)
        else:
            t0 = clock()
            ex.step(t, h)
            ex.comp.seconds += clock() - t0
