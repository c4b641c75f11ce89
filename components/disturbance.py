"""Disturbance FMU: external torque tau_d in B (docs/model.md §11), the sum of up to three models.

Models (vscmg/core/disturbances.py): none, constant, sinusoidal, table, gravity_gradient,
wheel_imbalance, selected by ``model``, ``model_2`` and ``model_3``.  Direct feedthrough:
tau_d follows the current inputs (attitude, position, inertia, gimbal angles, wheel
speeds) at the current time; after ``do_step(t, h)`` the time is t + h.
"""

import numpy as np

from ..core.disturbances import (
    DISTURBANCES,
    DisturbanceInputs,
    DisturbanceSum,
    model_files,
    torque_dependencies,
    vector_parameters,
)
from ..core.errors import ParameterError
from ..core.spacecraft import default_geometry, table_5_1_spacecraft
from ..fmu import (
    BODY_AXES,
    WorkbenchSlave,
    check_finite,
    declare_family_parameters,
    declare_model_inputs,
    family_parameters,
    labels,
    matrix_labels,
    resolve_file,
    unit_labels,
)

SLOTS = ("model", "model_2", "model_3")


class Disturbance(WorkbenchSlave):
    MODEL = "Disturbance"
    description = "External disturbance torque on the spacecraft: constant, sinusoidal, table, gravity gradient " \
                  "and wheel imbalance, added up"

    def declare(self, io):
        n = self.n
        units, axes = unit_labels(n), labels(BODY_AXES)
        shapes = {"axes": axes, "units": units, "units3": matrix_labels(n, 3)}
        names = DISTURBANCES.choices()
        io.choice("model", "Disturbance model (the torque is the sum of model, model_2 and model_3)", names,
                  start="none")
        for slot in SLOTS[1:]:
            io.choice(slot, "Further disturbance model, added to 'model'", names, start="none")
        for key, info in vector_parameters().items():
            io.real(key, "parameter", shapes[info.shape], info.unit, info.description, start=info.default)
        declare_family_parameters(io, DISTURBANCES)
        g_g, g_s0 = default_geometry(n)
        io.real("g_g", "parameter", matrix_labels(n, 3), "1", "Gimbal axis of unit [j,k] = {label}, component k in "
                "B (models that need the units' axes)", start=g_g.ravel())
        io.real("g_s0", "parameter", matrix_labels(n, 3), "1", "Spin axis at zero gimbal angle of unit [j,k] = "
                "{label}, component k in B (models that need the units' axes)", start=g_s0.ravel())
        for key, text in model_files().items():
            io.string(key, "parameter", text, start="")
        self.declare_hold("tau_d (wheel_imbalance averages over it)")
        # the inputs are those the models declare: a new model's input needs no line here
        self.shapes = declare_model_inputs(io, DISTURBANCES, n)

        self.tau_d = io.real("tau_d", "output", axes, "N.m", "Disturbance torque, B component {i} [N m]",
                             element_deps=torque_dependencies)
        self.time = 0.0

    def configure(self):
        io, v = self.io, self.io.value
        check_finite(io)
        chosen = [io.chosen(slot) for slot in SLOTS]
        params = {key: np.array(v(key)) for key in vector_parameters()}
        params.update(family_parameters(io, DISTURBANCES))
        models = [DISTURBANCES.get(name) for name in chosen]
        for key in {key for model in models for key in model.FILES}:  # the files the chosen models read
            text = str(v(key)[0])
            if not text:
                needing = next(m.NAME for m in models if key in m.FILES)
                raise ParameterError(key, f"model '{needing}' needs the path of a file: {model_files()[key]}")
            params[f"{key}_file"], params[f"{key}_name"] = resolve_file(self.resources, key, text), text
        params["run_span"] = (self.start_time, self.stop_time if self.stop_time is not None else self.start_time)
        geometry = None
        if any(model.NEEDS_GEOMETRY for model in models):  # the units' axes (the inertias do not enter)
            geometry = table_5_1_spacecraft(v("g_g").reshape(self.n, 3), v("g_s0").reshape(self.n, 3))
        self.total = DisturbanceSum([DISTURBANCES.create(name, params, geometry) for name in chosen])

    def initialize(self):
        self.time = self.start_time
        self.total.reset(self.start_time)

    def _inputs(self):
        v = self.io.value
        return DisturbanceInputs(**{key: v(key).reshape(3, 3) if shape == "matrix3" else v(key)
                                    for key, shape in self.shapes.items()})

    def compute(self):
        if self.total.idle:
            self.tau_d[:] = 0.0
            return
        try:
            self.tau_d[:] = self.total.torque(self.time, self.held_step(), self._inputs())
        except ValueError as exc:
            raise ValueError(f"{self.MODEL}: at t = {self.time:.9g} s: {exc}") from None

    def advance(self, current_time, step_size):
        if not self.total.idle:
            self.total.advance(current_time, step_size, self._inputs())
        self.time = current_time + step_size
