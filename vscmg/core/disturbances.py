"""External disturbance torques tau_d [N m] in B (docs/model.md §11); models add up.

Every model implements one interface, :meth:`DisturbanceModel.torque`: the torque it
applies over the step [t, t + h] given the spacecraft state at t
(:class:`DisturbanceInputs`), and :meth:`DisturbanceModel.advance` for models with
state.  ``DISTURBANCES`` holds:

* ``none``: zero;
* ``constant``: tau_d = offset;
* ``sinusoidal``: tau_d,i = offset_i + amplitude_i sin(2 pi frequency_i t + phase_i);
* ``table``: tau_d(t) from a CSV file (columns time, tau_d[1..3]), linear interpolation;
* ``gravity_gradient``: tau = 3 mu / |r|^3  r_B x (I_T r_B), r_B = L_BN r_N / |r_N|,
  from the attitude beta, the position r_N (Reference) and the inertia I_T (Plant);
* ``wheel_imbalance``: each wheel's static imbalance U_s [kg m] (force U_s Omega^2 at
  the wheel position r_W, moment r_W x F about O) and dynamic imbalance U_d [kg m^2]
  (torque U_d Omega^2), both rotating with the wheel angle theta = integral of Omega
  in the plane (g_t, g_g) normal to the spin axis: e(theta) = cos(theta) g_t +
  sin(theta) g_g.  The plant holds tau_d over a step, so the model returns the mean
  over the step, U Omega [sin(theta + Omega h) - sin(theta)] / h, ...: the angular
  impulse is exact at any step; to see the jitter itself use h well below 1/f_wheel.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from .attitude import dcm_from_quaternion
from .csvfile import check_covers, read_columns, table_time
from .errors import ParameterError
from .orbit import MU_EARTH
from .registry import ModelInput, ModelRegistry, ParameterInfo

DISTURBANCES = ModelRegistry("disturbance")


class DisturbanceInputs(SimpleNamespace):
    """The state the disturbance models read, one keyword per input they declare (``INPUTS``;
    SI, B components unless named _N): beta (4,), r_N [m] (3,), I_T [kg m^2] (3, 3), gamma [rad]
    (n,), Omega [rad/s] (n,), and whatever input a new model declares."""


@dataclass(frozen=True)
class VectorParameter:
    """A vector parameter of a model: shape, default and description (unit as in ParameterInfo)."""

    shape: str  # "axes" (3,), "units" (n,), "units3" (n, 3)
    default: float
    unit: str | None
    description: str


class DisturbanceModel:
    """One disturbance.  ``params`` maps names to floats or arrays (see PARAMETERS/VECTORS)."""

    NAME = ""
    CODE = 0  # the stable choice code (registry.py)
    PARAMETERS: dict[str, ParameterInfo] = {}
    VECTORS: dict[str, VectorParameter] = {}
    INPUTS: dict[str, ModelInput] = {}  # what the torque reads (DisturbanceInputs attributes)
    FILES: dict[str, str] = {}  # String parameters naming a file the model reads: name -> description
    NEEDS_GEOMETRY = False  # whether the model needs the units' axes (g_g, g_s0)

    @classmethod
    def torque_dependencies(cls, axis: int) -> list[str | tuple[str, int]]:
        """The inputs (or (input, element) pairs) tau_d[axis] depends on (axis 0..2): every input by default."""
        return list(cls.INPUTS)

    def __init__(self, params: Mapping, geometry=None):
        self.params = params
        self.geometry = geometry  # Spacecraft-like: spin_transverse_axes(gamma) and G_g (3 x n), or None
        self.check()

    def check(self) -> None:
        """Validate the parameters (ParameterError naming one)."""

    def reset(self, t0: float) -> None:
        """Start a run at t0."""

    def torque(self, t: float, h: float, x: DisturbanceInputs) -> np.ndarray:
        raise NotImplementedError

    def advance(self, t: float, h: float, x: DisturbanceInputs) -> None:
        """Advance the model's state over [t, t + h]."""


def _finite(params: Mapping, *names: str) -> None:
    for name in names:
        if not np.all(np.isfinite(params[name])):
            raise ParameterError(name, "must be finite")


@DISTURBANCES.register
class NoDisturbance(DisturbanceModel):
    NAME = "none"
    CODE = 1

    def torque(self, t, h, x):
        return np.zeros(3)


OFFSET = VectorParameter("axes", 0.0, "N.m", "Constant torque (models constant, sinusoidal), B component {i} [N m]")


@DISTURBANCES.register
class ConstantDisturbance(DisturbanceModel):
    NAME = "constant"
    CODE = 2
    VECTORS = {"offset": OFFSET}

    def check(self):
        _finite(self.params, "offset")

    def torque(self, t, h, x):
        return np.array(self.params["offset"], dtype=float)


@DISTURBANCES.register
class SinusoidalDisturbance(DisturbanceModel):
    NAME = "sinusoidal"
    CODE = 3
    VECTORS = {
        "offset": OFFSET,
        "amplitude": VectorParameter("axes", 0.0, "N.m", "Sinusoid amplitude, B component {i} [N m]"),
        "frequency": VectorParameter("axes", 0.0, "Hz", "Sinusoid frequency, B axis {i} [Hz]"),
        "phase": VectorParameter("axes", 0.0, "rad", "Sinusoid phase, B axis {i} [rad]"),
    }

    def check(self):
        _finite(self.params, *self.VECTORS)
        if np.any(np.asarray(self.params["frequency"]) < 0.0):
            raise ParameterError("frequency", "must not be negative")

    def torque(self, t, h, x):
        p = self.params
        return np.asarray(p["offset"]) + np.asarray(p["amplitude"]) * np.sin(
            2.0 * np.pi * np.asarray(p["frequency"]) * t + np.asarray(p["phase"]))


TORQUE_COLUMNS = ("time", "tau_d[1]", "tau_d[2]", "tau_d[3]")


@dataclass(frozen=True)
class TorqueTable:
    """tau_d(t) from a CSV file with a header naming time, tau_d[1..3] (linear interpolation)."""

    time: np.ndarray
    torque: np.ndarray  # (m, 3)
    source: str

    @classmethod
    def from_csv(cls, path: str) -> TorqueTable:
        col = read_columns(path, "table", "disturbance table", TORQUE_COLUMNS)
        return cls(col["time"], np.column_stack([col[f"tau_d[{i}]"] for i in (1, 2, 3)]), str(path))

    def __call__(self, t: float) -> np.ndarray:
        t = table_time(t, self.time, f"disturbance table '{self.source}'")
        return np.array([np.interp(t, self.time, self.torque[:, i]) for i in range(3)])


@DISTURBANCES.register
class TableDisturbance(DisturbanceModel):
    NAME = "table"
    CODE = 4
    FILES = {"table": "CSV file of model 'table' (columns time, tau_d[1..3]); relative paths: working directory, "
                      "then the FMU resources"}

    def check(self):
        """The table: ``table_data`` (a TorqueTable) or read from ``table_file`` (the FMU resolves the
        file parameter), covering ``run_span`` (start, stop) [s] when given."""
        table = self.params.get("table_data")
        if table is None and self.params.get("table_file") is not None:
            table = TorqueTable.from_csv(str(self.params["table_file"]))
            start, stop = self.params.get("run_span", (None, None))
            if start is not None:
                check_covers(table.time, start, stop, "table",
                             f"disturbance table '{self.params.get('table_name', self.params['table_file'])}'")
        if table is None:
            raise ParameterError("table", "model 'table' needs the path of a CSV file (time, tau_d[1..3])")
        self.table = table

    def torque(self, t, h, x):
        return self.table(t)


@DISTURBANCES.register
class GravityGradient(DisturbanceModel):
    NAME = "gravity_gradient"
    CODE = 5
    PARAMETERS = {"mu_earth": ParameterInfo(MU_EARTH, "m3/s2", "Gravitational parameter of the central body "
                                            "(gravity gradient) [m^3/s^2]")}
    INPUTS = {
        "beta": ModelInput("quaternion", "1", "Attitude quaternion N->B, element {i} (gravity gradient)",
                           (1.0, 0.0, 0.0, 0.0)),
        "r_N": ModelInput("axes", "m", "Spacecraft position, N component {i} [m] (gravity gradient)",
                          display_unit="km"),
        "I_T": ModelInput("matrix3", "kg.m2", "Total inertia, element {label} in B [kg m^2] (gravity gradient)"),
    }

    @classmethod
    def torque_dependencies(cls, axis):
        # tau_i = k (r x I r)_i involves the rows of I_T other than row i
        return ["beta", "r_N", *[("I_T", 3 * r + c) for r in range(3) for c in range(3) if r != axis]]

    def check(self):
        if not self.params["mu_earth"] > 0.0:
            raise ParameterError("mu_earth", "must be positive")

    def torque(self, t, h, x):
        return gravity_gradient_torque(self.params["mu_earth"], x.beta, x.r_N, x.I_T)


def gravity_gradient_torque(mu: float, beta, r_N, I_T) -> np.ndarray:
    """tau = 3 mu / |r|^3 r_B x (I_T r_B) [N m] in B, r_B the unit position vector in B."""
    r_N = np.asarray(r_N, dtype=float)
    r = float(np.linalg.norm(r_N))
    if not r > 0.0:
        raise ValueError("gravity gradient: the position r_N is the zero vector (is Reference.r_N connected?)")
    r_B = dcm_from_quaternion(np.asarray(beta, dtype=float)) @ (r_N / r)
    return 3.0 * mu / r**3 * np.cross(r_B, np.asarray(I_T, dtype=float) @ r_B)


@DISTURBANCES.register
class WheelImbalance(DisturbanceModel):
    NAME = "wheel_imbalance"
    CODE = 6
    VECTORS = {
        "U_s": VectorParameter("units", 0.0, "kg.m", "Static imbalance of wheel {i} [kg m]"),
        "U_d": VectorParameter("units", 0.0, "kg.m2", "Dynamic imbalance of wheel {i} [kg m^2]"),
        "r_W": VectorParameter("units3", 0.0, "m", "Position of wheel [j,k] = {label} about O, component k in B [m] "
                               "(lever arm of the static imbalance force)"),
        "theta_init": VectorParameter("units", 0.0, "rad", "Wheel {i} angle at the start [rad]"),
    }
    INPUTS = {
        "gamma": ModelInput("units", "rad", "Gimbal angle of unit {i} [rad] (wheel imbalance)", display_unit="deg"),
        "Omega": ModelInput("units", "rad/s", "Wheel speed of unit {i} [rad/s] (wheel imbalance)",
                            display_unit="rpm"),
    }
    NEEDS_GEOMETRY = True

    def check(self):
        _finite(self.params, *self.VECTORS)
        if self.geometry is None:
            raise ParameterError("model", "wheel_imbalance needs the unit geometry g_g, g_s0")

    def reset(self, t0):
        self.theta = np.array(self.params["theta_init"], dtype=float)

    def torque(self, t, h, x):
        Omega = np.asarray(x.Omega, dtype=float)
        theta = self.theta
        if h > 0.0:  # mean of Omega^2 (cos, sin)(theta + Omega s) over [0, h]
            c = Omega * (np.sin(theta + Omega * h) - np.sin(theta)) / h
            s = Omega * (np.cos(theta) - np.cos(theta + Omega * h)) / h
        else:
            c, s = Omega**2 * np.cos(theta), Omega**2 * np.sin(theta)
        _, G_t = self.geometry.spin_transverse_axes(np.asarray(x.gamma, dtype=float))
        G_g = self.geometry.G_g
        e = G_t * c + G_g * s  # 3 x n: Omega^2 e(theta), step-averaged
        U_s, U_d = np.asarray(self.params["U_s"]), np.asarray(self.params["U_d"])
        r_W = np.asarray(self.params["r_W"]).reshape(-1, 3)
        force = e * U_s  # 3 x n [N]
        return (e * U_d).sum(axis=1) + np.cross(r_W, force.T).sum(axis=0)

    def advance(self, t, h, x):
        self.theta = np.mod(self.theta + np.asarray(x.Omega, dtype=float) * h, 2.0 * np.pi)


class DisturbanceSum:
    """The models selected together; tau_d is their sum."""

    def __init__(self, models: list[DisturbanceModel]):
        names = [m.NAME for m in models if m.NAME != "none"]
        for name in set(names):
            if names.count(name) > 1:
                raise ParameterError("model_2", f"model '{name}' is selected twice")
        if "constant" in names and "sinusoidal" in names:
            raise ParameterError("model_2", "'sinusoidal' already adds 'offset': do not select 'constant' too")
        self.models = models
        self._acting = [m for m in models if m.NAME != "none"]

    @property
    def idle(self) -> bool:
        """Whether every selected model is 'none' (tau_d = 0 whatever the inputs)."""
        return not self._acting

    @property
    def uses(self) -> set[str]:
        return {u for m in self.models for u in m.INPUTS}

    def reset(self, t0: float) -> None:
        for m in self.models:
            m.reset(t0)

    def torque(self, t: float, h: float, x: DisturbanceInputs | None) -> np.ndarray:
        """The summed torque [N m] in B (``x`` may be None when ``idle``)."""
        total = np.zeros(3)
        for m in self._acting:
            total = total + m.torque(t, h, x)
        return total

    def advance(self, t: float, h: float, x: DisturbanceInputs | None) -> None:
        for m in self._acting:
            m.advance(t, h, x)


def _union(attribute: str) -> dict:
    out: dict = {}
    for name in DISTURBANCES.names():
        for key, info in getattr(DISTURBANCES.get(name), attribute).items():
            out.setdefault(key, info)
    return out


def model_inputs() -> dict[str, ModelInput]:
    """Union of every model's inputs (first declaration wins): the Disturbance FMU's inputs."""
    return DISTURBANCES.inputs()


def model_files() -> dict[str, str]:
    """Union of every model's file parameters: name -> description."""
    return _union("FILES")


def torque_dependencies(axis: int) -> list[str | tuple[str, int]]:
    """What tau_d[axis] may depend on, whichever models are chosen (the FMU's ModelStructure)."""
    out: list = []
    for name in DISTURBANCES.names():
        for item in DISTURBANCES.get(name).torque_dependencies(axis):
            if item not in out:
                out.append(item)
    return out


def vector_parameters() -> dict[str, VectorParameter]:
    """Union of every model's vector parameters (first declaration wins)."""
    out: dict[str, VectorParameter] = {}
    for name in DISTURBANCES.names():
        for key, info in DISTURBANCES.get(name).VECTORS.items():
            out.setdefault(key, info)
    return out


__all__ = ["DISTURBANCES", "DisturbanceInputs", "DisturbanceSum", "ModelInput", "gravity_gradient_torque", "math",
           "model_files", "model_inputs", "torque_dependencies"]
