"""Which block plays which part in a system: what the metrics, result files and figures look up
instead of guessing from names.

The build declares them in each SSD (annotation ``org.vscmg-workbench.roles``, written by
vscmg.system.ssp_write); a run's meta carries them (``roles``).  For an SSP without the annotation
(another tool's) and results recorded before it existed, :meth:`Roles.from_columns` falls back to
the names: the plant is the component that records the inertial momentum ``H_N``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass

ROLE_NAMES = ("plant", "reference", "controller", "power_command")


@dataclass(frozen=True)
class Roles:
    """``plant``, ``reference`` and ``controller``: component names; ``power_command``: the
    ``Component.output`` that drives the Controller's P_ref (None where nothing does)."""

    plant: str | None = "Plant"
    reference: str | None = "Reference"
    controller: str | None = "Controller"
    power_command: str | None = "Reference.P_ref"

    def column(self, role: str, variable: str) -> str:
        """``Component.variable`` of the component playing ``role`` (e.g. ``column("plant", "H_N[1]")``)."""
        return f"{getattr(self, role)}.{variable}"

    def unit_count(self, columns: Iterable[str]) -> int:
        """Number of VSCMG units: the plant's ``gamma[j]`` among ``columns`` (``Component.variable`` names)."""
        prefix = f"{self.plant}.gamma["
        return sum(1 for c in columns if c.startswith(prefix) and c[len(prefix):-1].isdigit() and c.endswith("]"))

    def to_dict(self) -> dict[str, str | None]:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: Mapping[str, object]) -> Roles:
        """Roles from a mapping (an annotation's attributes, a run's meta); ValueError for an
        unknown role."""
        unknown = sorted(set(values) - set(ROLE_NAMES))
        if unknown:
            raise ValueError(f"unknown role(s) {', '.join(unknown)}; known: {', '.join(ROLE_NAMES)}")
        return cls(**{k: (None if v in (None, "") else str(v)) for k, v in values.items()})

    @classmethod
    def from_columns(cls, columns: Iterable[str], power_command: str | None = "Reference.P_ref") -> Roles:
        """The roles guessed from ``Component.variable`` names (SSPs and results without declared
        roles): the plant records ``H_N``; the others keep their workbench names."""
        names = list(columns)
        plant = next((c[: -len(".H_N[1]")] for c in names if c.endswith(".H_N[1]")), "Plant")
        return cls(plant=plant, power_command=power_command)

    @classmethod
    def of_run(cls, meta: Mapping, columns: Iterable[str]) -> Roles:
        """A run's roles: declared in its meta, else guessed from its columns."""
        declared = meta.get("roles")
        if declared:
            return cls.from_dict(declared)
        return cls.from_columns(columns, meta.get("power_command", "Reference.P_ref"))
