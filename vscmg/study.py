"""Studies: named variants and Monte-Carlo dispersions of one base scenario (thesis ch. 6).

A study file (TOML) has

    name = "control-parameters"
    description = "..."
    [base]                      # what every run starts from
    parameters = "regulation-controller1"   # a parameter set of the SSP
    stop = 1000.0               # [s]; step, output_interval, units (n of VSCMGs) optional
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
import re
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

BUILTIN_DIR = Path(__file__).resolve().parent / "studies"

DEFAULT_METRICS = (
    "attitude_error_final_deg", "settling_time_s", "peak_gimbal_rate_deg_s", "min_singularity_measure_Nms",
    "power_tracking_error_max_W", "momentum_drift_rel", "completed", "wall_time_s",
)
DISTRIBUTIONS = ("normal", "uniform", "truncated_normal", "unit_quaternion", "seed")


class StudyError(ValueError):
    """A study file is missing or breaks a rule; the message names the file and the entry."""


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

    def describe(self) -> str:
        """The overrides as one cell of summary.csv."""
        return "; ".join(f"{k}={v}" for k, v in self.overrides.items())


@dataclass(frozen=True)
class Dispersion:
    parameter: str
    distribution: str
    relative: float | None = None
    std: float | None = None
    low: float | None = None
    high: float | None = None
    per_element: bool = True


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
    per_run_figures: bool = True


def builtin_studies() -> dict[str, Path]:
    """Name -> file of the studies shipped with the workbench."""
    return {p.stem: p for p in sorted(BUILTIN_DIR.glob("*.toml"))}


def _expand_signal(text: str) -> list[str]:
    """``Comp.x[0..3]`` -> ``Comp.x[0]`` ... ``Comp.x[3]``; other names as given."""
    m = re.fullmatch(r"(.+)\[(\d+)\.\.(\d+)\]", text)
    if not m:
        return [text]
    prefix, first, last = m.group(1), int(m.group(2)), int(m.group(3))
    return [f"{prefix}[{i}]" for i in range(first, last + 1)]


def _number(where: str, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise StudyError(f"{where}: '{key}' must be a finite number; got {value!r}")
    return float(value)


def load_study(name_or_file: str | Path) -> Study:
    """A built-in study by name, or a study file."""
    builtin = builtin_studies()
    path = builtin.get(str(name_or_file)) or Path(name_or_file)
    if not path.is_file():
        raise StudyError(f"no study '{name_or_file}': not a file, and the built-in studies are "
                         f"{', '.join(builtin)}")
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise StudyError(f"study file '{path}': {exc}") from None
    where = f"study file '{path}'"
    known = {"name", "description", "base", "variant", "montecarlo", "metrics", "figure", "per_run_figures"}
    unknown = set(doc) - known
    if unknown:
        raise StudyError(f"{where}: unknown entries {', '.join(sorted(unknown))} (known: {', '.join(sorted(known))})")
    base = doc.get("base", {})
    if not isinstance(base, dict):
        raise StudyError(f"{where}: [base] must be a table")
    variants = doc.get("variant", [{"name": "baseline"}])
    names = [v.get("name") for v in variants]
    for i, v in enumerate(variants):
        if not isinstance(v.get("name"), str) or not re.fullmatch(r"[A-Za-z0-9_.+-]+", v["name"]):
            raise StudyError(f"{where}: variant {i + 1} needs a name of letters, digits and _.+- ; got "
                             f"{v.get('name')!r}")
        if names.count(v["name"]) > 1:
            raise StudyError(f"{where}: variant name '{v['name']}' is used twice")
        extra = set(v) - {"name", "label", "set", "scale", "replace", "parameters", "stop", "step",
                          "output_interval", "units"}
        if extra:
            raise StudyError(f"{where}: variant '{v['name']}': unknown entries {', '.join(sorted(extra))}")
    study = Study(name=str(doc.get("name", path.stem)), description=str(doc.get("description", "")), source=path,
                  base=base, variants=variants, per_run_figures=bool(doc.get("per_run_figures", True)))
    if "metrics" in doc:
        study.metrics = tuple(doc["metrics"])
    for i, f in enumerate(doc.get("figure", [])):
        kind = f.get("kind", "overlay")
        if kind not in FIGURE_KINDS:
            raise StudyError(f"{where}: figure {i + 1}: kind must be one of {', '.join(FIGURE_KINDS)}; got {kind!r}")
        if kind == "overlay" and not f.get("signals"):
            raise StudyError(f"{where}: figure {i + 1} needs 'signals'")
        study.figures.append(Figure(name=str(f.get("name", f"figure{i + 1}")), title=str(f.get("title", "")),
                                    signals=tuple(s for text in f.get("signals", ()) for s in _expand_signal(text)),
                                    variants=tuple(f.get("variants", ())), kind=kind))
        for v in study.figures[-1].variants:
            if v not in names:
                raise StudyError(f"{where}: figure '{study.figures[-1].name}' names unknown variant '{v}'")
    mc = doc.get("montecarlo")
    if mc is not None:
        runs = mc.get("runs")
        if not isinstance(runs, int) or runs < 1:
            raise StudyError(f"{where}: [montecarlo] runs must be a positive integer; got {runs!r}")
        study.runs, study.seed = runs, int(mc.get("seed", 0))
        for j, d in enumerate(mc.get("disperse", [])):
            what = f"{where}: [[montecarlo.disperse]] {j + 1}"
            if d.get("distribution") not in DISTRIBUTIONS:
                raise StudyError(f"{what}: distribution must be one of {', '.join(DISTRIBUTIONS)}; got "
                                 f"{d.get('distribution')!r}")
            if not isinstance(d.get("parameter"), str):
                raise StudyError(f"{what}: needs 'parameter' (e.g. \"Plant.I_sc\")")
            nums = {k: _number(what, k, d[k]) for k in ("relative", "std", "low", "high") if k in d}
            disp = Dispersion(parameter=d["parameter"], distribution=d["distribution"],
                              per_element=bool(d.get("per_element", True)), **nums)
            if disp.distribution in ("normal", "truncated_normal") and disp.relative is None and disp.std is None:
                raise StudyError(f"{what}: {disp.distribution} needs 'relative' or 'std'")
            if disp.distribution == "uniform" and disp.relative is None and (disp.low is None or disp.high is None):
                raise StudyError(f"{what}: uniform needs 'relative' or 'low' and 'high'")
            if disp.low is not None and disp.high is not None and not disp.low < disp.high:
                raise StudyError(f"{what}: low must be below high")
            study.dispersions.append(disp)
    return study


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
            overrides[key] = _text(float(values[key]) * _number(f"variant '{v['name']}'", key, factor))
        replace = {**study.base.get("replace", {}), **v.get("replace", {})}
        common = dict(variant=v["name"], parameters=pset, replace=replace, stop=_merged(study, v, "stop"),
                      step=_merged(study, v, "step"), output_interval=_merged(study, v, "output_interval"),
                      units=int(_merged(study, v, "units", 4)))
        label = str(v.get("label", v["name"]))
        if study.runs is None:
            runs.append(RunSpec(name=v["name"], label=label, overrides=overrides, **common))
            continue
        width = len(str(study.runs - 1))
        for i in range(study.runs):
            rng = np.random.default_rng(np.random.SeedSequence([study.seed, i]))
            drawn = dict(overrides)
            for d in study.dispersions:
                drawn.update(_draw(d, {**values, **overrides}, rng, f"study '{study.name}'"))
            name = f"{v['name']}-{i:0{width}d}" if len(study.variants) > 1 else f"run-{i:0{width}d}"
            runs.append(RunSpec(name=name, label=f"{label} #{i}", overrides=drawn, sample=i, **common))
    return runs


def _elements(parameter: str, values: dict[str, str]) -> list[str]:
    if parameter in values:
        return [parameter]
    found = [k for k in values if k.startswith(parameter + "[")]
    return sorted(found, key=lambda k: [int(x) for x in re.findall(r"\d+", k[len(parameter):])])


def _draw(d: Dispersion, values: dict[str, str], rng: np.random.Generator, where: str) -> dict[str, str]:
    if d.distribution == "seed":
        return {d.parameter: str(int(rng.integers(1, 2**31 - 1)))}
    keys = _elements(d.parameter, values)
    if d.distribution == "unit_quaternion":  # uniform on the 3-sphere (attitude uniform on SO(3))
        q = rng.standard_normal(4)
        q /= np.linalg.norm(q)
        keys = keys or [f"{d.parameter}[{i}]" for i in range(4)]
        if len(keys) != 4:
            raise StudyError(f"{where}: unit_quaternion needs a 4-element parameter; '{d.parameter}' has {len(keys)}")
        return {k: repr(float(x)) for k, x in zip(keys, q, strict=True)}
    if not keys:
        raise StudyError(f"{where}: cannot disperse '{d.parameter}': the parameter set does not set it (give its "
                         "value in [base] set)")
    nominal = np.array([float(values[k]) for k in keys])
    count = len(keys) if d.per_element else 1
    if d.distribution == "uniform":
        unit = rng.uniform(-1.0, 1.0, count)
        sample = nominal * (1.0 + d.relative * unit) if d.relative is not None else \
            d.low + (d.high - d.low) * (unit + 1.0) / 2.0
    else:
        z = rng.standard_normal(count)
        if d.distribution == "truncated_normal":  # redraw outside the bounds (relative to nominal if relative)
            lo = -np.inf if d.low is None else d.low
            hi = np.inf if d.high is None else d.high
            for k in range(count):
                for _ in range(10000):
                    value = (nominal[k % len(nominal)] * (1 + d.relative * z[k]) if d.relative is not None
                             else nominal[k % len(nominal)] + d.std * z[k])
                    if lo <= value <= hi:
                        break
                    z[k] = rng.standard_normal()
                else:
                    raise StudyError(f"{where}: truncated_normal of '{d.parameter}': the bounds hold almost no mass")
        sample = nominal * (1.0 + d.relative * z) if d.relative is not None else nominal + d.std * z
    sample = np.broadcast_to(sample, nominal.shape)
    return {k: repr(float(x)) for k, x in zip(keys, sample, strict=True)}


def file_digest(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def content_hash(spec: RunSpec, ssp_digest: str, replace_digests: dict[str, str]) -> str:
    """Hash of everything that decides the run's result (not its name or label)."""
    fields = asdict(spec)
    for key in ("name", "label", "variant", "sample"):
        fields.pop(key)
    fields["replace"] = dict(sorted(replace_digests.items()))
    fields["ssp"] = ssp_digest
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:24]
