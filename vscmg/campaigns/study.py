"""Studies: named variants and Monte-Carlo dispersions of one base scenario (thesis ch. 6).

A study file (TOML) has

    name = "control-parameters"
    description = "..."
    [base]                      # what every run starts from
    parameters = "regulation-controller1"   # a parameter set of the SSP
    stop = 1000.0               # [s]; step, output_interval, units (n of VSCMGs), mode, rates optional
    set = { "Controller.mu" = 1e-4 }        # SSP-name overrides
    replace = { "Sensors" = "my/Sensors.fmu" }
    [[variant]]                 # one run each (none: a single 'baseline' run)
    name = "k350"
    label = "k = 350"           # the legend text
    set = { "Controller.k" = 350 }
    scale = { "Plant.I_sc[1,1]" = 2.0 }     # multiply the base value
    # parameters, stop, step, units and replace may be given per variant too
    [montecarlo]                # optional: N dispersed runs of every variant
    runs = 100
    seed = 1
    [[montecarlo.disperse]]
    parameter = "Plant.I_sc"    # a parameter, or a vector/matrix prefix (every element)
    distribution = "normal"     # normal | uniform | truncated_normal | unit_quaternion | seed
    relative = 0.1              # std (normal) or half-width (uniform) relative to the base value;
                                # or std / low / high absolute; truncated_normal: std + low/high
    per_element = true          # false: one draw scales the whole vector
    metrics = ["attitude_error_final_deg", ...]       # the columns of summary.csv
    outputs = ["npz"]           # what each run folder keeps besides summary.json: npz, mat, csv, figures
                                # (default: all four; a Monte-Carlo campaign: the summary only)
    [[figure]]                  # channel-by-channel overlays, one colour per variant
    name = "attitude"; title = "..."; signals = ["Controller.beta_err[0..3]"]; variants = [...]
    # kind = "work-precision": momentum drift against wall time, one point per run

Run i of a Monte-Carlo campaign draws from ``SeedSequence([seed, i])``: the same file and
seed give the same runs whatever N is.  Each run has a content hash of everything that
decides its result (settings, the SSP's and replacement FMUs' bytes), so a campaign can be
resumed.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from vscmg.campaigns.dispersions import DISTRIBUTIONS, Dispersion, draw
from vscmg.campaigns.studies import builtin_studies
from vscmg.cosim import algorithms
from vscmg.errors import StudyError

DEFAULT_METRICS = (
    "attitude_error_final_deg", "settling_time_s", "peak_gimbal_rate_deg_s", "min_singularity_measure_Nms",
    "power_tracking_error_max_W", "momentum_drift_rel", "completed", "wall_time_s",
)



@dataclass(frozen=True)
class RunSpec:
    """Everything one run needs (paths are the client's; the campaign ships their bytes)."""

    name: str
    label: str
    variant: str
    parameters: str | None
    overrides: dict[str, str]
    replace: dict[str, str]
    stop: float | None
    step: float | None
    output_interval: float | None
    units: int
    sample: int | None = None  # Monte-Carlo run index
    step_timeout: float | None = None  # [s] one FMI call may take (vscmg.cosim.supervisor)
    mode: str | None = None  # the master's algorithm (vscmg.cosim.algorithms; None: from the rates)
    rates: dict[str, float] = field(default_factory=dict)  # component -> communication step [s]

    def describe(self) -> str:
        """The overrides as one cell of summary.csv."""
        return "; ".join(f"{k}={v}" for k, v in self.overrides.items())


FIGURE_KINDS = ("overlay", "work-precision")


@dataclass(frozen=True)
class Figure:
    name: str
    title: str
    signals: tuple[str, ...]  # expanded column names (overlay)
    variants: tuple[str, ...] = ()  # empty: every variant
    kind: str = "overlay"  # or "work-precision": momentum drift against wall time, one point per run


@dataclass
class Study:
    name: str
    description: str
    source: Path
    base: dict
    variants: list[dict]
    metrics: tuple[str, ...] = DEFAULT_METRICS
    figures: list[Figure] = field(default_factory=list)
    runs: int | None = None  # Monte-Carlo runs per variant
    seed: int = 0
    dispersions: list[Dispersion] = field(default_factory=list)
    outputs: tuple[str, ...] = ("npz", "mat", "csv", "figures")  # what each run folder holds besides summary.json


def _expand_signal(text: str) -> list[str]:
    """``Comp.x[0..3]`` -> ``Comp.x[0]`` ... ``Comp.x[3]``; other names as given."""
    m = re.fullmatch(r"(.+)\[(\d+)\.\.(\d+)\]", text)
    if not m:
        return [text]
    prefix, first, last = m.group(1), int(m.group(2)), int(m.group(3))
    return [f"{prefix}[{i}]" for i in range(first, last + 1)]


# -- the schema: every entry a study file may have, its type and its range -------------------------
MAX_RUNS = 100_000
"""Most runs one study may expand to (Monte-Carlo runs x variants)."""
NAME_PATTERN = r"[A-Za-z0-9_.+-]+"
PARAMETER_PATTERN = r"[A-Za-z_]\w*\.[A-Za-z_]\w*(\[[0-9, ]+\])?"
"""``Component.variable`` or ``Component.variable[i]`` / ``[r,c]`` (SSP names)."""


def _kind(value) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "an array",
            dict: "a table"}.get(type(value), type(value).__name__)


class _Check:
    """One rule of the schema; ``check(where, value)`` returns the value or raises StudyError."""

    def __init__(self, what: str, test, convert=lambda v: v):
        self.what, self.test, self.convert = what, test, convert

    def __call__(self, where: str, value):
        if not self.test(value):
            raise StudyError(f"{where}: must be {self.what}; got {value!r} ({_kind(value)})")
        return self.convert(value)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


TEXT = _Check("a string", lambda v: isinstance(v, str))
NAME = _Check("a name of letters, digits and _.+- (not '.' or '..')",
              lambda v: isinstance(v, str) and re.fullmatch(NAME_PATTERN, v) is not None and v not in (".", ".."))
BOOL = _Check("true or false", lambda v: isinstance(v, bool))
POSITIVE = _Check("a number > 0", lambda v: _is_number(v) and v > 0, float)
NUMBER = _Check("a finite number", _is_number, float)
NON_NEGATIVE = _Check("a number >= 0", lambda v: _is_number(v) and v >= 0, float)
UNITS = _Check("an integer >= 3 (the number of VSCMG units)", lambda v: _is_int(v) and v >= 3, int)
SEED = _Check("an integer >= 0", lambda v: _is_int(v) and v >= 0, int)
RUNS = _Check(f"an integer from 1 to {MAX_RUNS}", lambda v: _is_int(v) and 1 <= v <= MAX_RUNS, int)
STRINGS = _Check("an array of strings", lambda v: isinstance(v, list) and all(isinstance(x, str) for x in v), tuple)
SET_VALUE = _Check("a number, a boolean or a string", lambda v: _is_number(v) or isinstance(v, (bool, str)))


def _parameter_table(value_check: _Check):
    def check(where: str, value):
        if not isinstance(value, dict):
            raise StudyError(f"{where}: must be a table of \"Component.variable\" = value; got {value!r}")
        for key, item in value.items():
            if not re.fullmatch(PARAMETER_PATTERN, key):
                raise StudyError(f"{where}: '{key}' is not a Component.variable name")
            value_check(f"{where}: '{key}'", item)
        return value
    return check


def _replace_table(where: str, value):
    if not isinstance(value, dict) or not all(isinstance(v, str) for v in value.values()):
        raise StudyError(f"{where}: must be a table of Component = \"path/to/file.fmu\"; got {value!r}")
    return value


RUN_KEYS = {
    "parameters": TEXT, "stop": POSITIVE, "step": POSITIVE, "output_interval": POSITIVE, "units": UNITS,
    "set": _parameter_table(SET_VALUE), "replace": _replace_table, "step_timeout": POSITIVE,
    "mode": _Check(f"one of {', '.join(algorithms.names())} (the master's algorithm)",
                   lambda v: v in algorithms.names()),
    "rates": _Check("a table of Component = communication step in seconds (a multiple of the step)",
                    lambda v: isinstance(v, dict) and all(isinstance(k, str) and _is_number(x) and x > 0
                                                          for k, x in v.items())),
}
"""What [base] and each [[variant]] may give (a variant overrides the base)."""
VARIANT_KEYS = {"name": NAME, "label": TEXT, "scale": _parameter_table(NUMBER), **RUN_KEYS}
DISPERSE_KEYS = {"parameter": _Check("a Component.variable name or prefix",
                                     lambda v: isinstance(v, str) and re.fullmatch(PARAMETER_PATTERN, v) is not None),
                 "distribution": _Check(f"one of {', '.join(DISTRIBUTIONS)}", lambda v: v in DISTRIBUTIONS),
                 "relative": NON_NEGATIVE, "std": POSITIVE, "low": NUMBER, "high": NUMBER, "per_element": BOOL}
MONTECARLO_KEYS = {"runs": RUNS, "seed": SEED, "disperse": None}
FIGURE_KEYS = {"name": NAME, "title": TEXT, "signals": STRINGS, "variants": STRINGS,
               "kind": _Check(f"one of {', '.join(FIGURE_KINDS)}", lambda v: v in FIGURE_KINDS)}
RUN_OUTPUTS = ("npz", "mat", "csv", "figures")
"""What a study's run folders may hold besides summary.json and run.json (``outputs``)."""
OUTPUTS = _Check(f"an array of {', '.join(RUN_OUTPUTS)} (summary.json is always written)",
                 lambda v: isinstance(v, list) and all(x in RUN_OUTPUTS for x in v), tuple)
TOP_KEYS = {"name": NAME, "description": TEXT, "per_run_figures": BOOL, "outputs": OUTPUTS, "metrics": STRINGS,
            "base": None, "variant": None, "montecarlo": None, "figure": None, "sweep": None}


def _unknown(where: str, table: dict, known) -> None:
    import difflib

    for key in table:
        if key not in known:
            close = difflib.get_close_matches(key, list(known), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else f" (known: {', '.join(known)})"
            raise StudyError(f"{where}: unknown entry '{key}'{hint}")


def _table(where: str, value, schema: dict, entries: str | None = None) -> dict:
    """A table checked against ``schema`` (None: checked by the caller); the converted values.
    ``entries``: how its entries are named in a message (default: ``where`` and the key)."""
    if not isinstance(value, dict):
        raise StudyError(f"{where}: must be a table; got {value!r} ({_kind(value)})")
    _unknown(where, value, schema)
    entries = entries or where
    return {k: (schema[k](f"{entries} {k}", v) if schema[k] is not None else v) for k, v in value.items()}


def _tables(where: str, value, header: str) -> list:
    if isinstance(value, dict):
        raise StudyError(f"{where}: must be an array of tables, written [[{header}]] (one per entry); got a "
                         f"single [{header}] table")
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise StudyError(f"{where}: must be an array of tables, written [[{header}]]; got {value!r}")
    return value


def load_study(source: str | Path | Mapping) -> Study:
    """A built-in study by name, a study file, or a study's entries as a dict (the TOML file's
    tables: ``{"name": "k", "variant": [{"name": "a", "set": {"Controller.k": 350}}]}``), checked
    entry by entry against the schema above (StudyError naming the file, the entry and the rule)."""
    if isinstance(source, Mapping):
        doc = dict(source)
        default_name = "study"
        path = Path(f"<dict {doc.get('name', default_name)}>")
    elif isinstance(source, (str, os.PathLike)):
        builtin = builtin_studies()
        path = builtin.get(str(source)) or Path(source)
        default_name = path.stem
        if not path.is_file():
            raise StudyError(f"no study '{source}': not a file, and the built-in studies are "
                             f"{', '.join(builtin)}")
        try:
            doc = tomllib.loads(path.read_text(encoding="utf-8-sig"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise StudyError(f"study file '{path}': {exc}") from None
    else:
        raise StudyError(f"load_study takes a built-in study's name, a study file or a dict of its entries; got "
                         f"{type(source).__name__}")
    where = f"study file '{path}'"
    top = _table(where, doc, TOP_KEYS, f"{where}:")
    base = _table(f"{where}: [base]", doc.get("base", {}), RUN_KEYS)
    variants = [_table(f"{where}: [[variant]] {i + 1}", v, VARIANT_KEYS)
                for i, v in enumerate(_tables(f"{where}: variant", doc.get("variant", [{"name": "baseline"}]),
                                              "variant"))]
    names = []
    for i, v in enumerate(variants):
        if "name" not in v:
            raise StudyError(f"{where}: [[variant]] {i + 1} needs a name")
        if v["name"] in names:
            raise StudyError(f"{where}: variant name '{v['name']}' is used twice")
        names.append(v["name"])
    if "sweep" in doc:  # each variant once per point of the sweep (vscmg.campaigns.sweeps)
        from vscmg.campaigns.sweeps import swept_variants

        variants = swept_variants(where, doc["sweep"], variants, implicit="variant" not in doc)
    study = Study(name=top.get("name", default_name), description=top.get("description", ""), source=path,
                  base=base, variants=variants)
    if not re.fullmatch(NAME_PATTERN, study.name) or study.name in (".", ".."):
        raise StudyError(f"{where}: name: must be a name of letters, digits and _.+- (the file's name '{default_name}' "
                         "is used when none is given)")
    if "metrics" in top:
        if not top["metrics"]:
            raise StudyError(f"{where}: metrics: must name at least one metric")
        study.metrics = top["metrics"]
    for i, f in enumerate(_tables(f"{where}: figure", doc.get("figure", []), "figure")):
        f = _table(f"{where}: [[figure]] {i + 1}", f, FIGURE_KEYS)
        kind = f.get("kind", "overlay")
        if kind == "overlay" and not f.get("signals"):
            raise StudyError(f"{where}: [[figure]] {i + 1} needs 'signals'")
        study.figures.append(Figure(name=f.get("name", f"figure{i + 1}"), title=f.get("title", ""),
                                    signals=tuple(s for text in f.get("signals", ()) for s in _expand_signal(text)),
                                    variants=f.get("variants", ()), kind=kind))
        for v in study.figures[-1].variants:
            if v not in names:
                raise StudyError(f"{where}: figure '{study.figures[-1].name}' names unknown variant '{v}'")
    # what each run keeps: every table and figure for a handful of variants; for a Monte-Carlo
    # campaign its summary only (1000 runs of 1000 s would write some 40 GB otherwise; a worst
    # run's rerun command gives its files)
    if "outputs" in top and "per_run_figures" in top:
        raise StudyError(f"{where}: give 'outputs' or 'per_run_figures', not both ('outputs' lists \"figures\" or not)")
    tables = () if "montecarlo" in doc else ("npz", "mat", "csv")
    figures = top.get("per_run_figures", "montecarlo" not in doc)
    study.outputs = top.get("outputs", tables + (("figures",) if figures else ()))
    overlays = [f.name for f in study.figures if f.kind == "overlay"]
    if overlays and "npz" not in study.outputs:
        raise StudyError(f"{where}: outputs: the overlay figure '{overlays[0]}' is drawn from each run's results.npz; "
                         "add \"npz\" to outputs")
    if "montecarlo" in doc:
        mc = _table(f"{where}: [montecarlo]", doc["montecarlo"], MONTECARLO_KEYS)
        if "runs" not in mc:
            raise StudyError(f"{where}: [montecarlo] needs 'runs' (an integer from 1 to {MAX_RUNS})")
        if mc["runs"] * len(variants) > MAX_RUNS:
            raise StudyError(f"{where}: [montecarlo] runs: {mc['runs']} runs x {len(variants)} variants is more than "
                             f"{MAX_RUNS} runs")
        study.runs, study.seed = mc["runs"], mc.get("seed", 0)
        for j, d in enumerate(_tables(f"{where}: montecarlo.disperse", mc.get("disperse", []), "montecarlo.disperse")):
            what = f"{where}: [[montecarlo.disperse]] {j + 1}"
            d = _table(what, d, DISPERSE_KEYS)
            for key in ("parameter", "distribution"):
                if key not in d:
                    raise StudyError(f"{what}: needs '{key}'")
            disp = Dispersion(**d)
            if disp.distribution in ("normal", "truncated_normal") and disp.relative is None and disp.std is None:
                raise StudyError(f"{what}: {disp.distribution} needs 'relative' or 'std'")
            if disp.distribution == "uniform" and disp.relative is None and (disp.low is None or disp.high is None):
                raise StudyError(f"{what}: uniform needs 'relative' or 'low' and 'high'")
            if disp.low is not None and disp.high is not None and not disp.low < disp.high:
                raise StudyError(f"{what}: low must be below high")
            extra = {"seed": ("relative", "std", "low", "high"), "unit_quaternion": ("relative", "std", "low", "high")}
            given = [k for k in extra.get(disp.distribution, ()) if k in d]
            if given:
                raise StudyError(f"{what}: {disp.distribution} takes no {', '.join(given)}")
            study.dispersions.append(disp)
    return study


def check_against_system(study: Study, system, metrics_known: tuple[str, ...]) -> None:
    """The names a study uses exist in the system it runs on: parameter sets, components,
    parameters (set, scale, dispersions), the signals of its figures, and its metrics."""
    where = f"study file '{study.source}'"
    unknown_metrics = [m for m in study.metrics if m not in metrics_known]
    if unknown_metrics:
        import difflib

        close = difflib.get_close_matches(unknown_metrics[0], metrics_known, n=1)
        raise StudyError(f"{where}: metrics: '{unknown_metrics[0]}' is not a metric of a run"
                         + (f" (did you mean '{close[0]}'?)" if close else f" (known: {', '.join(metrics_known)})"))
    from vscmg.cosim.ssp import string_parameters

    parameters = {f"{c}.{name}" for c, info in system.components.items()
                  for name, (kind, _) in info.connectors.items() if kind == "parameter"} | string_parameters(system)
    outputs = {f"{c}.{name}" for c, info in system.components.items()
               for name, (kind, _) in info.connectors.items() if kind == "output"} | {"time"}

    parameters |= set(system.system_parameters)  # the system's own (spacecraft.I_Ws[1])

    def known_parameter(name: str) -> bool:
        return name in parameters or any(p.startswith(name + "[") for p in parameters)

    for label, table in [("[base]", study.base)] + [(f"variant '{v['name']}'", v) for v in study.variants]:
        pset = table.get("parameters")
        if pset is not None and pset not in system.parameter_sets:
            raise StudyError(f"{where}: {label} parameters: '{pset}' is not a parameter set of '{system.path}' "
                             f"(available: {', '.join(system.parameter_sets)})")
        for key in ("set", "scale"):
            for name in table.get(key, {}):
                if not known_parameter(name):
                    raise StudyError(f"{where}: {label} {key}: '{name}' is not a parameter of the system")
        for component, fmu in table.get("replace", {}).items():
            if component not in system.components:
                raise StudyError(f"{where}: {label} replace: the system has no component '{component}' "
                                 f"(components: {', '.join(system.components)})")
            path = Path(fmu)
            if not path.is_file():
                what = "a folder" if path.is_dir() else "not a regular file" if path.exists() else "file not found"
                raise StudyError(f"{where}: {label} replace: {component} = '{fmu}': {what} (relative paths are "
                                 f"from the current folder, '{Path.cwd()}')")
    types = {f"{c}.{name}": kind for c, info in system.components.items()
             for name, (causality, kind) in info.connectors.items() if causality == "parameter"}
    for d in study.dispersions:
        if not known_parameter(d.parameter):
            raise StudyError(f"{where}: [[montecarlo.disperse]] parameter: '{d.parameter}' is not a parameter of "
                             "the system")
        kinds = {kind for name, kind in types.items() if name == d.parameter or name.startswith(d.parameter + "[")}
        whole = kinds & {"Integer", "Boolean", "Enumeration"}
        if whole and d.distribution not in ("seed",):
            raise StudyError(f"{where}: [[montecarlo.disperse]] parameter '{d.parameter}' is an "
                             f"{sorted(whole)[0]} parameter: a {d.distribution} draw would be cut to a whole number "
                             "(disperse a seed with distribution = \"seed\", or give each value a variant)")
    for f in study.figures:
        for signal in f.signals:
            if signal not in outputs:
                raise StudyError(f"{where}: figure '{f.name}' signals: '{signal}' is not an output of the system")


def _text(value) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _merged(study: Study, variant: dict, key: str, default=None):
    return variant.get(key, study.base.get(key, default))


def expand(study: Study, base_values: dict[str, dict[str, str]]) -> list[RunSpec]:
    """Every run of the study, in order.  ``base_values[parameter set]`` maps ``Comp.var`` to the
    set's value text (for 'scale' and relative dispersions)."""
    runs: list[RunSpec] = []
    for v in study.variants:
        pset = _merged(study, v, "parameters")
        values = dict(base_values.get(pset, {}))
        overrides = {k: _text(x) for k, x in study.base.get("set", {}).items()}
        overrides.update({k: _text(x) for k, x in v.get("set", {}).items()})
        values.update(overrides)
        for key, factor in v.get("scale", {}).items():
            if key not in values:
                raise StudyError(f"study '{study.name}', variant '{v['name']}': scale of '{key}', which the "
                                 f"parameter set '{pset}' does not set")
            overrides[key] = _text(float(values[key]) * float(factor))  # (a finite number: load_study)
        # a variant's replace table adds to the base's; an empty one (replace = {}) means none
        replace = {} if v.get("replace") == {} else {**study.base.get("replace", {}), **v.get("replace", {})}
        common = dict(variant=v["name"], parameters=pset, replace=replace, stop=_merged(study, v, "stop"),
                      step=_merged(study, v, "step"), output_interval=_merged(study, v, "output_interval"),
                      units=int(_merged(study, v, "units", 4)), step_timeout=_merged(study, v, "step_timeout"),
                      mode=_merged(study, v, "mode"),
                      rates={**study.base.get("rates", {}), **v.get("rates", {})})
        label = str(v.get("label", v["name"]))
        if study.runs is None:
            runs.append(RunSpec(name=v["name"], label=label, overrides=overrides, **common))
            continue
        width = len(str(study.runs - 1))
        for i in range(study.runs):
            rng = np.random.default_rng(np.random.SeedSequence([study.seed, i]))
            drawn = dict(overrides)
            for d in study.dispersions:
                drawn.update(draw(d, {**values, **overrides}, rng, f"study '{study.name}'"))
            name = f"{v['name']}-{i:0{width}d}" if len(study.variants) > 1 else f"run-{i:0{width}d}"
            runs.append(RunSpec(name=name, label=f"{label} #{i}", overrides=drawn, sample=i, **common))
    return runs


def file_digest(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def content_hash(spec: RunSpec, ssp_digest: str, replace_digests: dict[str, str],
                 file_digests: dict[str, str] | None = None) -> str:
    """Hash of everything that decides the run's result (not its name or label): its settings, the
    SSP's bytes, the replacement FMUs' and those of the files its parameters name (tables)."""
    fields = asdict(spec)
    for key in ("name", "label", "variant", "sample"):
        fields.pop(key)
    for key in ("mode", "rates"):  # unset: the hash of a run from before they could be chosen
        if not fields[key]:
            fields.pop(key)
    fields["replace"] = dict(sorted(replace_digests.items()))
    fields["ssp"] = ssp_digest
    if file_digests:
        fields["files"] = dict(sorted(file_digests.items()))
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:24]
