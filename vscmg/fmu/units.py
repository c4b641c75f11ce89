"""The units the workbench's FMUs declare (modelDescription ``UnitDefinitions``).

Each unit name maps to its SI base-unit exponents (None: no SI expression with integer
exponents) and its display units with their factors.
"""

from __future__ import annotations

import numpy as np

# unit name -> (SI base-unit exponents, display units {name: factor})
UNITS: dict[str, tuple[dict[str, int] | None, dict[str, float]]] = {
    "1": ({}, {}),
    "s": ({"s": 1}, {}),
    "rad": ({"rad": 1}, {"deg": 180.0 / np.pi}),
    "rad/s": ({"rad": 1, "s": -1}, {"deg/s": 180.0 / np.pi, "rpm": 60.0 / (2.0 * np.pi),
                                    "rev/d": 86400.0 / (2.0 * np.pi)}),
    "rad/s2": ({"rad": 1, "s": -2}, {"deg/s2": 180.0 / np.pi}),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, {}),
    "N.m.s": ({"kg": 1, "m": 2, "s": -1}, {}),
    "N.m.s/rad": ({"kg": 1, "m": 2, "s": -1, "rad": -1}, {}),
    "1/(N.m.s)": ({"kg": -1, "m": -2, "s": 1}, {}),
    "kg.m2": ({"kg": 1, "m": 2}, {}),
    "J": ({"kg": 1, "m": 2, "s": -2}, {"Wh": 1.0 / 3600.0, "MJ": 1e-6}),
    "W": ({"kg": 1, "m": 2, "s": -3}, {}),
    "W.h": ({"kg": 1, "m": 2, "s": -2}, {}),
    "W.h/kg": ({"m": 2, "s": -2}, {}),
    "W/m2": ({"kg": 1, "s": -3}, {}),
    "m2": ({"m": 2}, {}),
    "kg": ({"kg": 1}, {}),
    "1/s": ({"s": -1}, {}),
    "1/s2": ({"s": -2}, {}),
    "Hz": ({"s": -1}, {}),
    "m": ({"m": 1}, {"km": 1e-3}),
    "m/s": ({"m": 1, "s": -1}, {"km/s": 1e-3}),
    "m3/s2": ({"m": 3, "s": -2}, {}),
    "A": ({"A": 1}, {}),
    "V": ({"kg": 1, "m": 2, "s": -3, "A": -1}, {}),
    "Ohm": ({"kg": 1, "m": 2, "s": -3, "A": -2}, {}),
    "H": ({"kg": 1, "m": 2, "s": -2, "A": -2}, {}),
    "N.m/A": ({"kg": 1, "m": 2, "s": -2, "A": -1}, {}),
    "V.s/rad": ({"kg": 1, "m": 2, "s": -2, "A": -1, "rad": -1}, {}),
    "kg.m": ({"kg": 1, "m": 1}, {}),
    "deg/h": ({"rad": 1, "s": -1}, {}),
    "arcsec": ({"rad": 1}, {}),
    # gyro noise densities: no SI expression with integer exponents, so no BaseUnit (FMI 2.0 allows that)
    "deg/sqrt(h)": (None, {}),
    "deg/h/sqrt(h)": (None, {}),
}
UNIT_FACTORS = {"deg/h": np.pi / 180.0 / 3600.0, "arcsec": np.pi / 180.0 / 3600.0, "W.h": 3600.0, "W.h/kg": 3600.0}
"""Units that are a multiple of their SI base units (value in SI = factor x value)."""
