"""Export any Reference FMU's output to a reference table (CSV) that mode 'table' reads back.

    vscmg reference-table --parameters tracking-controller2 --stop 5927 --step 1 --out iridium.csv

Users can edit the table and reload it with ``--set Reference.mode=table --set
Reference.table=iridium.csv`` (and ``Reference.power_mode=table`` for its P_ref).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .core.reference import write_reference_table
from .fmi import Slave
from .master import ConfigurationError, Master


def export_reference(
    ssp: str | Path,
    out: str | Path,
    stop: float,
    step: float,
    parameters: str | None = None,
    overrides: Mapping[str, object] | None = None,
    start: float = 0.0,
    component: str = "Reference",
) -> Path:
    """Step the system's Reference component alone on [start, stop] and write its table."""
    if not step > 0.0:
        raise ConfigurationError(f"step must be positive, got {step:g}")
    if not stop > start:
        raise ConfigurationError(f"stop time {stop:g} must be after the start time {start:g}")
    steps = int(round((stop - start) / step))
    master = Master(ssp, parameters, overrides)
    try:
        if component not in master.fmu_paths:
            raise ConfigurationError(f"the system has no component '{component}'")
        with Slave(master.fmu_paths[component], component) as ref:
            ref.initialize(start, stop, master.parameters.get(component))
            names = ([f"beta_r[{i}]" for i in range(4)] + [f"omega_r[{i}]" for i in (1, 2, 3)]
                     + [f"omega_r_dot[{i}]" for i in (1, 2, 3)] + ["P_ref"])
            vrs = ref.value_references(names)
            rows = np.empty((steps + 1, len(names)))
            for k in range(steps + 1):
                if k:
                    ref.do_step(start + (k - 1) * step, step)
                rows[k] = ref.get_real(vrs)
    finally:
        master.close()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.part")
    write_reference_table(str(tmp), start + step * np.arange(steps + 1), rows[:, :4], rows[:, 4:7], rows[:, 7:10],
                          rows[:, 10])
    tmp.replace(out)
    return out
