"""Parameter groups several slaves declare (the spacecraft, a model family's parameters) and
their checks."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..core.errors import ParameterError
from .variables import BODY_AXES, QUATERNION, VariableTable, labels, matrix_labels, unit_labels


def declare_spacecraft(io: VariableTable, n: int) -> None:
    """Geometry and mass-property parameters (docs/model.md §15 names), Table 5.1 defaults."""
    from ..core.spacecraft import default_geometry, table_5_1_spacecraft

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
    from ..core.spacecraft import Spacecraft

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


def declare_model_inputs(io: VariableTable, family, n: int) -> dict[str, str]:
    """The inputs a model family's models read (``ModelRegistry.inputs``) as Real inputs of the
    slave; returns input name -> shape ("quaternion", "axes", "units", "matrix3")."""
    shapes = {"quaternion": labels(QUATERNION), "axes": labels(BODY_AXES), "units": unit_labels(n),
              "matrix3": matrix_labels(3, 3)}
    declared = {}
    for key, info in family.inputs().items():
        io.real(key, "input", shapes[info.shape], info.unit, info.description, start=info.start,
                display_unit=info.display_unit)
        declared[key] = info.shape
    return declared
