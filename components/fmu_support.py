"""FMI plumbing shared by the VSCMG Workbench slaves (bundled as ``vscmg_fmu.support``).

A slave declares its variables through a :class:`VariableTable`; each vector signal
is a numpy array whose elements are FMI scalar variables with structured names
(``omega[1]``, ``I_sc[2,3]``).  The table also knows each variable's unit and which
inputs each output depends on, and completes the modelDescription.xml that
pythonfmu writes: ``UnitDefinitions``, ``unit``/``displayUnit`` attributes,
``ModelStructure/Outputs`` dependencies and ``InitialUnknowns``.

Outputs with direct feedthrough are recomputed lazily: setting an input or a
parameter marks the table stale, and the next read of an output first calls the
slave's ``compute`` callback, so outputs always reflect the current inputs.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String

from .core.attitude import check_unit_quaternion
from .core.dynamics import StateLayout, advance, diagnostics
from .core.errors import ParameterError
from .core.integrator import DEFAULT_TOLERANCE, IntegrationError
from .core.native import NonFiniteInput, PlantKernel
from .core.scenarios import table_5_1_initial_state

# unit name -> (SI base-unit exponents, display units {name: factor})
UNITS: dict[str, tuple[dict[str, int] | None, dict[str, float]]] = {
    "1": ({}, {}),
    "s": ({"s": 1}, {}),
    "rad": ({"rad": 1}, {"deg": 180.0 / np.pi}),
    "rad/s": ({"rad": 1, "s": -1}, {"deg/s": 180.0 / np.pi, "rpm": 60.0 / (2.0 * np.pi),
                                    "rev/d": 86400.0 / (2.0 * np.pi)}),
    "rad/s2": ({"rad": 1, "s": -2}, {"deg/s2": 180.0 / np.pi}),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, {}),
    "N.m.s": ({"kg": 1, "m": 2, "s": -1}, {}),
    "N.m.s/rad": ({"kg": 1, "m": 2, "s": -1, "rad": -1}, {}),
    "1/(N.m.s)": ({"kg": -1, "m": -2, "s": 1}, {}),
    "kg.m2": ({"kg": 1, "m": 2}, {}),
    "J": ({"kg": 1, "m": 2, "s": -2}, {"Wh": 1.0 / 3600.0, "MJ": 1e-6}),
    "W": ({"kg": 1, "m": 2, "s": -3}, {}),
    "W.h": ({"kg": 1, "m": 2, "s": -2}, {}),
    "W.h/kg": ({"m": 2, "s": -2}, {}),
    "W/m2": ({"kg": 1, "s": -3}, {}),
    "m2": ({"m": 2}, {}),
    "kg": ({"kg": 1}, {}),
    "1/s": ({"s": -1}, {}),
    "1/s2": ({"s": -2}, {}),
    "Hz": ({"s": -1}, {}),
    "m": ({"m": 1}, {"km": 1e-3}),
    "m3/s2": ({"m": 3, "s": -2}, {}),
    "A": ({"A": 1}, {}),
    "V": ({"kg": 1, "m": 2, "s": -3, "A": -1}, {}),
    "Ohm": ({"kg": 1, "m": 2, "s": -3, "A": -2}, {}),
    "H": ({"kg": 1, "m": 2, "s": -2, "A": -2}, {}),
    "N.m/A": ({"kg": 1, "m": 2, "s": -2, "A": -1}, {}),
    "V.s/rad": ({"kg": 1, "m": 2, "s": -2, "A": -1, "rad": -1}, {}),
    "kg.m": ({"kg": 1, "m": 1}, {}),
    "deg/h": ({"rad": 1, "s": -1}, {}),
    "arcsec": ({"rad": 1}, {}),
    # gyro noise densities: no SI expression with integer exponents, so no BaseUnit (FMI 2.0 allows that)
    "deg/sqrt(h)": (None, {}),
    "deg/h/sqrt(h)": (None, {}),
}
UNIT_FACTORS = {"deg/h": np.pi / 180.0 / 3600.0, "arcsec": np.pi / 180.0 / 3600.0, "W.h": 3600.0, "W.h/kg": 3600.0}
"""Units that are a multiple of their SI base units (value in SI = factor x value)."""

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
        self._choices: dict[str, tuple[tuple[str, ...], str]] = {}  # name -> (choices, "1 = a, 2 = b")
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
        from .core.scenarios import COMMUNICATION_STEP, REGULATION_STOP_TIME

        slave.default_experiment = DefaultExperiment(start_time=0.0, stop_time=REGULATION_STOP_TIME,
                                                     step_size=COMMUNICATION_STEP)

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

    def choice(self, name: str, description: str, choices: Sequence[str], start: str) -> np.ndarray:
        """Declare a model or mode selector as an Integer parameter (other FMI tools reject String
        parameters): code k selects ``choices[k - 1]``.  The description ends with the list,
        ``Choices: 1 = ideal, 2 = gain``, which is how a master maps names to codes."""
        listing = ", ".join(f"{k} = {c}" for k, c in enumerate(choices, start=1))
        self._choices[name] = (tuple(choices), listing)
        return self.integer(name, "parameter", f"{description}. Choices: {listing}", start=choices.index(start) + 1)

    def chosen(self, name: str) -> str:
        """The name selected by a ``choice`` parameter; ParameterError for a code out of range."""
        code, (choices, listing) = int(self.value(name)[0]), self._choices[name]
        if not 1 <= code <= len(choices):
            raise ParameterError(name, f"must be one of {listing}; got {code}")
        return choices[code - 1]

    def string(self, name, causality, description, start="") -> list:
        """Declare a scalar String; returns its one-element backing list."""
        return self._add(Signal(name, causality, "string", None, [""], [str(start)], description))

    # -- model description --------------------------------------------------------
    def complete_model_description(self, root: Element) -> Element:
        """Add units, output dependencies and InitialUnknowns to pythonfmu's XML."""
        variables = root.find("ModelVariables")
        scalars = list(variables)
        index_of_vr = {int(sv.get("valueReference")): k + 1 for k, sv in enumerate(scalars)}
        used_units: set[str] = set()
        for signal in self.signals.values():
            if signal.kind != "real" or signal.unit is None:
                continue
            used_units.add(signal.unit)
            for vr in signal.vrs:
                real = scalars[index_of_vr[vr] - 1].find("Real")
                real.set("unit", signal.unit)
                if signal.display_unit:
                    real.set("displayUnit", signal.display_unit)
        self._insert_unit_definitions(root, sorted(used_units))

        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        outputs = [(s, i) for s in self.signals.values() if s.causality == "output" for i in range(len(s.vrs))]
        outputs.sort(key=lambda si: index_of_vr[si[0].vrs[si[1]]])
        parameters = [index_of_vr[vr] for s in self.signals.values() if s.causality == "parameter" for vr in s.vrs]
        if outputs:
            out_node = SubElement(structure, "Outputs")
            init_node = SubElement(structure, "InitialUnknowns")
            for signal, i in outputs:
                deps = sorted(index_of_vr[vr] for vr in self.input_dependencies(signal, i))
                index = str(index_of_vr[signal.vrs[i]])
                SubElement(out_node, "Unknown", index=index, dependencies=" ".join(map(str, deps)))
                init_inputs = [index_of_vr[vr] for nm in signal.initial_depends_on for vr in self.signals[nm].vrs]
                init_deps = sorted(set(deps) | set(init_inputs) | set(parameters))
                SubElement(init_node, "Unknown", index=index, dependencies=" ".join(map(str, init_deps)))
        return root

    def input_dependencies(self, signal: Signal, i: int) -> list[int]:
        """Value references of the inputs that output element i of ``signal`` depends on."""
        if signal.element_deps is not None:
            vrs = []
            for item in signal.element_deps(i):  # "name" (every element) or ("name", element index)
                if isinstance(item, str):
                    vrs.extend(self.signals[item].vrs)
                else:
                    vrs.append(self.signals[item[0]].vrs[item[1]])
            return vrs
        return [vr for name in signal.depends_on for vr in self.signals[name].vrs]

    @staticmethod
    def _insert_unit_definitions(root: Element, names: list[str]) -> None:
        if not names:
            return
        units = Element("UnitDefinitions")
        for name in names:
            exponents, displays = UNITS[name]
            unit = SubElement(units, "Unit", name=name)
            if exponents is not None:
                base = {k: str(v) for k, v in exponents.items()}
                if name in UNIT_FACTORS:
                    base["factor"] = repr(float(UNIT_FACTORS[name]))
                SubElement(unit, "BaseUnit", base)
            for display, factor in displays.items():
                SubElement(unit, "DisplayUnit", name=display, factor=repr(float(factor)))
        # FMI 2.0 order: ModelExchange?, CoSimulation?, UnitDefinitions?, TypeDefinitions?, ...
        position = [child.tag for child in root].index("CoSimulation") + 1
        root.insert(position, units)


ENTRY_POINTS = ("setup_experiment", "enter_initialization_mode", "exit_initialization_mode", "do_step", "terminate",
                "get_real", "set_real", "get_integer", "set_integer", "get_boolean", "set_boolean", "get_string",
                "set_string")
"""The slave methods pythonfmu calls from C (looked up on the instance)."""
MESSAGE_LIMIT = 600
"""Longest error message an FMU reports (a parameter value or file content may be huge)."""


class FmuFailure(RuntimeError):
    """What a slave raises to its host: one printable line, safe as a C format string."""


def safe_message(exc: BaseException) -> str:
    """One printable line for ``exc``: control and non-ASCII characters escaped, at most
    MESSAGE_LIMIT characters, and '%' doubled.  pythonfmu hands the text to the FMI logger as
    its *format* string (FMI 2.0: the message is printf-formatted), so a bare '%s' in a value
    or a file name would make the host read arguments that do not exist and crash."""
    text = str(exc) if isinstance(exc, (FmuFailure, ValueError, RuntimeError)) else f"{type(exc).__name__}: {exc}"
    if isinstance(exc, UnicodeDecodeError):  # its text holds the whole undecodable buffer otherwise
        text = f"{exc.encoding} cannot decode byte 0x{exc.object[exc.start]:02x} at position {exc.start}: {exc.reason}"
    text = " ".join(text.split())
    text = text.encode("ascii", "backslashreplace").decode("ascii")
    text = "".join(c if c.isprintable() else "?" for c in text)
    if len(text) > MESSAGE_LIMIT:
        text = text[:MESSAGE_LIMIT - 3] + "..."
    return text.replace("%", "%%")


FAILED_INSTANCES: list[tuple] = []
"""One extra reference to each failed slave, its class and its log queue (see guard_entry_points)."""


def failure(slave, exc: Exception) -> FmuFailure:
    """What an entry point of ``slave`` raises for ``exc`` (see guard_entry_points): the
    FmuFailure with a safe message, the failed instance kept referenced."""
    FAILED_INSTANCES.append((slave, type(slave), slave.log_queue))
    return exc if isinstance(exc, FmuFailure) else FmuFailure(safe_message(exc))


def guard_entry_points(slave) -> None:
    """Wrap every entry point of ``slave`` so that any exception leaves it as an FmuFailure
    with a :func:`safe_message` (see there why).

    pythonfmu 0.7.0 releases the instance, its class and its log queue when it reports the
    exception (``handle_py_exception`` calls ``cleanPyObject``) and releases them again when the
    host frees the instance (``~PySlaveInstance``), which crashed the host.  Keeping one more
    reference to each of the three objects of a failed instance absorbs the second release, so
    a failed instance can be freed like any other (docs/fmu-exit.md).
    """
    import functools

    for name in ENTRY_POINTS:
        method = getattr(slave, name, None)
        if method is None or getattr(method, "_guarded", False):
            continue

        def guarded(*args, _method=method):
            try:
                return _method(*args)
            except Exception as exc:
                raise failure(slave, exc) from None

        guarded = functools.wraps(method)(guarded)
        guarded._guarded = True
        setattr(slave, name, guarded)


def labels(indices: Sequence[int]) -> list[str]:
    """Structured-name index labels: ``[1]``, ``[2]``, ..."""
    return [f"[{i}]" for i in indices]


def matrix_labels(rows: int, cols: int) -> list[str]:
    """Row-major labels ``[1,1]``, ``[1,2]``, ... of a rows x cols matrix."""
    return [f"[{r},{c}]" for r in range(1, rows + 1) for c in range(1, cols + 1)]


def unit_labels(n: int) -> list[str]:
    """Labels ``[1]`` ... ``[n]`` of the actuator units."""
    return labels(range(1, n + 1))


def build_config(resources: str | None, model: str) -> dict:
    """This FMU's build configuration (``n``, ``bundle_id``) from its own resources.

    Read from the FMU's resource folder, not from the loaded bundle, so that FMUs
    built for different n can share one interpreter.  Also fails clearly when the
    ``vscmg_fmu`` code already loaded in this interpreter comes from another build
    (pythonfmu slaves share the host's interpreter, so the first bundle imported
    serves every FMU; bundles of the same code are interchangeable).
    """
    from . import BUNDLE_ID  # the bundle already imported in this interpreter

    if not resources:
        return json.loads((Path(__file__).resolve().parent / "build_config.json").read_text())
    path = Path(resources) / "vscmg_fmu" / "build_config.json"
    try:
        own = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise RuntimeError(f"{model}: cannot read its build configuration '{path}': {exc}") from None
    if own.get("bundle_id") != BUNDLE_ID:
        raise RuntimeError(
            f"{model}: this FMU carries VSCMG code bundle {own.get('bundle_id')}, but bundle "
            f"{BUNDLE_ID} of another build is already loaded in this process; "
            "load FMUs built from the same source together (rebuild them with build_fmus.py)"
        )
    return own


# -- parameter groups shared by several slaves ---------------------------------------
def declare_spacecraft(io: VariableTable, n: int) -> None:
    """Geometry and mass-property parameters (SPEC §15 names), Table 5.1 defaults."""
    from .core.spacecraft import default_geometry, table_5_1_spacecraft

    g_g, g_s0 = default_geometry(n)
    sc = table_5_1_spacecraft(g_g, g_s0)
    io.real("I_sc", "parameter", matrix_labels(3, 3), "kg.m2",
            "Spacecraft inertia about O (platform + unit point masses), element {label} in B [kg m^2]",
            start=sc.I_sc.ravel())
    for name, what in (
        ("I_Ws", "wheel inertia about the spin axis"),
        ("I_Wt", "wheel inertia about the transverse axis"),
        ("I_Wg", "wheel inertia about the gimbal axis"),
        ("I_Gs", "gimbal structure inertia about the spin axis"),
        ("I_Gt", "gimbal structure inertia about the transverse axis"),
        ("I_Gg", "gimbal structure inertia about the gimbal axis"),
    ):
        io.real(name, "parameter", unit_labels(n), "kg.m2", f"Unit {{i}} {what} [kg m^2]",
                start=getattr(sc, name))
    io.real("g_g", "parameter", matrix_labels(n, 3), "1",
            "Gimbal axis g_g of unit [j,k] = {label}: component k in B (unit vector)", start=g_g.ravel())
    io.real("g_s0", "parameter", matrix_labels(n, 3), "1",
            "Spin axis at zero gimbal angle g_s0 of unit [j,k] = {label}: component k in B (unit vector)",
            start=g_s0.ravel())


def spacecraft_from(io: VariableTable, n: int):
    """The core Spacecraft described by the parameters of ``declare_spacecraft``."""
    from .core.spacecraft import Spacecraft

    v = io.value
    return Spacecraft(
        g_g=v("g_g").reshape(n, 3), g_s0=v("g_s0").reshape(n, 3), I_sc=v("I_sc").reshape(3, 3),
        I_Ws=v("I_Ws"), I_Wt=v("I_Wt"), I_Wg=v("I_Wg"), I_Gs=v("I_Gs"), I_Gt=v("I_Gt"), I_Gg=v("I_Gg"),
    )


def check_finite(io: VariableTable, *names: str) -> None:
    """Raise ParameterError naming the first non-finite element among the given signals
    (none given: every Real parameter)."""
    if not names:
        names = tuple(n for n, s in io.signals.items() if s.causality == "parameter" and s.kind == "real")
    for name in names:
        signal = io.signals[name]
        for label, value in zip(signal.labels, signal.values, strict=False):
            if not np.isfinite(value):
                raise ParameterError(name + label, f"must be finite; got {value}")


HOLD_PARAMETER = "h_hold"
REQUIREMENTS = "Runs in the host's Python (pythonfmu): Python >= 3.11 with numpy"
"""What every FMU states in its modelDescription (the bundle refuses older Pythons in one line)."""


class WorkbenchSlave(Fmi2Slave):
    """What every VSCMG Workbench slave shares; a block is :meth:`declare` (its variables),
    :meth:`configure` (parameters -> core models, once per change), :meth:`compute`
    (feedthrough outputs from the current inputs, lazily) and :meth:`advance` (the step).

    ``MODEL`` is the FMU's model name.  ``ParameterError`` from ``configure`` or
    ``initialize`` reaches the host attributed to the block (``Plant: parameter 'I_sc': ...``).
    """

    MODEL = ""
    author = "VSCMG Workbench"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = self.MODEL
        self.resources = kwargs.get("resources")
        self.config = build_config(self.resources, self.MODEL)
        self.n = int(self.config["n"])
        self.start_time = 0.0
        self.stop_time: float | None = None
        self.last_step: float | None = None  # size of the last do_step (see held_step)
        self.running = False  # Initialization Mode left: the state is the FMU's own from here on
        self.io = VariableTable(self, configure=self._configure, compute=self.compute)
        self.declare(self.io)

    # -- what a block implements ------------------------------------------------------
    def declare(self, io: VariableTable) -> None:
        """Declare the block's variables."""

    def configure(self) -> None:
        """Validate the parameters and build the core models (raise ParameterError)."""

    def initialize(self) -> None:
        """Set the state at the start time (after ``configure``)."""

    def compute(self) -> None:
        """Write the feedthrough outputs from the current inputs."""

    def advance(self, current_time: float, step_size: float) -> None:
        """Advance the state over [current_time, current_time + step_size]."""

    @property
    def component_name(self) -> str:
        """The instance's name in its system: the instance name, or the file stem where a host
        passes the FMU's path as the instance name (ecos passes '<its temporary folder>/
        resources/Sensors.fmu', a different folder each run)."""
        name = self.instance_name
        if "/" not in name and "\\" not in name:
            return name
        return Path(name.replace("\\", "/")).stem

    # -- FMI entry points -------------------------------------------------------------
    def to_xml(self, model_options=dict()):
        root = self.io.complete_model_description(super().to_xml(model_options))
        root.set("description", f"{root.get('description', self.MODEL)}. {REQUIREMENTS}")
        return root

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.start_time = float(start_time)
        self.stop_time = None if stop_time is None else float(stop_time)

    def exit_initialization_mode(self):
        # set up once more from the final parameters and inputs (a host may have changed either
        # after reading outputs in Initialization Mode); outputs are computed when read
        self.running = False
        self.io.params_stale = True
        self._configure()
        self.io.params_stale = False
        self.running = True
        self.last_step = None
        self.io.stale = True

    def do_step(self, current_time, step_size):
        try:
            self.advance(float(current_time), float(step_size))
        except Exception as exc:
            raise failure(self, exc) from None
        self.last_step = float(step_size)
        self.io.stale = True
        return True

    do_step._guarded = True

    def _configure(self) -> None:
        """``configure`` from the current parameters and, until the first step, ``initialize``:
        a host may read outputs in Initialization Mode (FMI 2.0 InitialUnknowns), and they are
        then computed from the parameters, start values and inputs set so far."""
        try:
            hold = float(self.io.value(HOLD_PARAMETER)[0]) if HOLD_PARAMETER in self.io.signals else 1.0
            if not hold > 0.0:
                raise ParameterError(HOLD_PARAMETER, f"must be positive; got {hold:g}")
            self.configure()
            if not self.running:
                self.initialize()
        except ParameterError as exc:
            raise exc.in_component(self.MODEL) from None

    def compiled_kernels(self):
        """The compiled kernels of this FMU's own resources (``core/native.py``), or None where
        they were not built, do not load here or are disabled (the block then runs Python)."""
        from .core.native import LIBRARY_NAME, library

        if not self.resources:
            return library()
        return library(Path(self.resources) / "vscmg_fmu" / "core" / LIBRARY_NAME)

    # -- the step the plant holds an output for ------------------------------------------
    def declare_hold(self, what: str) -> None:
        """Declare ``h_hold`` for a block whose outputs are held by the plant over a step."""
        from .core.scenarios import COMMUNICATION_STEP

        self.io.real(HOLD_PARAMETER, "parameter", [""], "s", f"Step [s] the plant holds {what} for, used before the "
                     "first step (then each step's own size)", start=COMMUNICATION_STEP)

    def held_step(self) -> float:
        """The step [s] the current outputs will be held for: the last step's size, or ``h_hold``
        before the first step."""
        return self.last_step if self.last_step is not None else float(self.io.value(HOLD_PARAMETER)[0])


def resolve_file(resources: str | None, name: str, text: str) -> Path:
    """The file a String parameter names: as given (relative to the working directory), then
    inside the FMU's resources; ParameterError naming the parameter and the places tried."""
    candidates = [Path(text)]
    if resources and not Path(text).is_absolute():
        candidates.append(Path(resources) / text)
    for path in candidates:
        if path.is_file():
            return path
    raise ParameterError(name, f"file '{text}' not found (tried {', '.join(map(str, candidates))})")


def declare_family_parameters(io: VariableTable, family, names: Sequence[str] | None = None) -> None:
    """The parameters of a model family (``ModelRegistry.parameters``) as scalar Real parameters."""
    for key, info in family.parameters().items():
        if names is None or key in names:
            io.real(key, "parameter", [""], info.unit, info.description, start=info.default)


def family_parameters(io: VariableTable, family) -> dict[str, float]:
    """Current values of a family's parameters, by name."""
    return {key: float(io.value(key)[0]) for key in family.parameters()}


class MotorSlave(WorkbenchSlave):
    """A motor set (SPEC §9, §16): the n units' drives.

    ``drive = acceleration`` (for the Plant): commanded -> delivered accelerations; the DC
    models keep their armature currents as state, advanced in ``do_step``.  The plant holds
    the delivered acceleration over a step, so a model needs the step's length to know what it
    delivers: ``held_step()``.  ``drive = servo`` (for the TorquePlant): a computed-torque rate
    servo (core/drives.py) turns the command, the axis speed, the plant's load torque and (the
    gimbals) the desired rate into the motor torque the plant is given.  Direct feedthrough:
    unit j's outputs follow its own inputs.
    """

    FAMILY = None  # the core ModelRegistry
    COMMAND = SPEED = DELIVERED = TORQUE = INERTIA = WHAT = LOAD = ""
    RATE_INPUT: tuple[str, str] | None = None  # (name, description) of the servo's desired-rate input
    RATE_GAIN = ("rate_gain", "")  # (name, description) of the servo's loop gain
    INERTIA_DEFAULT = 1.0
    SPEED_LIMITS: tuple[tuple[str, str], ...] = ()

    def declare(self, io: VariableTable) -> None:
        from .core.drives import DRIVE_MODES

        units, what, family = unit_labels(self.n), self.WHAT, self.FAMILY
        io.choice("model", f"{what.capitalize()} motor model", family.names(), start="ideal")
        io.choice("drive", f"Drive of the {what} motors: 'acceleration' delivers accelerations to the Plant (SPEC "
                  "§9), 'servo' torques to the TorquePlant (SPEC §16)", DRIVE_MODES, start="acceleration")
        declare_family_parameters(io, family)
        io.real("torque_max", "parameter", [""], "N.m", f"Largest {what} motor torque [N m]; 0 = no limit",
                start=0.0)
        for name, text in self.SPEED_LIMITS:
            io.real(name, "parameter", [""], "rad/s", text, start=0.0)
        io.real(self.RATE_GAIN[0], "parameter", [""], "1/s", self.RATE_GAIN[1], start=0.0)
        io.integer("friction_compensation", "parameter", "Servo: 1 adds the motor model's friction to the "
                   "demanded torque, 0 does not", start=0)
        self.declare_hold("the delivered acceleration (DC models average over it, speed limits look ahead over "
                          "it)")
        io.real(self.INERTIA, "parameter", units, "kg.m2", f"Unit {{i}} {what} axis inertia [kg m^2]",
                start=self.INERTIA_DEFAULT)
        io.real(self.COMMAND, "input", units, "rad/s2", f"Commanded {what} acceleration of unit {{i}} [rad/s^2]")
        io.real(self.SPEED, "input", units, "rad/s", f"{what.capitalize()} speed of unit {{i}} [rad/s] (used by "
                "the DC models, the speed limits and the servo)")
        io.real(self.LOAD, "input", units, "N.m", f"Servo: {what} load torque of unit {{i}} from the TorquePlant "
                "[N m] (the computed torque's feed-forward)")
        own = [self.COMMAND, self.SPEED, self.LOAD]
        if self.RATE_INPUT is not None:
            io.real(self.RATE_INPUT[0], "input", units, "rad/s", self.RATE_INPUT[1])
            io.choice("rate_reference", f"Servo: the rate the loop tracks: 'integrated' = the commanded accelerations "
                      f"integrated (the acceleration-input loop, made exact), 'desired' = the input "
                      f"{self.RATE_INPUT[0]} (a fast local rate loop)", ("integrated", "desired"), start="integrated")
            own.append(self.RATE_INPUT[0])

        def own_unit(i: int) -> list[tuple[str, int]]:
            return [(name, i) for name in own]

        for name, unit, text in (
            (self.DELIVERED, "rad/s2", f"Delivered {what} acceleration of unit {{i}} [rad/s^2], held over the step "
             "(servo: the motor torque less the load, over the axis inertia)"),
            (self.TORQUE, "N.m", f"{what.capitalize()} motor torque of unit {{i}} [N m] (acceleration drive: axis "
             "inertia x delivered acceleration; servo: the torque given to the TorquePlant)"),
            ("current", "A", "Mean armature current of unit {i} over the step [A] (DC models; 0 otherwise)"),
            ("voltage", "V", "Armature voltage of unit {i} [V] (DC models; 0 otherwise)"),
        ):
            io.real(name, "output", units, unit, text, element_deps=own_unit)
        io.real("P_elec", "output", [""], "W", f"Electrical power drawn by the {what} motors [W] (DC: sum V i; "
                "ideal/gain: the shaft power sum torque x speed)", depends_on=tuple(own))
        for name, unit, text in (
            ("torque_demand", "N.m", "Servo: torque demanded of unit {i}'s motor [N m] (0 in the acceleration drive)"),
            ("saturated", "1", "Servo: 1 where unit {i}'s motor is at a current, voltage or torque limit, else 0"),
            ("torque_shortfall", "N.m", "Servo: demanded less delivered torque of unit {i} where saturated [N m], "
             "else 0"),
            ("torque_limit_low", "N.m", "Servo: lowest torque unit {i}'s motor can give at its speed [N m] (current, "
             "voltage and torque limits, friction; 0 without a limit and in the acceleration drive)"),
            ("torque_limit_high", "N.m", "Servo: highest torque unit {i}'s motor can give at its speed [N m] (current, "
             "voltage and torque limits, friction; 0 without a limit and in the acceleration drive)"),
        ):
            io.real(name, "output", units, unit, text, element_deps=own_unit)
        self.outputs = io.block([self.DELIVERED, self.TORQUE, "current", "voltage", "P_elec"])
        self.drive_outputs = io.block(["torque_demand", "saturated", "torque_shortfall", "torque_limit_low",
                                       "torque_limit_high"])

    def speed_limits(self) -> tuple[float, float]:
        """(speed_min, speed_max) [rad/s] from the parameters."""
        raise NotImplementedError

    def configure(self) -> None:
        from .core.actuators import MotorLimits
        from .core.drives import Servo, ServoGains

        v = self.io.value
        check_finite(self.io)
        torque_max = float(v("torque_max")[0])
        if torque_max < 0.0:
            raise ParameterError("torque_max", f"must not be negative (0 = no limit); got {torque_max:g}")
        low, high = self.speed_limits()
        limits = MotorLimits(torque_max=torque_max or np.inf, speed_min=low, speed_max=high)
        self.motor = self.FAMILY.create(self.io.chosen("model"), np.array(v(self.INERTIA)), limits,
                                        family_parameters(self.io, self.FAMILY))
        compensation = int(v("friction_compensation")[0])
        if compensation not in (0, 1):
            raise ParameterError("friction_compensation", f"must be 0 or 1; got {compensation}")
        gains = ServoGains(float(v(self.RATE_GAIN[0])[0]), bool(compensation))
        try:
            gains.check(self.held_step())
        except ParameterError as exc:
            raise ParameterError(self.RATE_GAIN[0], exc.rule) from None
        self.servo = Servo(self.motor, gains) if self.io.chosen("drive") == "servo" else None
        self.drive_step = None  # the servo's output at the current point (compute)
        self.drive_outputs[:] = 0.0

    def initialize(self) -> None:
        (self.servo or self.motor).reset()

    def _rate_reference(self):
        """The servo's rate reference: the desired-rate input where chosen, else None (integrated)."""
        if self.RATE_INPUT is None or self.io.chosen("rate_reference") != "desired":
            return None
        return self.io.value(self.RATE_INPUT[0])

    def compute(self) -> None:
        v = self.io.value
        if self.servo is None:
            self.motor.deliver_into(v(self.COMMAND), v(self.SPEED), self.held_step(), self.outputs)
            return
        n = self.n
        s = self.servo.step(v(self.COMMAND), v(self.SPEED), v(self.LOAD), self.held_step(), self._rate_reference())
        self.drive_step = s  # advance keeps it (the same inputs)
        m = s.motor
        out = self.outputs
        out[:n], out[n:2 * n], out[2 * n:3 * n], out[3 * n:4 * n], out[4 * n] = (s.expected, m.torque, m.current,
                                                                                   m.voltage, m.power)
        low, high = self.motor.torque_range(v(self.SPEED))
        finite = np.isfinite(low) & np.isfinite(high)  # 0, 0: no limit (an ideal motor without torque_max)
        self.drive_outputs[:] = np.concatenate([s.demand, m.saturated, m.shortfall, np.where(finite, low, 0.0),
                                                np.where(finite, high, 0.0)])

    def advance(self, current_time: float, step_size: float) -> None:
        v = self.io.value
        if self.servo is None:
            self.motor.advance(v(self.COMMAND), v(self.SPEED), step_size)
            return
        self.io.refresh()  # the outputs of the current point (compute), from the inputs set for it
        same_step = step_size == self.held_step()
        self.servo.advance(v(self.COMMAND), v(self.SPEED), v(self.LOAD), step_size, self._rate_reference(),
                           self.drive_step if same_step else None)


class PlantSlave(WorkbenchSlave):
    """The spacecraft with n VSCMGs (SPEC §4-6): parameters, state, integration and outputs shared
    by the Plant (acceleration inputs) and the TorquePlant (motor-torque inputs, SPEC §16)."""

    MODEL = "Plant"
    INPUTS = (  # per unit, held over each step: (name, unit, description)
        ("gamma_ddot", "rad/s2", "Gimbal acceleration of unit {i} [rad/s^2], held over each step"),
        ("Omega_dot", "rad/s2", "Wheel acceleration of unit {i} relative to its gimbal [rad/s^2], held over each "
         "step"),
    )
    TORQUE_OUTPUTS = (  # per unit (labels None): (name, labels, unit, description, display unit)
        ("u_s", None, "N.m", "Wheel motor torque of unit {i} about its spin axis [N m] (inputs of the last step)",
         None),
        ("u_g", None, "N.m", "Gimbal motor torque of unit {i} about its gimbal axis [N m] (inputs of the last step)",
         None),
    )
    ACCELERATION_OUTPUTS = ()
    TORQUE_INPUT = False
    """True: the inputs are motor torques u_s, u_g (SPEC §16), the kernels the torque-input ones."""
    step_function = staticmethod(advance)
    diagnostics_function = staticmethod(diagnostics)

    def declare(self, io):
        n = self.n
        self.layout = StateLayout(n)
        units, axes, quat = unit_labels(n), labels(BODY_AXES), labels(QUATERNION)
        init = table_5_1_initial_state(n)

        declare_spacecraft(io, n)
        io.real("beta_init", "parameter", quat, "1", "Initial attitude quaternion N->B, element {i} (scalar first)",
                start=init.beta)
        io.real("omega_init", "parameter", axes, "rad/s", "Initial body rate relative to N, B component {i} [rad/s]",
                start=init.omega)
        io.real("gamma_init", "parameter", units, "rad", "Initial gimbal angle of unit {i} [rad]", start=init.gamma,
                display_unit="deg")
        io.real("gamma_dot_init", "parameter", units, "rad/s", "Initial gimbal rate of unit {i} [rad/s]",
                start=init.gamma_dot)
        io.real("Omega_init", "parameter", units, "rad/s", "Initial wheel speed of unit {i} relative to its gimbal "
                "[rad/s]", start=init.Omega, display_unit="rpm")
        io.real("tolerance", "parameter", [""], "1", "Local error tolerance of the Dormand-Prince 5(4) sub-steps: "
                "|error| <= tolerance (1 + |x|) per state element", start=DEFAULT_TOLERANCE)

        for name, unit, text in self.INPUTS:
            io.real(name, "input", units, unit, text)
        io.real("tau_d", "input", axes, "N.m", "External disturbance torque, B component {i} [N m]")
        self.held_names = (self.INPUTS[0][0], self.INPUTS[1][0], "tau_d")

        out = {}
        for name, lab, unit, text, disp in (
            ("beta", quat, "1", "Attitude quaternion N->B, element {i} (scalar first)", None),
            ("omega", axes, "rad/s", "Body rate relative to N, B component {i} [rad/s]", None),
            ("gamma", units, "rad", "Gimbal angle of unit {i} [rad]", "deg"),
            ("gamma_dot", units, "rad/s", "Gimbal rate of unit {i} [rad/s]", None),
            ("Omega", units, "rad/s", "Wheel speed of unit {i} relative to its gimbal [rad/s]", "rpm"),
            ("omega_dot", axes, "rad/s2", "Body angular acceleration, B component {i} [rad/s^2] (inputs of the "
             "last step)", None),
            ("H_B", axes, "N.m.s", "Total angular momentum about O, B component {i} [N m s]", None),
            ("H_N", axes, "N.m.s", "Total angular momentum about O, N component {i} [N m s]", None),
            ("H_norm", [""], "N.m.s", "Magnitude of the total angular momentum [N m s]", None),
            ("T_W", [""], "J", "Wheel kinetic energy 1/2 sum I_Ws Omega^2 [J]", None),
            ("P_W", [""], "W", "Wheel power sum I_Ws Omega Omega_dot [W], > 0 charging (inputs of the last step)",
             None),
            ("T_total", [""], "J", "Total rotational kinetic energy of the spacecraft [J]", None),
            ("P_shaft", [""], "W", "Summed motor shaft power sum u_s Omega + u_g gamma_dot [W] (inputs of the last "
             "step)", None),
            *self.TORQUE_OUTPUTS,
            ("I_T", matrix_labels(3, 3), "kg.m2", "Total inertia I_T about O at the current gimbal angles, element "
             "{label} in B [kg m^2]", None),
            *self.ACCELERATION_OUTPUTS,
        ):
            lab = units if lab is None else lab
            held = self.held_names if "last step" in text else ()
            out[name] = io.real(name, "output", lab, unit, text, display_unit=disp, initial_depends_on=held)
        self.out = out
        self.outputs = io.block(list(out))  # every output, written at once by _publish
        self.held_inputs = io.block(list(self.held_names))
        self.x = None
        self.sc = None

    def initialize(self):
        io = self.io
        check_finite(io)
        self.sc = spacecraft_from(io, self.n)
        beta = check_unit_quaternion(io.value("beta_init"), "beta_init[0..3]")
        if not 0.0 < io.value("tolerance")[0] < 1e-3:
            raise ParameterError("tolerance", f"must be in (0, 1e-3); got {io.value('tolerance')[0]:g}")
        self.tolerance = float(io.value("tolerance")[0])
        self.hint = None
        v = io.value
        self.x = self.layout.pack(beta, v("omega_init"), v("gamma_init"), v("gamma_dot_init"), v("Omega_init"))
        # the compiled step where it was built (vscmg_fmu/core/native.py), else the Python kernels
        # (it reads the inputs where the master sets them: a step and its outputs use them at once)
        lib = self.compiled_kernels()
        self.kernel = None if lib is None else PlantKernel(lib, self.sc, self.x, self.held_inputs,
                                                               self.outputs, torque=self.TORQUE_INPUT)
        self._publish(*self._held_inputs(0.0))

    def compute(self):
        if not self.running:  # Initialization Mode: the diagnostics follow the inputs set so far
            self._publish(*self._held_inputs(self.start_time))

    def _held_inputs(self, time):
        """Copies of the inputs held over the next step (a non-finite one is named)."""
        self._check_inputs(time)
        return tuple(self.io.value(name).copy() for name in self.held_names)

    def _check_inputs(self, time):
        if not math.isfinite(float(self.held_inputs.sum())):  # one check for the common case
            for name in self.held_names:
                values = self.io.value(name)
                if not np.all(np.isfinite(values)):
                    j = int(np.argmin(np.isfinite(values)))
                    label = self.io.signals[name].labels[j]
                    raise ValueError(f"{self.MODEL}: input {name}{label} is not finite ({values[j]}) at "
                                     f"t = {time:.9g} s")

    def advance(self, current_time, step_size):
        if self.kernel is not None:  # it checks the held inputs first
            try:
                finite = self.kernel.step(step_size, self.tolerance, publish=True)
            except NonFiniteInput:
                self._check_inputs(current_time)  # names the input
                raise
            except IntegrationError as exc:
                raise ValueError(f"{self.MODEL}: in the step from t = {current_time:.9g} s {exc}") from None
            if not finite:
                raise ValueError(f"{self.MODEL}: the state became non-finite in the step from t = {current_time:.9g} s")
            return
        first, second, tau_d = self._held_inputs(current_time)
        with np.errstate(over="ignore", invalid="ignore"):  # a blow-up is reported below, by name
            try:
                x, hint = self.step_function(self.sc, self.x, first, second, tau_d, step_size, self.tolerance,
                                             self.hint)
            except IntegrationError as exc:
                raise ValueError(f"{self.MODEL}: in the step from t = {current_time:.9g} s {exc}") from None
        if not math.isfinite(float(x.sum())):
            raise ValueError(f"{self.MODEL}: the state became non-finite in the step from t = {current_time:.9g} s")
        self.x, self.hint = x, hint
        self._publish(first, second, tau_d)

    def _publish(self, first, second, tau_d):
        """Write every output at the current state for the held inputs (accelerations or torques)."""
        if self.kernel is not None:  # the same inputs, read where they are set
            self.kernel.publish()
            return
        d = self.diagnostics_function(self.sc, self.x, first, second, tau_d)
        self.outputs[:] = np.concatenate([np.atleast_1d(d[name]) for name in self.out])
