"""Disturbance FMU: external torque tau_d in B (SPEC §11), the sum of up to three models.

Models (vscmg/core/disturbances.py): none, constant, sinusoidal, table, gravity_gradient,
wheel_imbalance, selected by ``model``, ``model_2`` and ``model_3``.  Direct feedthrough:
tau_d follows the current inputs (attitude, position, inertia, gimbal angles, wheel
speeds) at the current time; after ``do_step(t, h)`` the time is t + h.
"""

import numpy as np

from ..core.csvfile import check_covers
from ..core.disturbances import (
    DISTURBANCES,
    DisturbanceInputs,
    DisturbanceSum,
    TorqueTable,
    vector_parameters,
)
from ..core.errors import ParameterError
from ..core.spacecraft import default_geometry, table_5_1_spacecraft
from ..fmu import (
    BODY_AXES,
    QUATERNION,
    WorkbenchSlave,
    check_finite,
    declare_family_parameters,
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
                "B (wheel_imbalance)", start=g_g.ravel())
        io.real("g_s0", "parameter", matrix_labels(n, 3), "1", "Spin axis at zero gimbal angle of unit [j,k] = "
                "{label}, component k in B (wheel_imbalance)", start=g_s0.ravel())
        io.string("table", "parameter", "CSV file of model 'table' (columns time, tau_d[1..3]); relative paths: "
                  "working directory, then the FMU resources", start="")
        self.declare_hold("tau_d (wheel_imbalance averages over it)")
        io.real("beta", "input", labels(QUATERNION), "1", "Attitude quaternion N->B, element {i} (gravity gradient)",
                start=np.array([1.0, 0.0, 0.0, 0.0]))
        io.real("r_N", "input", axes, "m", "Spacecraft position, N component {i} [m] (gravity gradient)",
                display_unit="km")
        io.real("I_T", "input", matrix_labels(3, 3), "kg.m2", "Total inertia, element {label} in B [kg m^2] "
                "(gravity gradient)")
        io.real("gamma", "input", units, "rad", "Gimbal angle of unit {i} [rad] (wheel imbalance)", display_unit="deg")
        io.real("Omega", "input", units, "rad/s", "Wheel speed of unit {i} [rad/s] (wheel imbalance)",
                display_unit="rpm")
        def uses(i: int) -> list:
            # tau_i = k (r x I r)_i involves the rows of I_T other than row i
            inertia = [("I_T", 3 * r + c) for r in range(3) for c in range(3) if r != i]
            return ["beta", "r_N", *inertia, "gamma", "Omega"]

        self.tau_d = io.real("tau_d", "output", axes, "N.m", "Disturbance torque, B component {i} [N m]",
                             element_deps=uses)
        self.time = 0.0

    def configure(self):
        io, v = self.io, self.io.value
        check_finite(io)
        chosen = [io.chosen(slot) for slot in SLOTS]
        params = {key: np.array(v(key)) for key in vector_parameters()}
        params.update(family_parameters(io, DISTURBANCES))
        text = str(v("table")[0])
        if "table" in chosen:
            if not text:
                raise ParameterError("table", "model 'table' needs the path of a CSV file (time, tau_d[1..3])")
            table = TorqueTable.from_csv(str(resolve_file(self.resources, "table", text)))
            end = self.stop_time if self.stop_time is not None else self.start_time
            check_covers(table.time, self.start_time, end, "table", f"disturbance table '{text}'")
            params["table_data"] = table
        geometry = None
        if "wheel_imbalance" in chosen:
            geometry = table_5_1_spacecraft(v("g_g").reshape(self.n, 3), v("g_s0").reshape(self.n, 3))
        self.total = DisturbanceSum([DISTURBANCES.create(name, params, geometry) for name in chosen])

    def initialize(self):
        self.time = self.start_time
        self.total.reset(self.start_time)

    def _inputs(self):
        v = self.io.value
        return DisturbanceInputs(beta=v("beta"), r_N=v("r_N"), I_T=v("I_T").reshape(3, 3), gamma=v("gamma"),
                                 Omega=v("Omega"))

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
