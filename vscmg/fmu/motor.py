"""The slave of a motor set (WheelMotors, GimbalMotors): acceleration or servo drive."""

from __future__ import annotations

import numpy as np

from ..core.errors import ParameterError
from ..core.scenarios import SERVO_STEP, SERVO_STOP_TIME
from .parameters import check_finite, declare_family_parameters, family_parameters
from .slave import WorkbenchSlave
from .variables import VariableTable, unit_labels


class MotorSlave(WorkbenchSlave):
    """A motor set (docs/model.md §9, §16): the n units' drives.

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
    DEFAULT_EXPERIMENT = (SERVO_STOP_TIME, SERVO_STEP)
    """(stop time, step) [s] a host runs when told nothing else: the servo drives' 1 kHz."""
    INERTIA_DEFAULT = 1.0
    SPEED_LIMITS: tuple[tuple[str, str], ...] = ()

    def declare(self, io: VariableTable) -> None:
        from ..core.drives import DRIVE_MODES

        units, what, family = unit_labels(self.n), self.WHAT, self.FAMILY
        io.choice("model", f"{what.capitalize()} motor model", family.choices(), start="ideal")
        io.choice("drive", f"Drive of the {what} motors: 'acceleration' delivers accelerations to the Plant "
                  "(docs/model.md §9), 'servo' torques to the TorquePlant (docs/model.md §16)", DRIVE_MODES,
                  start="acceleration", reads={"servo": (self.LOAD,)})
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
        # both, one after the other: the compiled servo's output block (kernels.h VSCMG_DRIVE_OUTPUTS_LAYOUT)
        self.servo_outputs = io.block([self.DELIVERED, self.TORQUE, "current", "voltage", "P_elec", "torque_demand",
                                       "saturated", "torque_shortfall", "torque_limit_low", "torque_limit_high"])

    def speed_limits(self) -> tuple[float, float]:
        """(speed_min, speed_max) [rad/s] from the parameters."""
        raise NotImplementedError

    def configure(self) -> None:
        from ..core.actuators import MotorLimits
        from ..core.drives import Servo, ServoGains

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
        self.kernel = None  # the servo in compiled code where it was built (vscmg_fmu/core/native.py)
        lib = self.compiled_kernels() if self.servo is not None else None
        if lib is not None:
            from ..core.native import DriveKernel

            v = self.io.value
            rate = self._rate_reference()
            self.kernel = DriveKernel.for_servo(lib, self.servo, v(self.COMMAND), v(self.SPEED), v(self.LOAD), rate,
                                                self.servo_outputs)

    def _check_step(self, h: float) -> None:
        """The servo's rate loop shrinks its error by (1 - K h) a step (vscmg/core/drives.py): a step
        at or above 2/K diverges.  Refused with the bound, so that no host integrates garbage."""
        gain = self.servo.gains.rate_gain
        if gain * h >= 2.0:
            raise ValueError(f"a communication step of {h:g} s is above the servo's stability bound: "
                             f"{self.RATE_GAIN[0]} = {gain:g} 1/s needs steps below 2/{self.RATE_GAIN[0]} = "
                             f"{2.0 / gain:.3g} s (the torque-input sets run the drives at {SERVO_STEP:g} s)")

    def initialize(self) -> None:
        (self.servo or self.motor).reset()
        if self.kernel is not None:
            self.kernel.reset()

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
        if self.kernel is not None:
            self.kernel.compute(self.held_step())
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
        if self.servo is not None:
            self._check_step(step_size)
        if self.servo is None:
            self.motor.advance(v(self.COMMAND), v(self.SPEED), step_size)
            return
        if self.kernel is not None:
            self.kernel.advance(step_size)
            return
        self.io.refresh()  # the outputs of the current point (compute), from the inputs set for it
        same_step = step_size == self.held_step()
        self.servo.advance(v(self.COMMAND), v(self.SPEED), v(self.LOAD), step_size, self._rate_reference(),
                           self.drive_step if same_step else None)
