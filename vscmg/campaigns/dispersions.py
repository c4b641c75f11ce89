"""Monte-Carlo dispersions of a study (docs/studies.md): what one ``[[montecarlo.disperse]]`` entry
says and one draw of it."""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from vscmg.errors import StudyError

DISTRIBUTIONS = ("normal", "uniform", "truncated_normal", "unit_quaternion", "seed")


@dataclass(frozen=True)
class Dispersion:
    parameter: str
    distribution: str
    relative: float | None = None
    std: float | None = None
    low: float | None = None
    high: float | None = None
    per_element: bool = True


def elements(parameter: str, values: dict[str, str]) -> list[str]:
    """The elements of ``parameter`` among ``values``: itself, or ``parameter[i]``... in index order."""
    if parameter in values:
        return [parameter]
    found = [k for k in values if k.startswith(parameter + "[")]
    return sorted(found, key=lambda k: [int(x) for x in re.findall(r"\d+", k[len(parameter):])])


def draw(d: Dispersion, values: dict[str, str], rng: np.random.Generator, where: str) -> dict[str, str]:
    """One Monte-Carlo draw of ``d`` around the set's ``values`` (``Component.variable`` -> text):
    the dispersed elements' new values as text; StudyError (``where`` names the entry) otherwise."""
    if d.distribution == "seed":
        return {d.parameter: str(int(rng.integers(1, 2**31 - 1)))}
    keys = elements(d.parameter, values)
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
