"""Named model families: each block's models are small classes looked up by name.

A family (the wheel motors, the sensors, the disturbances, ...) is a
:class:`ModelRegistry`; a model class registers itself with ``@FAMILY.register``
and declares its stable choice ``CODE`` (the Integer users' files select it by: a code
never changes and is never reused when models are added) and the parameters it reads in
``PARAMETERS``.  The FMU adapters list the models as an Integer choice
(``1 = none, 2 = constant, ...``, by code) and create the selected one with
:meth:`ModelRegistry.create`, so adding a model is one class and no ``if model == ...``
anywhere.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .errors import ParameterError


@dataclass(frozen=True)
class ParameterInfo:
    """One model parameter: default, unit (FMI unit name or None) and description."""

    default: float
    unit: str | None
    description: str


@dataclass(frozen=True)
class ModelInput:
    """An input a model reads beyond its block's own: its shape ("quaternion" (4,), "axes" (3,),
    "matrix3" (3, 3), "units" (n,)), unit, description and start value; the block's FMU declares
    the union of its models' inputs (``ModelRegistry.inputs``), so a new model's input needs no
    line in the slave."""

    shape: str
    unit: str | None
    description: str
    start: tuple[float, ...] | float = 0.0
    display_unit: str | None = None


class ModelRegistry:
    """Model classes of one block, by name, in registration order."""

    def __init__(self, family: str, parameter: str = "model"):
        self.family = family
        self.parameter = parameter  # the selector's name, used in error messages
        self._models: dict[str, type] = {}

    def register(self, cls: type) -> type:
        """Class decorator: register ``cls`` under ``cls.NAME`` with its choice code ``cls.CODE``."""
        name, code = cls.NAME, getattr(cls, "CODE", None)
        if name in self._models:
            raise ValueError(f"{self.family}: model '{name}' registered twice")
        if not isinstance(code, int) or code < 1:
            raise ValueError(f"{self.family}: model '{name}' needs a choice CODE >= 1 (got {code!r})")
        taken = {other.CODE: other.NAME for other in self._models.values()}
        if code in taken:
            raise ValueError(f"{self.family}: models '{taken[code]}' and '{name}' share choice code {code}")
        self._models[name] = cls
        self._models = dict(sorted(self._models.items(), key=lambda item: item[1].CODE))
        return cls

    def names(self) -> tuple[str, ...]:
        """The models' names in the order of their codes."""
        return tuple(self._models)

    def choices(self) -> dict[int, str]:
        """Choice code -> model name, as the FMUs list them."""
        return {cls.CODE: name for name, cls in self._models.items()}

    def get(self, name: str) -> type:
        try:
            return self._models[name]
        except KeyError:
            raise ParameterError(self.parameter, f"unknown {self.family} model '{name}'; "
                                                 f"known: {', '.join(self._models)}") from None

    def create(self, name: str, *args: Any, **kwargs: Any):
        """An instance of the model called ``name``."""
        return self.get(name)(*args, **kwargs)

    def _union(self, attribute: str) -> dict:
        merged: dict = {}
        for cls in self._models.values():
            for key, info in getattr(cls, attribute, {}).items():
                merged.setdefault(key, info)
        return merged

    def inputs(self) -> dict[str, ModelInput]:
        """The union of the models' INPUTS (first declaration wins), in order: the block's model inputs."""
        return self._union("INPUTS")

    def parameters(self) -> dict[str, ParameterInfo]:
        """The union of the models' PARAMETERS (first declaration wins), in order."""
        return self._union("PARAMETERS")


def positive(name: str, value: float, allow_zero: bool = False) -> float:
    """``value`` if it is > 0 (or >= 0), else ParameterError naming ``name``."""
    ok = value >= 0.0 if allow_zero else value > 0.0
    if not ok or value != value or value == float("inf"):
        rule = "must not be negative" if allow_zero else "must be positive"
        raise ParameterError(name, f"{rule} and finite; got {value:g}")
    return float(value)


ParameterReader = Callable[[str], float]
"""How a model reads a scalar parameter by name (the FMU passes its variable table)."""
