"""Parameter sweeps of a study: ``[sweep]`` in a study file (or the ``"sweep"`` entry of a study
dict) turns each variant into one variant per point of a grid or a zip of parameter lists.

    [sweep]
    kind = "grid"                      # every combination ("zip": the i-th value of each list)
    [sweep.values]
    "Controller.k" = [300.0, 350.0, 400.0, 450.0]
    "Controller.c" = [40.0, 60.0]

Each point's values are the variant's ``set`` over the variant's own; the point's variant is
named ``<variant>-<i>`` (``sweep-<i>`` for the implicit single variant) and labelled with its
values (``Controller.k=300, Controller.c=40``).  The summary tables get one column per swept
parameter (vscmg.campaigns.campaign).
"""

from __future__ import annotations

import itertools
import math
import re

from vscmg.errors import StudyError

SWEEP_KINDS = ("grid", "zip")
MAX_POINTS = 100_000
"""Most points a sweep may have (the study's run limit)."""
_PARAMETER = r"[A-Za-z_][A-Za-z0-9_]*\.[A-Za-z_][A-Za-z0-9_]*(\[[0-9]+(,[0-9]+)?\])?"


def _value_ok(v) -> bool:
    if isinstance(v, bool) or isinstance(v, str):
        return True
    return isinstance(v, (int, float)) and math.isfinite(v)


def sweep_points(where: str, sweep) -> list[dict[str, object]]:
    """The points of a ``[sweep]`` table (each a ``Component.variable`` -> value dict), checked;
    StudyError naming the entry otherwise."""
    if not isinstance(sweep, dict):
        raise StudyError(f"{where}: [sweep]: must be a table with 'values' (and 'kind'); got {sweep!r:.80}")
    unknown = sorted(set(sweep) - {"kind", "values"})
    if unknown:
        raise StudyError(f"{where}: [sweep]: unknown entry '{unknown[0]}' (a sweep has 'kind' and 'values')")
    kind = sweep.get("kind", "grid")
    if kind not in SWEEP_KINDS:
        raise StudyError(f"{where}: [sweep] kind: must be one of {', '.join(SWEEP_KINDS)}; got {kind!r}")
    values = sweep.get("values")
    if not isinstance(values, dict) or not values:
        raise StudyError(f"{where}: [sweep] values: must be a table of \"Component.variable\" = [values]")
    lists = {}
    for name, items in values.items():
        if not re.fullmatch(_PARAMETER, name):
            raise StudyError(f"{where}: [sweep] values: '{name}' is not a Component.variable name")
        if not isinstance(items, (list, tuple)) or not items or not all(_value_ok(v) for v in items):
            raise StudyError(f"{where}: [sweep] values: '{name}' must be a non-empty array of numbers, booleans "
                             f"or strings; got {items!r:.80}")
        lists[name] = list(items)
    names = list(lists)
    if kind == "zip":
        lengths = {len(v) for v in lists.values()}
        if len(lengths) > 1:
            shown = ", ".join(f"{n}: {len(v)}" for n, v in lists.items())
            raise StudyError(f"{where}: [sweep] kind = \"zip\" needs lists of one length; got {shown}")
        combos = list(zip(*lists.values(), strict=True))
    else:
        count = math.prod(len(v) for v in lists.values())
        if count > MAX_POINTS:
            raise StudyError(f"{where}: [sweep]: the grid has {count} points, more than {MAX_POINTS}")
        combos = list(itertools.product(*lists.values()))
    return [dict(zip(names, combo, strict=True)) for combo in combos]


def swept_variants(where: str, sweep, variants: list[dict], implicit: bool) -> list[dict]:
    """Each variant once per sweep point (``implicit``: the variants are the default single one)."""
    points = sweep_points(where, sweep)
    width = len(str(len(points) - 1))
    out = []
    for variant in variants:
        stem = "sweep" if implicit else variant["name"]
        for i, point in enumerate(points):
            label = ", ".join(f"{k}={v}" for k, v in point.items())
            out.append({**variant, "name": f"{stem}-{i:0{width}d}",
                        "label": label if implicit else f"{variant.get('label', variant['name'])}, {label}",
                        "set": {**variant.get("set", {}), **point}})
    return out
