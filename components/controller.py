"""Controller FMU: required torque (controller I or II) and VSCMG steering (docs/model.md §7-8).

Direct feedthrough: every output is computed from the current inputs whenever it
is read, so a master can propagate the commands at a communication point before
stepping.  The only state is the electrical power loop's correction (core/power_loop.py,
``power_gain`` > 0), advanced in the step from ``P_ref`` and the measured ``P_meas``; no
output depends on ``P_meas`` at the same point.
"""

import math

import numpy as np

from ..core.control import ControlGains
from ..core.controller import MIN_QUATERNION_NORM, controller_block
from ..core.native import CONTROL_NO_ATTITUDE, CONTROL_OK, INTERFACE, ControllerKernel
from ..core.power_loop import PowerLoop, PowerLoopGains
from ..core.scenarios import Table51
from ..core.steering import SteeringGains
from ..fmu import (
    BODY_AXES,
    QUATERNION,
    WorkbenchSlave,
    check_finite,
    declare_spacecraft,
    labels,
    matrix_labels,
    spacecraft_from,
    unit_labels,
)

MODEL = "Controller"

REFERENCE = ("beta_r", "omega_r", "omega_r_dot", "P_ref")
MEASURED = ("beta_m", "omega_m", "gamma_m", "gamma_dot_m", "Omega_m")
ALL_INPUTS = REFERENCE + MEASURED
# Which inputs each output depends on (union over both laws; see tests/components/test_fmu_dependencies.py).
TORQUE_INPUTS = ("beta_r", "omega_r", "omega_r_dot", "beta_m", "omega_m", "gamma_m")
SINGULARITY_INPUTS = ("beta_r", "omega_r", "beta_m", "omega_m", "gamma_m", "Omega_m")
OUTPUTS = ("gamma_ddot_c", "Omega_dot_c", "gamma_dot_d", "tau_r", "delta", "W_s", "beta_err", "omega_err")
STEERING_INPUTS = tuple(name for name in ALL_INPUTS if name != "gamma_dot_m")  # u does not involve gamma_dot


class Controller(WorkbenchSlave):
    MODEL = MODEL
    description = "Lyapunov attitude controller I/II with weighted VSCMG steering and power tracking"

    def declare(self, io):
        n = self.n
        units, axes, quat = unit_labels(n), labels(BODY_AXES), labels(QUATERNION)
        t51 = Table51()

        io.integer("law", "parameter", "Attitude control law: 1 = controller I (thesis 3.32), 2 = controller II "
                   "(thesis 3.35)", start=1)
        io.real("K", "parameter", matrix_labels(3, 3), "N.m.s/rad", "Rate gain matrix K, element {label} "
                "(symmetric positive definite) [N m s/rad]", start=t51.K.ravel())
        io.real("k", "parameter", [""], "N.m", "Attitude gain k > 0 [N m]", start=t51.k)
        io.real("W_s0", "parameter", [""], "1", "Wheel-mode weight W_s0 > 0 (W_s = W_s0 exp(-mu delta))",
                start=t51.W_s0)
        io.real("W_g0", "parameter", [""], "1", "Gimbal-mode weight W_g0 > 0", start=t51.W_g0)
        io.real("mu", "parameter", [""], "1/(N.m.s)", "Singularity weighting exponent mu >= 0 [1/(N m s)]",
                start=t51.mu)
        io.real("lambda", "parameter", [""], "1/s", "Gimbal rate loop gain lambda > 0 (thesis 3.36) [1/s]",
                start=t51.lam)
        declare_spacecraft(io, n)
        io.real("power_gain", "parameter", [""], "1/s", "Electrical power loop: gain lambda [1/s] on P_ref - P_meas, "
                "the drawn power's error decaying as exp(-lambda t) at any step (0 = no loop: the steering law is "
                "given P_ref)", start=0.0)
        io.real("power_correction_max", "parameter", [""], "W", "Electrical power loop: largest correction |P_cmd - "
                "P_ref| [W] (anti-windup)", start=100.0)

        io.real("beta_r", "input", quat, "1", "Reference attitude quaternion N->R, element {i} (scalar first)",
                start=t51.beta_r)
        io.real("omega_r", "input", axes, "rad/s", "Reference rate of R relative to N, R component {i} [rad/s]")
        io.real("omega_r_dot", "input", axes, "rad/s2", "Time derivative of omega_r, R component {i} [rad/s^2]")
        io.real("P_ref", "input", [""], "W", "Reference wheel power [W], > 0 charging the wheels")
        init = Table51().initial
        io.real("beta_m", "input", quat, "1", "Measured attitude quaternion N->B, element {i} (scalar first)",
                start=init.beta)
        io.real("omega_m", "input", axes, "rad/s", "Measured body rate relative to N, B component {i} [rad/s]")
        io.real("gamma_m", "input", units, "rad", "Measured gimbal angle of unit {i} [rad]",
                start=np.resize(init.gamma, n), display_unit="deg")
        io.real("gamma_dot_m", "input", units, "rad/s", "Measured gimbal rate of unit {i} [rad/s]")
        io.real("Omega_m", "input", units, "rad/s", "Measured wheel speed of unit {i} [rad/s]",
                start=np.resize(init.Omega, n), display_unit="rpm")
        self.P_meas = io.real("P_meas", "input", [""], "W", "Electrical power the wheel motors draw [W] (the power "
                              "loop's feedback, e.g. WheelMotors.P_elec; read in the step only)")

        # gamma_ddot_c[j] = lambda (gamma_dot_d[j] - gamma_dot_m[j]): its own measured rate only
        io.real("gamma_ddot_c", "output", units, "rad/s2", "Commanded gimbal acceleration of "
                                      "unit {i} [rad/s^2]",
                                      element_deps=lambda j: [*STEERING_INPUTS, ("gamma_dot_m", j)])
        for name, lab, unit, text, deps in (
            ("Omega_dot_c", units, "rad/s2", "Commanded wheel acceleration of unit {i} [rad/s^2]", STEERING_INPUTS),
            ("gamma_dot_d", units, "rad/s", "Desired gimbal rate of unit {i} from velocity steering [rad/s]",
             STEERING_INPUTS),
            ("tau_r", axes, "N.m", "Required torque, B component {i} [N m]", TORQUE_INPUTS),
            ("delta", [""], "N.m.s", "Singularity measure: smallest singular value of C1 = [E D] [N m s]",
             SINGULARITY_INPUTS),
            ("W_s", [""], "1", "Wheel-mode weight W_s0 exp(-mu delta)", SINGULARITY_INPUTS),
            ("beta_err", quat, "1", "Attitude error element {i}: beta - beta_r (law 1) or delta_beta of L_BR "
             "(law 2)", ("beta_r", "beta_m")),
        ):
            io.real(name, "output", lab, unit, text, depends_on=deps)
        io.real("omega_err", "output", axes, "rad/s", "Rate error, B component {i}: omega - "
                                   "omega_r (law 1) or omega - L_BR omega_r (law 2) [rad/s]",
                                   element_deps=lambda i: ["beta_r", "omega_r", "beta_m", ("omega_m", i)])
        self.P_cmd = io.real("P_cmd", "output", [""], "W", "Wheel power the steering law is given [W]: P_ref plus "
                             "the power loop's correction", depends_on=("P_ref",))
        self.inputs = io.block(ALL_INPUTS)
        self._P_ref_index = sum(len(v) for v in (io.value(name) for name in REFERENCE[:REFERENCE.index("P_ref")]))
        self.outputs = io.block(OUTPUTS)  # written at once, in this order, by _compute
        # the compiled block reads and writes them: they must be its layouts (kernels.h), else the build fails
        INTERFACE.layouts["CONTROLLER_INPUTS"].check(io.layout(ALL_INPUTS), n, "Controller inputs")
        INTERFACE.layouts["CONTROLLER_OUTPUTS"].check(io.layout(OUTPUTS), n, "Controller outputs")
        self.robust = io.integer("robust_inverse", "output", "Steering inverses that were damped: 0 none, "
                                 "1 C1 W C1^T, 2 C2 P_N C2^T, 3 both", depends_on=STEERING_INPUTS)
        self.valid = io.integer("inputs_valid", "output", "1 when both quaternion inputs are usable (they are "
                                f"normalised); 0 when one has a norm below {MIN_QUATERNION_NORM:g} and all "
                                "commands are zero", depends_on=("beta_r", "beta_m"))

    def configure(self):
        io, v = self.io, self.io.value
        check_finite(io)
        self.sc = spacecraft_from(io, self.n)
        self.gains = ControlGains(K=v("K").reshape(3, 3), k=float(v("k")[0]), law=int(v("law")[0]))
        self.steering = SteeringGains(W_s0=float(v("W_s0")[0]), W_g0=float(v("W_g0")[0]),
                                      mu=float(v("mu")[0]), lam=float(v("lambda")[0]))
        previous = getattr(self, "power_loop", None)
        self.power_loop = PowerLoop(PowerLoopGains(float(v("power_gain")[0]), float(v("power_correction_max")[0])))
        if previous is not None and self.running:  # a parameter changed during the run: keep the correction
            self.power_loop.correction = previous.correction
        # with the power loop the kernel reads a copy of the inputs whose P_ref is the loop's P_cmd
        self.kernel_inputs = self.inputs.copy() if self.power_loop.active else self.inputs
        # the compiled block where it was built (vscmg_fmu/core/native.py), else the Python kernel
        lib = self.compiled_kernels()
        self.kernel = None if lib is None else ControllerKernel(lib, self.sc, self.gains, self.steering,
                                                                self.kernel_inputs, self.outputs)

    def initialize(self):
        self.power_loop.reset()

    def compute(self):
        v = self.io.value
        P_cmd = self.power_loop.command(float(self.inputs[self._P_ref_index]))
        self.P_cmd[0] = P_cmd
        if self.kernel_inputs is not self.inputs:
            self.kernel_inputs[:] = self.inputs
            self.kernel_inputs[self._P_ref_index] = P_cmd
        if self.kernel is not None:  # it checks that every input is finite
            status, robust = self.kernel.compute()
            if status == CONTROL_OK:
                self.valid[0], self.robust[0] = 1, robust
                return
            if status == CONTROL_NO_ATTITUDE:
                self._command_nothing()
                return
            # otherwise an input is not finite (named below) or the Gram matrix lost its digits
            # (the Python kernel's SVD path below)
        if not math.isfinite(float(self.inputs.sum())):
            bad = [name for name in ALL_INPUTS if not np.all(np.isfinite(v(name)))]
            raise ValueError(f"{MODEL}: input {bad[0]} is not finite: {list(v(bad[0]))}")
        result = controller_block(
            self.sc, self.gains, self.steering, v("beta_m"), v("omega_m"), v("gamma_m"), v("gamma_dot_m"),
            v("Omega_m"), v("beta_r"), v("omega_r"), v("omega_r_dot"), P_cmd,
        )
        if result is None:
            self._command_nothing()
            return
        self.valid[0] = 1
        s, e = result.steering, result.error
        self.outputs[:] = np.concatenate([s.gamma_ddot_c, s.Omega_dot_c, s.gamma_dot_d, result.tau_r,
                                          (s.delta, s.W_s), e.beta_error, e.omega_error])
        self.robust[0] = s.robust

    def advance(self, current_time, step_size):
        loop = self.power_loop
        if not loop.active:
            return
        P_meas = float(self.P_meas[0])
        if not math.isfinite(P_meas):
            raise ValueError(f"{MODEL}: input P_meas is not finite: {P_meas}")
        loop.advance(float(self.inputs[self._P_ref_index]), P_meas, step_size)

    def _command_nothing(self):
        """No attitude yet (e.g. a Jacobi master whose connections start at 0): command nothing."""
        self.outputs[:] = 0.0
        self.robust[0] = 0
        self.valid[0] = 0
