"""The slave of the spacecraft (Plant, TorquePlant): parameters, state, integration and outputs."""

from __future__ import annotations

import math

import numpy as np

from ..core.attitude import check_unit_quaternion
from ..core.dynamics import StateLayout, advance, diagnostics
from ..core.errors import ParameterError
from ..core.integrator import DEFAULT_TOLERANCE, IntegrationError
from ..core.native import INTERFACE, NonFiniteInput, PlantKernel
from ..core.scenarios import table_5_1_initial_state
from .parameters import check_finite, declare_spacecraft, spacecraft_from
from .slave import WorkbenchSlave
from .variables import BODY_AXES, QUATERNION, labels, matrix_labels, unit_labels


class PlantSlave(WorkbenchSlave):
    """The spacecraft with n VSCMGs (docs/model.md §4-6): parameters, state, integration and outputs shared
    by the Plant (acceleration inputs) and the TorquePlant (motor-torque inputs, docs/model.md §16)."""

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
    """True: the inputs are motor torques u_s, u_g (docs/model.md §16), the kernels the torque-input ones."""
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
        # the compiled kernels write this block: it must be their layout (kernels.h), else the build fails
        INTERFACE.layouts["TORQUE_PLANT_OUTPUTS" if self.TORQUE_INPUT else "PLANT_OUTPUTS"].check(
            io.layout(list(out)), n, f"{self.MODEL} outputs")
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
