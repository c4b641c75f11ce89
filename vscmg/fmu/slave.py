"""The base of every VSCMG Workbench slave (:class:`WorkbenchSlave`) and the build
configuration it reads from its FMU's resources."""

from __future__ import annotations

import importlib
import json
from pathlib import Path

from pythonfmu import Fmi2Slave

from ..core.errors import ParameterError
from .failures import failure
from .model_description import complete_model_description
from .variables import VariableTable

_ROOT_PACKAGE = __name__.split(".")[0]
"""``vscmg`` in a checkout or an install, ``vscmg_fmu`` inside an FMU."""

DEFAULT_UNITS = 4
"""n of a slave made in-process from the source (no FMU build configuration to read)."""


def build_config(resources: str | None, model: str, n: int | None = None) -> dict:
    """This FMU's build configuration (``n``, ``bundle_id``) from its own resources.

    Read from the FMU's resource folder, not from the loaded bundle, so that FMUs
    built for different n can share one interpreter.  Also fails clearly when the
    ``vscmg_fmu`` code already loaded in this interpreter comes from another build
    (pythonfmu slaves share the host's interpreter, so the first bundle imported
    serves every FMU; bundles of the same code are interchangeable).  Without resources
    (a slave made in-process, as the tests do): the bundle's own configuration inside an
    FMU's bundle, else ``n`` (default DEFAULT_UNITS) from the source.
    """
    loaded = getattr(importlib.import_module(_ROOT_PACKAGE), "BUNDLE_ID", None)  # None: the source package
    if not resources:
        own = Path(__file__).resolve().parent.parent / "build_config.json"
        if loaded is not None and own.is_file():
            return json.loads(own.read_text(encoding="utf-8"))
        return {"n": DEFAULT_UNITS if n is None else int(n), "bundle_id": None}
    path = Path(resources) / "vscmg_fmu" / "build_config.json"
    try:
        own = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise RuntimeError(f"{model}: cannot read its build configuration '{path}': {exc}") from None
    if own.get("bundle_id") != loaded:
        raise RuntimeError(
            f"{model}: this FMU carries VSCMG code bundle {own.get('bundle_id')}, but bundle "
            f"{loaded} of another build is already loaded in this process; "
            "load FMUs built from the same source together (rebuild them with vscmg build-fmus)"
        )
    return own


HOLD_PARAMETER = "h_hold"
REQUIREMENTS = "Runs in the host's Python (pythonfmu): Python >= 3.11 with numpy"
"""What every FMU states in its modelDescription (the bundle refuses older Pythons in one line)."""


class WorkbenchSlave(Fmi2Slave):
    """What every VSCMG Workbench slave shares; a block is :meth:`declare` (its variables),
    :meth:`configure` (parameters -> core models, once per change), :meth:`compute`
    (feedthrough outputs from the current inputs, lazily) and :meth:`advance` (the step).

    ``MODEL`` is the FMU's model name.  ``ParameterError`` from ``configure`` or ``initialize``
    reaches the host attributed to the block (``Plant: parameter 'I_sc': ...``).  Made in-process
    (``Plant(instance_name="p", n=3)``, no resources) a slave is the object a host gets from the
    FMU, with n from the keyword.
    """

    MODEL = ""
    author = "VSCMG Workbench"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = self.MODEL
        self.resources = kwargs.get("resources")
        self.config = build_config(self.resources, self.MODEL, kwargs.get("n"))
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
    def to_xml(self, model_options=dict()):  # noqa: B006 (pythonfmu's signature)
        root = complete_model_description(self.io, super().to_xml(model_options))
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
        from ..core.native import LIBRARY_NAME, library

        if not self.resources:
            return library()
        return library(Path(self.resources) / "vscmg_fmu" / "core" / LIBRARY_NAME)

    # -- the step the plant holds an output for ------------------------------------------
    def declare_hold(self, what: str) -> None:
        """Declare ``h_hold`` for a block whose outputs are held by the plant over a step."""
        from ..core.scenarios import COMMUNICATION_STEP

        self.io.real(HOLD_PARAMETER, "parameter", [""], "s", f"Step [s] the plant holds {what} for, used before the "
                     "first step (then each step's own size)", start=COMMUNICATION_STEP)

    def held_step(self) -> float:
        """The step [s] the current outputs will be held for: the last step's size, or ``h_hold``
        before the first step."""
        return self.last_step if self.last_step is not None else float(self.io.value(HOLD_PARAMETER)[0])
