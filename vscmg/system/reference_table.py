"""Export any Reference FMU's output to a reference table (CSV) that mode 'table' reads back.

    vscmg reference-table --parameters tracking-controller2 --stop 5927 --step 1 --out iridium.csv

Users can edit the table and reload it with ``--set Reference.mode=table --set
Reference.table=iridium.csv`` (and ``Reference.power_mode=table`` for its P_ref).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from vscmg.core.reference import write_reference_table
from vscmg.cosim.fmi import FmuError, Slave
from vscmg.cosim.master import Master, initialization_message
from vscmg.cosim.schedule import experiment_grid
from vscmg.errors import ConfigurationError, Interrupted
from vscmg.results.output import write_atomic

MAX_ROWS = 2_000_000
"""Most rows a reference table may have (~2 million rows of 12 columns: ~0.4 GB of CSV); the
table's points are counted and refused before anything is computed."""


def export_reference(
    ssp: str | Path,
    out: str | Path,
    stop: float,
    step: float,
    parameters: str | None = None,
    overrides: Mapping[str, object] | None = None,
    start: float = 0.0,
    component: str = "Reference",
    should_stop: Callable[[], bool] | None = None,
) -> Path:
    """Step the system's Reference component alone on [start, stop] and write its table;
    Interrupted (nothing written) as soon as ``should_stop()`` is true."""

    def check() -> None:
        if should_stop is not None and should_stop():
            raise Interrupted("interrupted: no table written")

    grid = experiment_grid(start, stop, step)
    if grid.steps + 1 > MAX_ROWS:
        raise ConfigurationError(f"--stop {grid.stop:g} --step {grid.step:g} is a table of {grid.steps + 1:.3g} rows; "
                                 f"at most {MAX_ROWS:.0e} are written (a larger --step, or a shorter span)")
    master = Master(ssp, parameters, overrides)
    try:
        if component not in master.setup.fmu_paths:
            raise ConfigurationError(f"the system has no component '{component}'")
        try:
            ref = Slave(master.setup.fmu_paths[component], component)
        except FmuError as exc:
            raise ConfigurationError(initialization_message(component, exc)) from None
        with ref:  # freed (and its extracted folder removed) however the set-up ends
            try:
                ref.initialize(grid.start, grid.stop, master.setup.parameters.get(component))
            except FmuError as exc:
                raise ConfigurationError(initialization_message(component, exc)) from None
            names = ([f"beta_r[{i}]" for i in range(4)] + [f"omega_r[{i}]" for i in (1, 2, 3)]
                     + [f"omega_r_dot[{i}]" for i in (1, 2, 3)] + ["P_ref"])
            vrs = ref.value_references(names)
            rows = np.empty((grid.steps + 1, len(names)))
            for k in range(grid.steps + 1):
                if k % 4096 == 0:
                    check()
                if k:
                    ref.do_step(grid.start + (k - 1) * grid.step, grid.step)
                rows[k] = ref.get_real(vrs)
    finally:
        master.close()
    times = grid.start + grid.step * np.arange(grid.steps + 1)
    return write_atomic(Path(out), lambda tmp: write_reference_table(
        str(tmp), times, rows[:, :4], rows[:, 4:7], rows[:, 7:10], rows[:, 10], between_chunks=check))
