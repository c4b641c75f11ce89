"""The compiled kernels of ``kernels.c`` through ctypes, where they were built.

``vscmg build-fmus`` compiles ``kernels.c`` with the C compiler it finds (``$CC``, ``cc``,
``gcc`` or ``clang``) into ``_kernels<suffix>`` next to this module inside each FMU's
bundle.  Where no compiler was present, the library does not load on this platform, or
``VSCMG_NATIVE=0`` is set, :func:`library` returns None and the blocks use the Python
kernels (``dynamics``, ``integrator``, ``controller``, ``pointing``, ``drives`` on the ``actuators``
motor models), which remain the reference:
``tests/core/test_native.py`` checks the two against each other.  The interface (argument types,
status codes, buffer layouts) is declared once, in ``kernels.h`` (``kernel_interface``).

:class:`PlantKernel`, :class:`ControllerKernel` and :class:`DriveKernel` bind the FMU's fixed buffers (state,
held inputs, the outputs block) once, so a step is one foreign call without conversions.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from .errors import WorkbenchError
from .integrator import MAX_SUBSTEPS, IntegrationError
from .kernel_interface import read as read_interface
from .spacecraft import Spacecraft

SOURCE = Path(__file__).with_name("kernels.c")
LIBRARY_NAME = "_kernels" + {"win32": ".dll", "darwin": ".dylib"}.get(sys.platform, ".so")
DISABLE_VARIABLE = "VSCMG_NATIVE"
"""Set to 0 to run the Python kernels even where the compiled ones are present."""

INTERFACE = read_interface()
"""kernels.h: every constant, buffer layout and function of the compiled kernels."""
_C = INTERFACE.constants
_STEP_ERRORS = {
    _C["STEP_DIVERGED"]: "the state became non-finite (diverging) within a step of {h:g} s",
    _C["STEP_TOO_MANY"]: "more than {max_substeps} sub-steps in a step of {h:g} s",
    _C["STEP_TOO_LARGE"]: "the state has more elements than the compiled kernel supports",
}
STEP_NOT_FINITE = _C["STEP_NOT_FINITE"]
STEP_INPUT_NOT_FINITE = _C["STEP_INPUT_NOT_FINITE"]
MAX_UNITS = _C["MAX_UNITS"]


class NonFiniteInput(WorkbenchError, ValueError):
    """A held input of the compiled Plant step is NaN or infinite (the step was not taken)."""


CONTROL_OK, CONTROL_GRAM_LOST, CONTROL_NO_ATTITUDE, CONTROL_NOT_FINITE = (
    _C[f"CONTROL_{name}"] for name in ("OK", "GRAM_LOST", "NO_ATTITUDE", "NOT_FINITE"))

_loaded: dict[str, ctypes.CDLL | None] = {}


def compilers() -> list[str]:
    """C compilers to try, in order: $CC, cc, gcc, clang (those on the PATH)."""
    names = [os.environ["CC"]] if os.environ.get("CC") else []
    names += ["cc", "gcc", "clang"]
    return [name for name in dict.fromkeys(names) if shutil.which(name)]


def build(directory: str | Path, quiet: bool = True) -> Path | None:
    """Compile ``kernels.c`` into ``directory/_kernels<suffix>``; None (and why, unless
    ``quiet``) when no compiler is present or none succeeds."""
    target = Path(directory) / LIBRARY_NAME
    errors = []
    for cc in compilers():
        with tempfile.TemporaryDirectory(prefix=f"vscmg-cc-{os.getpid()}-") as tmp:
            out = Path(tmp) / LIBRARY_NAME
            cmd = [cc, "-O2", "-std=c99", "-fPIC", "-shared", "-o", str(out), str(SOURCE), "-lm"]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode == 0 and out.is_file():
                shutil.copyfile(out, target)
                return target
            errors.append(f"{cc}: {proc.stderr.strip() or proc.returncode}")
    if not quiet:
        reason = "; ".join(errors) if errors else "no C compiler ($CC, cc, gcc, clang) on the PATH"
        print(f"kernels.c not compiled ({reason}); the FMUs use the Python kernels", file=sys.stderr)
    return None


def library(path: str | Path | None = None) -> ctypes.CDLL | None:
    """The compiled kernels (``path``, default next to this module), or None where they are
    absent, fail to load or are disabled by ``VSCMG_NATIVE=0``."""
    if os.environ.get(DISABLE_VARIABLE, "1").strip() == "0":
        return None
    file = str(Path(path) if path is not None else Path(__file__).with_name(LIBRARY_NAME))
    if file not in _loaded:
        lib = None
        if os.path.isfile(file):
            try:
                lib = _declare(ctypes.CDLL(file))
            except (OSError, AttributeError):
                lib = None
        _loaded[file] = lib
    return _loaded[file]


_CTYPES = {"int": ctypes.c_int, "double": ctypes.c_double, "pointer": ctypes.c_void_p, "void": None}


def _declare(lib: ctypes.CDLL) -> ctypes.CDLL:
    """Every function of kernels.h with its argument and result types."""
    for function in INTERFACE.functions.values():
        bound = getattr(lib, function.name)
        bound.argtypes = [_CTYPES[a] for a in function.arguments]
        bound.restype = _CTYPES[function.returns]
    return lib


def spacecraft_constants(sc: Spacecraft) -> np.ndarray:
    """The kernels' constants of ``sc``: I_fixed's upper triangle, then per unit s0 t0 g J_s J_t J_g I_Ws."""
    k = sc.kernel_constants
    (a11, a12, a13), (_, a22, a23), (_, _, a33) = k.I_fixed
    values = [a11, a12, a13, a22, a23, a33]
    for s0, t0, g, J_s, J_t, J_g, I_Ws in k.units:
        values += [*s0, *t0, *g, J_s, J_t, J_g, I_Ws]
    return _laid_out(values, "CONSTANTS", sc.n)


def _laid_out(values, layout: str, n: int = 0) -> np.ndarray:
    """``values`` as a float64 buffer, checked against VSCMG_<layout>_LAYOUT of kernels.h."""
    array = np.array(values, dtype=float)
    if array.shape != (INTERFACE.layouts[layout].size(n),):
        raise RuntimeError(f"{len(array)} values do not match VSCMG_{layout}_LAYOUT in kernels.h")
    return array


def _address(array: np.ndarray) -> int:
    if array.dtype != np.float64 or not array.flags.c_contiguous:
        raise ValueError("the compiled kernels need contiguous float64 buffers")
    return array.ctypes.data


class PlantKernel:
    """One Plant's step and outputs in compiled code, on buffers bound once.

    ``x`` (7 + 3n) is advanced in place; ``held`` = [gamma_ddot(n), Omega_dot(n), tau_d(3)] are
    the inputs held over the step, read at each call; ``outputs`` receives ``dynamics.diagnostics`` in the Plant
    FMU's order (kernels.h, VSCMG_PLANT_OUTPUTS_LAYOUT).  With ``torque=True`` the torque-input plant
    (docs/model.md §16):
    ``held`` = [u_s(n), u_g(n), tau_d(3)] and ``outputs`` = ``dynamics.torque_diagnostics`` in the TorquePlant
    FMU's order (VSCMG_TORQUE_PLANT_OUTPUTS_LAYOUT).
    """

    def __init__(self, lib: ctypes.CDLL, sc: Spacecraft, x: np.ndarray, held: np.ndarray, outputs: np.ndarray,
                 torque: bool = False):
        n = sc.n
        size = INTERFACE.layouts["TORQUE_PLANT_OUTPUTS" if torque else "PLANT_OUTPUTS"].size(n)
        if x.shape != (INTERFACE.layouts["STATE"].size(n),) or held.shape != (2 * n + 3,) or outputs.shape != (size,):
            raise ValueError("PlantKernel: buffer sizes do not match the spacecraft")
        self._lib, self.n = lib, n
        self._step = lib.vscmg_torque_plant_step if torque else lib.vscmg_plant_step
        self._outputs = lib.vscmg_torque_plant_outputs if torque else lib.vscmg_plant_outputs
        self._constants = spacecraft_constants(sc)
        self.x, self.held, self.outputs = x, held, outputs
        self._hint = ctypes.c_double(0.0)
        self._substeps = ctypes.c_int(0)
        self._evaluations = ctypes.c_longlong(0)
        base = _address(held)
        self._args = (n, _address(self._constants), _address(x), base, base + 8 * n, base + 16 * n)
        self._step_refs = (ctypes.addressof(self._hint), ctypes.addressof(self._substeps),
                           ctypes.addressof(self._evaluations))
        self._out = _address(outputs)

    def step(self, h: float, tol: float, max_substeps: int = MAX_SUBSTEPS, publish: bool = False) -> bool:
        """Advance ``x`` by h [s] (and write the outputs there if ``publish``); False if the new
        state is not finite (``x`` is then left as it was); IntegrationError as in Python."""
        hint, substeps, evaluations = self._step_refs
        status = self._step(*self._args, h, tol, hint, max_substeps, substeps, evaluations,
                            self._out if publish else None)
        if status == STEP_NOT_FINITE:
            return False
        if status == STEP_INPUT_NOT_FINITE:
            raise NonFiniteInput("a held input is not finite")
        if status:
            raise IntegrationError(_STEP_ERRORS[status].format(h=h, max_substeps=max_substeps))
        return True

    @property
    def evaluations(self) -> int:
        """Derivative evaluations made by every ``step`` so far (accepted and rejected sub-steps)."""
        return self._evaluations.value

    def publish(self) -> None:
        """Write the outputs at ``x`` for the ``held`` inputs."""
        self._outputs(*self._args, self._out)


class ControllerKernel:
    """The Controller block in compiled code on its FMU's input and output blocks.

    ``inputs``: beta_r(4) omega_r(3) omega_r_dot(3) P_ref beta_m(4) omega_m(3) gamma_m(n)
    gamma_dot_m(n) Omega_m(n); ``outputs``: gamma_ddot_c(n) Omega_dot_c(n) gamma_dot_d(n) tau_r(3)
    delta W_s beta_err(4) omega_err(3).
    """

    def __init__(self, lib: ctypes.CDLL, sc: Spacecraft, gains, steering, inputs: np.ndarray, outputs: np.ndarray):
        from .controller import MIN_QUATERNION_NORM
        from .steering import CONDITION_LIMIT, POWER_PIVOT_LIMIT

        n = sc.n
        layouts = INTERFACE.layouts
        if (inputs.shape != (layouts["CONTROLLER_INPUTS"].size(n),)
                or outputs.shape != (layouts["CONTROLLER_OUTPUTS"].size(n),)):
            raise ValueError("ControllerKernel: buffer sizes do not match the spacecraft")
        self._lib = lib
        self._constants = spacecraft_constants(sc)
        self._gains = _laid_out([*np.asarray(gains.K, float).ravel(), gains.k, float(gains.law)], "CONTROLLER_GAINS")
        self._steering = _laid_out([steering.W_s0, steering.W_g0, steering.mu, steering.lam, CONDITION_LIMIT,
                                    POWER_PIVOT_LIMIT, MIN_QUATERNION_NORM], "CONTROLLER_STEERING")
        self._robust = ctypes.c_int(0)
        self._args = (n, _address(self._constants), _address(self._gains), _address(self._steering),
                      _address(inputs), _address(outputs), ctypes.addressof(self._robust))

    def compute(self) -> tuple[int, int]:
        """(status, robust flags): CONTROL_OK, CONTROL_GRAM_LOST (outputs not written: use the
        Python kernel), CONTROL_NO_ATTITUDE (a quaternion input is too short) or
        CONTROL_NOT_FINITE (an input is NaN or infinite)."""
        status = self._lib.vscmg_controller(*self._args)
        return status, self._robust.value


class CompiledPointing:
    """A :class:`pointing.TargetPointing` evaluated by ``vscmg_pointing``: the same call,
    ``(beta_r, omega_r, omega_r_dot) = pointing(t)``, and the orbit position of the last call."""

    def __init__(self, lib: ctypes.CDLL, pointing):
        from .pointing import SINGULAR_LIMIT

        orbit = pointing.orbit
        a, root, h, P, Q = orbit._constants
        self.pointing = pointing
        self._lib = lib
        self._orbit = _laid_out([a, orbit.eccentricity, orbit.mean_motion, orbit.mean_anomaly, orbit.mu, root, h,
                                 *P, *Q], "POINTING_ORBIT")
        self._target = _laid_out([*np.asarray(pointing.target, float), pointing.earth_rate,
                                  *np.asarray(pointing.sun, float), SINGULAR_LIMIT], "POINTING_TARGET")
        self._out = np.zeros(INTERFACE.layouts["POINTING_OUTPUTS"].size(0))
        self._size = ctypes.c_double(0.0)
        self._args = (_address(self._orbit), _address(self._target))
        self._refs = (_address(self._out), ctypes.addressof(self._size))
        self._at: float | None = None

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._lib.vscmg_pointing(*self._args, t, *self._refs):
            self._at = None
            from .pointing import singular_pointing

            raise singular_pointing(t, self._size.value)
        self._at = t
        out = self._out
        return out[0:4].copy(), out[4:7].copy(), out[7:10].copy()

    def position(self, t: float) -> np.ndarray:
        """The spacecraft position [m] in N at t (from the last call when it was at t)."""
        return self._out[10:13].copy() if self._at == t else np.array(self.pointing.orbit.state(t)[0])



class DriveKernel:
    """A servo drive (drives.Servo on its motor model) in compiled code on its FMU's buffers.

    ``command``, ``speed``, ``load`` and ``rate_reference`` (None: the reference integrated from
    the commands) are the FMU's input arrays, read at each call; ``outputs`` is its output block
    in VSCMG_DRIVE_OUTPUTS_LAYOUT order (the delivered acceleration, torque, current, voltage,
    P_elec, then the demand, saturation, shortfall and torque limits).  :meth:`for_servo` gives
    None for a motor model the kernel does not know (the servo then runs in Python).
    """

    def __init__(self, lib: ctypes.CDLL, parameters: np.ndarray, steady_start: bool, command: np.ndarray,
                 speed: np.ndarray, load: np.ndarray, rate_reference: np.ndarray | None, outputs: np.ndarray):
        n = len(command)
        layouts = INTERFACE.layouts
        if (parameters.shape != (layouts["DRIVE_PARAMETERS"].size(n),)
                or outputs.shape != (layouts["DRIVE_OUTPUTS"].size(n),)
                or any(a is not None and a.shape != (n,) for a in (speed, load, rate_reference))):
            raise ValueError("DriveKernel: buffer sizes do not match the motor set")
        self._lib, self.n, self._steady_start = lib, n, steady_start
        self._parameters = parameters
        self.state = np.zeros(layouts["DRIVE_STATE"].size(n))
        self.reset()
        self._args = (n, _address(parameters), _address(self.state), _address(command), _address(speed),
                      _address(load), None if rate_reference is None else _address(rate_reference))
        self._out = _address(outputs)

    @classmethod
    def for_servo(cls, lib: ctypes.CDLL, servo, command, speed, load, rate_reference, outputs) -> DriveKernel | None:
        from .actuators import FRICTION_SPEED, DcMotor, GainMotor, IdealMotor

        motor, gains = servo.motor, servo.gains
        kind = type(motor)
        if issubclass(kind, DcMotor):
            model, p = _C["DRIVE_MODEL_DC"], motor.params
            dc = [p["k_t"], p["k_e"], p["R"], p["L"], p["V_max"], p["i_max"], p["friction_coulomb"],
                  p["friction_viscous"], motor.ratio, motor.efficiency]
            effective = motor.effective_inertia
        elif kind in (IdealMotor, GainMotor):
            model = _C["DRIVE_MODEL_GAIN" if kind is GainMotor else "DRIVE_MODEL_IDEAL"]
            dc = [1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0]  # unused (k_t, R, L, ratio, efficiency 1)
            effective = motor.inertia
        else:
            return None  # a model of another's: its Python
        limits = motor.limits
        units = np.column_stack([motor.inertia, effective]).ravel()
        values = [model, float(servo._exact), float(gains.friction_compensation), gains.rate_gain, limits.torque_max,
                  limits.speed_min, limits.speed_max, motor.params.get("gain", 1.0), *dc, FRICTION_SPEED, *units]
        steady = model == _C["DRIVE_MODEL_DC"] and motor.params["armature_start"] == 1.0
        return cls(lib, _laid_out(values, "DRIVE_PARAMETERS", len(motor.inertia)), steady, command, speed, load,
                   rate_reference, outputs)

    def reset(self) -> None:
        """The start of a run: the armatures at rest (or running), no integrated reference."""
        self.state[:] = 0.0
        self.state[0] = 1.0 if self._steady_start else 0.0

    def compute(self, h: float) -> None:
        """The outputs for the current inputs, held over a step of h [s]."""
        self._lib.vscmg_drive(*self._args, h, 0, self._out)

    def advance(self, h: float) -> None:
        """The state over the step [t, t + h] for the current inputs."""
        self._lib.vscmg_drive(*self._args, h, 1, None)


def mekf_propagate(lib: ctypes.CDLL, estimator, omega_m: np.ndarray, h: float) -> None:
    """``estimator.propagate(omega_m, h)`` (estimator.AttitudeEstimator) in compiled code: its
    ``beta`` and ``P`` advanced in place."""
    beta, P = estimator.beta, estimator.P
    if not (beta.flags.writeable and P.flags.writeable and P.shape == (6, 6)):
        raise ValueError("mekf_propagate: the estimator's beta and P must be writable, P 6x6")
    lib.vscmg_mekf_propagate(_address(np.ascontiguousarray(omega_m, dtype=float)), _address(estimator.bias),
                             _address(beta), _address(P), h, estimator.sigma_v ** 2, estimator.sigma_u ** 2)
