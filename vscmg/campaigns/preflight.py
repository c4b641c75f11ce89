"""A study's values tried on the FMUs before its first run: each variant's first run, and the
runs with the lowest and highest draw of every dispersed parameter, are set up and initialised
(one communication step) where the FMUs check their parameters.  A value an FMU refuses
(``Battery.capacity = -5``) then stops the study with one line, instead of failing every run.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from vscmg.campaigns.dispersions import Dispersion, elements
from vscmg.campaigns.study import RunSpec
from vscmg.errors import ConfigurationError, SspError, StudyError

PROBE_STEP_TIMEOUT = 60.0
"""Seconds one FMI call of a probe may take (a hanging FMU fails the probe, not the study's start)."""


def probe_specs(specs: Sequence[RunSpec], dispersions: Sequence[Dispersion]) -> list[RunSpec]:
    """The runs to try: each variant's first, and per variant the runs holding the lowest and the
    highest value of each dispersed Real element (the values most likely to break a bound)."""
    chosen: dict[str, RunSpec] = {}
    by_variant: dict[str, list[RunSpec]] = {}
    for spec in specs:
        by_variant.setdefault(spec.variant, []).append(spec)
    for runs in by_variant.values():
        chosen.setdefault(runs[0].name, runs[0])
        for d in dispersions:
            if d.distribution in ("seed", "unit_quaternion"):
                continue
            for key in elements(d.parameter, runs[0].overrides):
                drawn = [(float(r.overrides[key]), r.name, r) for r in runs if key in r.overrides]
                if drawn:
                    for _, name, run in (min(drawn), max(drawn)):
                        chosen.setdefault(name, run)
    return list(chosen.values())


def check_values(study_source: str, specs: Sequence[RunSpec], ssp_by_units: dict[int, Path],
                 dispersions: Sequence[Dispersion]) -> int:
    """Set up and initialise ``probe_specs`` (supervised: an FMU that crashes costs the probe
    only); StudyError naming the study file, the run and the FMU's words at the first refusal.
    Returns the number of runs tried."""
    from vscmg.cosim.master import SimulationError
    from vscmg.cosim.service import run
    from vscmg.cosim.ssp import read_system

    tried = probe_specs(specs, dispersions)
    for spec in tried:
        ssp = ssp_by_units[spec.units]
        try:
            step = spec.step if spec.step is not None else read_system(ssp, spec.parameters).step
            run(ssp, spec.parameters, dict(spec.overrides), stop=step, step=step, replace=spec.replace,
                mode=spec.mode, rates=spec.rates, step_timeout=PROBE_STEP_TIMEOUT)
        except (ConfigurationError, SspError) as exc:
            raise StudyError(f"study file '{study_source}': run '{spec.name}' (variant '{spec.variant}'): {exc}; "
                             "nothing was run") from None
        except SimulationError:
            pass  # set up and initialised: a failure in a step is the run's outcome, not a bad value
    return len(tried)
