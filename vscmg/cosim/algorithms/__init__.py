"""The master's algorithms: what happens at each communication point, one module each.

An algorithm owns (vscmg.cosim.master calls these, nothing else of it):

* **which inputs come from which time** (``split``): the inputs a component gets *before* its
  outputs are read at t_k (their sources were read earlier at t_k: feedthrough propagated) and
  those set once every output is read (from outputs of the previous step, or read later at t_k);
* **the start** (``start``): the exchange in Initialization Mode, before every FMU leaves it;
* **the order of exchanges and steps** (``prepare``, ``exchange``, ``advance``): which components
  exchange at t_k and which step after it, over which interval, in the visiting order;
* **its lag for the power bookkeeping** (``feedthrough_delay``): the steps each feedthrough block
  adds between a power command and the plant's power (vscmg.cosim.schedule.power_lag).

To add one: a module here with a subclass of :class:`Algorithm`, and its line in ``REGISTRY``.
The command line (``vscmg run --mode``), study files (``mode``) and the Python API
(``vscmg.run(mode=...)``) take their choices from ``REGISTRY``.
"""

from __future__ import annotations

from vscmg.cosim.algorithms.base import Algorithm, InputPlan, Point
from vscmg.cosim.algorithms.jacobi import Jacobi
from vscmg.cosim.algorithms.multirate import MultiRate
from vscmg.cosim.algorithms.propagate import Propagate
from vscmg.errors import ConfigurationError

REGISTRY: dict[str, type[Algorithm]] = {
    Propagate.name: Propagate,
    Jacobi.name: Jacobi,
    MultiRate.name: MultiRate,
}
"""Every algorithm by its name, the default first."""

DEFAULT = Propagate.name

__all__ = ["Algorithm", "InputPlan", "Point", "REGISTRY", "DEFAULT", "algorithm", "names"]


def names() -> tuple[str, ...]:
    """The algorithms' names, the default first."""
    return tuple(REGISTRY)


def algorithm(name: str | None) -> Algorithm:
    """A new instance of the algorithm ``name`` (None: the default); ConfigurationError naming the
    known ones otherwise."""
    name = DEFAULT if name is None else name
    cls = REGISTRY.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ConfigurationError(f"mode must be one of {', '.join(REGISTRY)}, got {name!r}")
    return cls()
