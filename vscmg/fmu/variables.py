"""The variables of one slave: a :class:`VariableTable` of named vector signals.

Each vector signal is a numpy array whose elements are FMI scalar variables with structured
names (``omega[1]``, ``I_sc[2,3]``); every Real lives in one flat buffer, so a batched get/set
is one indexing operation.  Outputs with direct feedthrough are recomputed lazily: setting an
input or a parameter marks the table stale, and the next read of an output first calls the
slave's ``compute`` callback, so outputs always reflect the current inputs.  The table also
knows each variable's unit and dependencies (``model_description.py`` writes them into the XML).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Variability, Integer, Real, String

from ..core.errors import ParameterError
from .failures import failure, guard_entry_points
from .units import UNITS

REAL_CAPACITY = 16384
"""Real variables one slave can declare (the flat buffer's size)."""
GATHER_CACHE_SIZE = 4096
"""Value-reference lists whose buffer positions are remembered: a master that asks for each
variable alone (OMSimulator does) asks for a few hundred different lists every step."""

BODY_AXES = (1, 2, 3)
QUATERNION = (0, 1, 2, 3)


@dataclass
class Signal:
    """One named vector (or scalar) of FMI variables backed by a numpy array."""

    name: str
    causality: str  # "input", "output", "parameter"
    kind: str  # "real", "integer", "string"
    unit: str | None
    labels: list[str]  # the index part of each element's name, e.g. "[1]" or ""
    values: np.ndarray | list
    description: str
    depends_on: tuple[str, ...] = ()
    display_unit: str | None = None
    element_deps: Callable[[int], Sequence[str | tuple[str, int]]] | None = None
    initial_depends_on: tuple[str, ...] = ()  # inputs used at initialisation only (see Plant)
    vrs: list[int] = field(default_factory=list)


class VariableTable:
    """The variables of one slave and the metadata pythonfmu does not write."""

    def __init__(
        self,
        slave,
        configure: Callable[[], None] | None = None,
        compute: Callable[[], None] | None = None,
    ):
        self._slave = slave
        self._configure = configure
        self._compute = compute
        self.signals: dict[str, Signal] = {}
        self._choices: dict[str, tuple[dict[int, str], str]] = {}  # name -> ({code: choice}, "1 = a, 2 = b")
        self.mode_inputs: list[tuple[str, int, str, tuple[str, ...]]] = []  # (parameter, code, choice, inputs read)
        self.stale = True  # an input or parameter changed since the outputs were computed
        self.params_stale = True  # a parameter changed since ``configure`` ran
        # Every Real variable lives in one flat buffer (signals are views into it), so
        # that a batched get/set is one fancy-indexing operation.
        self._buffer = np.zeros(REAL_CAPACITY)
        self._used = 0
        self._reals: dict[int, tuple[int, str]] = {}  # value reference -> (buffer position, causality)
        self._gather: dict[tuple[int, ...], tuple[np.ndarray, bool, bool]] = {}
        # Fast paths for the two calls a master makes every step.  pythonfmu looks the
        # methods up on the instance, so binding them here serves every slave at once.
        slave.get_real = self.get_real
        slave.set_real = self.set_real
        slave.get_integer = self.get_integer
        self._integers: dict[int, tuple[np.ndarray, int, bool]] = {}  # value reference -> (values, index, output)
        guard_entry_points(slave)
        # what a tool runs when told nothing else: the workbench's default scenario
        # (a block that needs a smaller step declares it: DEFAULT_EXPERIMENT, every host reads this one)
        from ..core.scenarios import COMMUNICATION_STEP, REGULATION_STOP_TIME

        stop, step = getattr(slave, "DEFAULT_EXPERIMENT", (REGULATION_STOP_TIME, COMMUNICATION_STEP))
        slave.default_experiment = DefaultExperiment(start_time=0.0, stop_time=stop, step_size=step)

    def refresh(self) -> None:
        """Re-validate parameters and recompute feedthrough outputs if anything changed."""
        if self.params_stale and self._configure is not None:
            self._configure()
            self.params_stale = False
        if self.stale and self._compute is not None:
            self._compute()
        self.stale = False

    def value(self, name: str):
        """Backing array (or list) of a declared signal."""
        return self.signals[name].values

    def layout(self, names: Sequence[str]) -> list[tuple[str, int]]:
        """(name, number of elements) of the given signals, in order (a kernel buffer's layout)."""
        return [(name, len(self.signals[name].values)) for name in names]

    def block(self, names: Sequence[str]) -> np.ndarray:
        """One view over Real signals declared one after another (read or write them at once)."""
        start = self._position_of(self.signals[names[0]].values)
        end = start
        for name in names:
            values = self.signals[name].values
            if self._position_of(values) != end:
                raise ValueError(f"signals {list(names)} are not declared one after another")
            end += len(values)
        return self._buffer[start:end]

    # -- declaration -------------------------------------------------------------
    def _add(self, signal: Signal) -> np.ndarray | list:
        if signal.name in self.signals:
            raise ValueError(f"signal '{signal.name}' declared twice")
        if signal.unit is not None and signal.unit not in UNITS:
            raise ValueError(f"unit '{signal.unit}' of '{signal.name}' is not in UNITS")
        self.signals[signal.name] = signal
        for i, label in enumerate(signal.labels):
            self._register(signal, i, label)
        return signal.values

    def _register(self, signal: Signal, i: int, label: str) -> None:
        values = signal.values
        causality = getattr(Fmi2Causality, signal.causality)
        text = signal.description.format(i=label.strip("[]"), label=label)
        kwargs: dict = {"causality": causality, "description": text}
        if signal.causality == "parameter":
            kwargs["variability"] = Fmi2Variability.fixed
        elif signal.kind != "real":
            kwargs["variability"] = Fmi2Variability.discrete

        is_parameter = signal.causality == "parameter"
        if signal.causality == "output":
            def getter(i=i):
                if self.stale or self.params_stale:
                    self.refresh()
                return values[i]
            setter = None
        else:
            def getter(i=i):
                return values[i]

            def setter(v, i=i):
                values[i] = v
                self.stale = True
                if is_parameter:
                    self.params_stale = True

        var_type = {"real": Real, "integer": Integer, "string": String}[signal.kind]
        var = var_type(signal.name + label, getter=getter, setter=setter, **kwargs)
        self._slave.register_variable(var)
        signal.vrs.append(var.value_reference)
        if signal.kind == "real":
            self._reals[var.value_reference] = (self._position_of(values) + i, signal.causality)
        elif signal.kind == "integer":
            self._integers[var.value_reference] = (values, i, signal.causality == "output")

    def _position_of(self, array: np.ndarray) -> int:
        return (array.__array_interface__["data"][0] - self._buffer.__array_interface__["data"][0]) // 8

    def _allocate(self, size: int) -> np.ndarray:
        if self._used + size > REAL_CAPACITY:
            raise ValueError(f"more than {REAL_CAPACITY} Real variables in one FMU")
        view = self._buffer[self._used:self._used + size]
        self._used += size
        return view

    def _lookup(self, vrs: Sequence[int]) -> tuple[slice | np.ndarray, bool, bool]:
        """(buffer positions: a slice where consecutive, any output, any parameter) of a list of
        value references, cached."""
        key = tuple(vrs)
        found = self._gather.get(key)
        if found is None:
            try:
                entries = [self._reals[vr] for vr in key]
            except KeyError as exc:
                raise TypeError(f"Variable with valueReference={exc.args[0]} is not of type Real!") from None
            positions = [p for p, _ in entries]
            first = positions[0] if positions else 0
            # a run of consecutive positions (the usual case: a block's inputs or outputs) is a
            # slice, which numpy reads and assigns several times faster than an index array
            where = (slice(first, first + len(positions)) if positions == list(range(first, first + len(positions)))
                     else np.array(positions, dtype=np.intp))
            found = (where, any(c == "output" for _, c in entries), any(c == "parameter" for _, c in entries))
            if len(self._gather) < GATHER_CACHE_SIZE:
                self._gather[key] = found
        return found

    def get_real(self, vrs: Sequence[int]) -> list[float]:
        """fmi2GetReal: outputs are brought up to date first (lazy feedthrough)."""
        try:  # guarded here rather than wrapped (guard_entry_points): one Python frame less per call
            positions, has_output, _ = self._lookup(vrs)
            if has_output and (self.stale or self.params_stale):
                self.refresh()
            return self._buffer[positions].tolist()
        except Exception as exc:
            raise failure(self._slave, exc) from None

    def set_real(self, vrs: Sequence[int], values: Sequence[float]) -> None:
        """fmi2SetReal on inputs and parameters; marks the outputs (and parameters) stale."""
        try:
            positions, has_output, has_parameter = self._lookup(vrs)
            if has_output:
                raise TypeError("outputs cannot be set")
            self._buffer[positions] = values
            self.stale = True
            if has_parameter:
                self.params_stale = True
        except Exception as exc:
            raise failure(self._slave, exc) from None

    def get_integer(self, vrs: Sequence[int]) -> list[int]:
        """fmi2GetInteger (the Controller's flags every step): outputs brought up to date first."""
        try:
            try:
                entries = [self._integers[vr] for vr in vrs]
            except KeyError as exc:
                raise TypeError(f"Variable with valueReference={exc.args[0]} is not of type Integer!") from None
            if any(output for _, _, output in entries) and (self.stale or self.params_stale):
                self.refresh()
            return [int(values[i]) for values, i, _ in entries]
        except Exception as exc:
            raise failure(self._slave, exc) from None

    get_real._guarded = set_real._guarded = get_integer._guarded = True

    def real(self, name, causality, labels, unit, description, start=0.0, depends_on=(), display_unit=None,
             element_deps=None, initial_depends_on=()) -> np.ndarray:
        """Declare a Real vector; returns its backing array (write outputs into it in place).

        ``depends_on``: inputs this output depends on (direct feedthrough);
        ``element_deps(i)``: instead, the (input, element) pairs of element i;
        ``initial_depends_on``: further inputs it depends on at initialisation only.
        """
        values = self._allocate(len(labels))
        values[:] = np.broadcast_to(np.asarray(start, dtype=float), (len(labels),))
        return self._add(Signal(name, causality, "real", unit, list(labels), values, description,
                                tuple(depends_on), display_unit, element_deps, tuple(initial_depends_on)))

    def integer(self, name, causality, description, start=0, depends_on=()) -> np.ndarray:
        """Declare a scalar Integer; returns its one-element backing array."""
        values = np.array([int(start)], dtype=np.int64)
        return self._add(Signal(name, causality, "integer", None, [""], values, description, tuple(depends_on)))

    def choice(self, name: str, description: str, choices: Sequence[str] | Mapping[int, str],
               start: str, reads: Mapping[str, Sequence[str]] | None = None) -> np.ndarray:
        """Declare a model or mode selector as an Integer parameter (other FMI tools reject String
        parameters): code k selects ``choices[k]`` (a mapping: a model family's stable codes) or
        ``choices[k - 1]`` (a sequence).  The description ends with the list,
        ``Choices: 1 = ideal, 2 = gain``, which is how a master maps names to codes.
        ``reads``: choice -> the inputs that choice reads (declared inputs), written into
        modelDescription.xml's VendorAnnotations so that a master can refuse a choice whose inputs
        nothing connects (vscmg.fmu.model_description.MODE_INPUTS_TOOL)."""
        codes = dict(choices) if isinstance(choices, Mapping) else dict(enumerate(choices, start=1))
        listing = ", ".join(f"{k} = {c}" for k, c in sorted(codes.items()))
        self._choices[name] = (codes, listing)
        for choice, inputs in (reads or {}).items():
            code = next(k for k, c in codes.items() if c == choice)
            self.mode_inputs.append((name, code, choice, tuple(inputs)))
        start_code = next(k for k, c in codes.items() if c == start)
        return self.integer(name, "parameter", f"{description}. Choices: {listing}", start=start_code)

    def chosen(self, name: str) -> str:
        """The name selected by a ``choice`` parameter; ParameterError for a code it does not list."""
        code, (codes, listing) = int(self.value(name)[0]), self._choices[name]
        if code not in codes:
            raise ParameterError(name, f"must be one of {listing}; got {code}")
        return codes[code]

    def string(self, name, causality, description, start="") -> list:
        """Declare a scalar String; returns its one-element backing list."""
        return self._add(Signal(name, causality, "string", None, [""], [str(start)], description))


def labels(indices: Sequence[int]) -> list[str]:
    """Structured-name index labels: ``[1]``, ``[2]``, ..."""
    return [f"[{i}]" for i in indices]


def matrix_labels(rows: int, cols: int) -> list[str]:
    """Row-major labels ``[1,1]``, ``[1,2]``, ... of a rows x cols matrix."""
    return [f"[{r},{c}]" for r in range(1, rows + 1) for c in range(1, cols + 1)]


def unit_labels(n: int) -> list[str]:
    """Labels ``[1]`` ... ``[n]`` of the actuator units."""
    return labels(range(1, n + 1))
