"""Sensors FMU: true plant state -> measured state (docs/model.md §10; models ideal and realistic).

Direct feedthrough: each measured element follows the same element of the true state
whenever it is read; the realistic model's noise samples, biases and hold/backlash/
hysteresis states change only in ``do_step``.
"""

import zlib

from ..core import sensors
from ..core.errors import ParameterError
from ..core.scenarios import COMMUNICATION_STEP, table_5_1_initial_state
from ..fmu import (
    BODY_AXES,
    QUATERNION,
    WorkbenchSlave,
    declare_family_parameters,
    declare_model_inputs,
    family_parameters,
    labels,
    unit_labels,
)


class Sensors(WorkbenchSlave):
    MODEL = "Sensors"
    description = "Star tracker, gyro, gimbal encoders and wheel tachometers: ideal or realistic (noise, bias, " \
                  "quantisation, saturation, hysteresis, backlash)"

    def declare(self, io):
        n = self.n
        units, axes, quat = unit_labels(n), labels(BODY_AXES), labels(QUATERNION)
        init = table_5_1_initial_state(n)
        io.choice("model", "Sensor model: ideal (measurement = true state) or realistic (the errors set by the "
                  "other parameters; each 0 = off)", sensors.SENSORS.choices(), start="ideal")
        io.integer("seed", "parameter", "Seed of the realistic model's random numbers (the same seed and instance "
                   "name give the same run)", start=1)
        io.real("h_sample", "parameter", [""], "s", "Sampling interval [s] before the first step (then each step's "
                "size): sets the per-sample gyro angle-random-walk noise", start=COMMUNICATION_STEP)
        declare_family_parameters(io, sensors.SENSORS)
        spec = {
            "beta": (quat, "1", "attitude quaternion N->B, element {i} (scalar first)", None),
            "omega": (axes, "rad/s", "body rate relative to N, B component {i} [rad/s]", None),
            "gamma": (units, "rad", "gimbal angle of unit {i} [rad]", "deg"),
            "gamma_dot": (units, "rad/s", "gimbal rate of unit {i} [rad/s]", None),
            "Omega": (units, "rad/s", "wheel speed of unit {i} [rad/s]", "rpm"),
        }
        for name in sensors.CHANNELS:
            lab, unit, text, disp = spec[name]
            io.real(name, "input", lab, unit, "True " + text, start=getattr(init, name), display_unit=disp)
        for name in sensors.CHANNELS:
            lab, unit, text, disp = spec[name]
            deps = ["beta"] if name == "beta" else None  # the star tracker rotates the whole quaternion
            io.real(name + "_m", "output", lab, unit, "Measured " + text, display_unit=disp,
                    element_deps=(lambda i, d=deps: d) if deps else (lambda i, name=name: [(name, i)]))
        # inputs its models read beyond the true state: a new model's input needs no line here
        self.model_inputs = declare_model_inputs(io, sensors.SENSORS, n)
        self.inputs = io.block(list(sensors.CHANNELS))
        self.outputs = io.block([c + "_m" for c in sensors.CHANNELS])
        self.gyro_bias = io.real("gyro_bias", "output", axes, "rad/s", "The gyro's true bias now, B component {i} "
                                 "[rad/s] (for judging an estimator; 0 for ideal sensors)")
        self.time = None

    def configure(self):
        v = self.io.value
        h = float(v("h_sample")[0])
        if not h > 0.0:
            raise ParameterError("h_sample", f"must be positive; got {h:g}")
        stream = zlib.crc32(self.component_name.encode())  # two instances never share a stream
        params = family_parameters(self.io, sensors.SENSORS)
        self.model = sensors.SENSORS.create(self.io.chosen("model"), self.n, params, seed=int(v("seed")[0]),
                                            stream=stream, h=h)
        self.model.inputs = {key: v(key) for key in self.model_inputs}

    def _state(self):
        v = self.io.value
        return sensors.Measurement(*(v(name) for name in sensors.CHANNELS))

    def initialize(self):
        self.time = self.start_time
        self.model.reset(self.start_time, self._state())

    def compute(self):
        try:
            self.model.measure_into(self.inputs, self.time, self.outputs)
            self.gyro_bias[:] = self.model.gyro_bias
        except ValueError as exc:
            raise ValueError(f"{self.MODEL}: at t = {self.time:.9g} s: {exc}") from None

    def advance(self, current_time, step_size):
        if self.model.STATEFUL:
            self.model.advance(self._state(), current_time, step_size)
        self.time = current_time + step_size
