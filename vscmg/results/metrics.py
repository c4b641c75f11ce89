"""Run metrics computed at every communication point (not from the recorded rows).

The master feeds :class:`RunMetrics` each point's full row, whatever the output
interval, so a thinned or Jacobi run reports the same figures as a full one.  The
same class summarises a table of rows after the fact (``from_rows``).

Power tracking: ``Plant.P_W`` at t_k is the wheel power over the step that ended
at t_k, commanded from the power command (``Reference.P_ref``, or ``PowerSystem.P_ref``
in the power-bus system) ``lag`` steps earlier (1 step when the
master propagates feedthrough; one more per feedthrough block on the path from the
Reference to the Plant in Jacobi mode).  The tracking error compares those two;
the same-time difference also contains the zero-order-hold lag.
"""

from __future__ import annotations

import math
import re
from collections import deque

import numpy as np

from vscmg.core.attitude import error_angles
from vscmg.roles import Roles

SETTLING_THRESHOLD_DEG = 0.1
"""Attitude error [deg] below which the response counts as settled."""
LATE_WINDOW_START_S = 400.0
"""The largest attitude error after this time [s] is reported too (thesis Fig. 6.1 window)."""
SINGULAR_FRACTION = 0.01
"""A singularity measure below this fraction of |H| counts as near-singular (warning)."""
WHEEL_AT_REST_RAD_S = 1.0
"""A wheel slower than this [rad/s] counts as at rest (no wheel-mode authority or power)."""


def _indices(columns: list[str], prefix: str, indices) -> list[int] | None:
    names = [f"{prefix}[{i}]" for i in indices]
    if not all(n in columns for n in names):
        return None
    return [columns.index(n) for n in names]


def unit_indices(columns: list[str], prefix: str) -> list[int]:
    """Positions of ``prefix[1]``, ``prefix[2]``, ... (the actuator units present)."""
    pattern = re.compile(re.escape(prefix) + r"\[(\d+)\]")
    found = sorted((int(m.group(1)), i) for i, c in enumerate(columns) if (m := pattern.fullmatch(c)))
    return [i for _, i in found]


class RunMetrics:
    """Accumulates the summary figures of a run, block of communication points by block (``update_rows``)."""

    def __init__(self, columns: list[str], step: float | None, lag: int | None = 1, roles: Roles | None = None):
        self.step = step
        self.lag = lag
        roles = Roles.from_columns(columns) if roles is None else roles
        col = {c: i for i, c in enumerate(columns)}
        plant, power_command = roles.plant, roles.power_command
        self._beta = _indices(columns, f"{plant}.beta", range(4))
        self._beta_r = _indices(columns, roles.column("reference", "beta_r"), range(4))
        self._w_err = _indices(columns, roles.column("controller", "omega_err"), range(1, 4))
        self._gdot = unit_indices(columns, f"{plant}.gamma_dot")
        self._Omega = unit_indices(columns, f"{plant}.Omega")
        self._H = _indices(columns, f"{plant}.H_N", range(1, 4))
        self._delta = col.get(roles.column("controller", "delta"))
        self._robust = col.get(roles.column("controller", "robust_inverse"))
        self._Hnorm = col.get(f"{plant}.H_norm")
        self._P_W, self._P_ref = col.get(f"{plant}.P_W"), col.get(power_command or "")
        self._T_W = col.get(f"{plant}.T_W")
        self.points = 0
        self.t_first = self.t_last = None
        self.err_last = self.err_max = None
        self.err_late_max = None
        self._last_above_next = None  # time of the point after the last one above the threshold
        self._above_at_last = False
        self.rate_err_last = None
        self.gimbal_rate_peak = None
        self.delta_min = None
        self.robust_points = 0
        self.singular_points = 0
        self.rest_points = [0] * len(self._Omega)
        self._P_ref_history: deque[float] = deque(maxlen=(lag or 1) + 1)
        self.power_err_max = None
        self.power_same_time_max = None
        self.energy_commanded = 0.0
        self.T_W_first = self.T_W_last = None
        self.H0 = None
        self.H_drift_max = 0.0
        self.bus = BusMetrics(col, step) if BusMetrics.present(col) else None
        self.drives = DriveMetrics(columns, plant, step)
        wheels = next((c[: -len(".u_s_motor[1]")] for c in columns if c.endswith(".u_s_motor[1]")), None)
        self._P_elec = col.get(f"{wheels}.P_elec") if wheels else None
        self.electrical_err_max = None  # |P_elec - P_ref| of the wheel motors, at the same point
        self.P_ref_peak = 0.0

    @classmethod
    def from_rows(cls, data: np.ndarray, step: float | None, lag: int | None = 1,
                  roles: Roles | None = None) -> RunMetrics:
        """Metrics of a recorded table (every row is taken as a communication point)."""
        columns = list(data.dtype.names)
        metrics = cls(columns, step, lag, roles)
        table = np.column_stack([data[c] for c in columns]) if len(data) else np.zeros((0, len(columns)))
        for first in range(0, len(table), 4096):
            metrics.update_rows(table[first:first + 4096])
        return metrics

    def update_rows(self, rows: np.ndarray) -> None:
        """The next communication points, one row each (time, then every column), in order."""
        if len(rows) == 0:
            return
        t = rows[:, 0]
        first = self.points  # global index of rows[0]
        if first == 0:
            self.t_first = float(t[0])
        self.t_last = float(t[-1])
        self.points += len(rows)
        if self._beta is not None and self._beta_r is not None:
            b, r = rows[:, self._beta], rows[:, self._beta_r]
            nb, nr = np.sqrt(np.sum(b * b, axis=1)), np.sqrt(np.sum(r * r, axis=1))
            valid = (nb > 0) & (nr > 0)
            if valid.any():
                b, r, nb, nr, tv = b[valid], r[valid], nb[valid], nr[valid], t[valid]
                err = np.degrees(error_angles(b / nb[:, None], r / nr[:, None]))
                above = err > SETTLING_THRESHOLD_DEG
                # settling: the time of the point after the last one above the threshold
                after_above = np.flatnonzero(np.concatenate(([self._above_at_last], above[:-1])))
                if len(after_above):
                    self._last_above_next = float(tv[after_above[-1]])
                self._above_at_last = bool(above[-1])
                self.err_last = float(err[-1])
                self.err_max = _max(self.err_max, err)
                late = err[tv >= LATE_WINDOW_START_S]
                if len(late):
                    self.err_late_max = _max(self.err_late_max, late)
        if self._w_err is not None:
            self.rate_err_last = math.sqrt(float(np.sum(rows[-1, self._w_err] ** 2)))
        if self._gdot:
            self.gimbal_rate_peak = _max(self.gimbal_rate_peak, np.abs(rows[:, self._gdot]))
        if self._delta is not None:
            d = rows[:, self._delta]
            self.delta_min = _min(self.delta_min, d)
            if self._Hnorm is not None:
                self.singular_points += int(np.count_nonzero(d < SINGULAR_FRACTION * rows[:, self._Hnorm]))
        if self._robust is not None:
            self.robust_points += int(np.count_nonzero(rows[:, self._robust] != 0))
        for j, i in enumerate(self._Omega):
            self.rest_points[j] += int(np.count_nonzero(np.abs(rows[:, i]) < WHEEL_AT_REST_RAD_S))
        if self._P_W is not None and self._P_ref is not None:
            p_w, p_ref = rows[:, self._P_W], rows[:, self._P_ref]
            history = np.array(self._P_ref_history)  # the P_ref of the points before these
            p_ref_all = np.concatenate((history, p_ref))
            k = np.arange(first, first + len(rows))
            later = k >= 1
            if later.any():
                self.power_same_time_max = _max(self.power_same_time_max, np.abs(p_w - p_ref)[later])
                if self.lag is not None and self.lag >= 1:
                    lagged = k >= self.lag
                    if lagged.any():
                        source = np.flatnonzero(lagged) + len(history) - self.lag
                        self.power_err_max = _max(self.power_err_max, np.abs(p_w[lagged] - p_ref_all[source]))
                if self.step:
                    previous = p_ref_all[len(history) - 1:len(p_ref_all) - 1] if first else p_ref[:-1]
                    energy = self.energy_commanded
                    for p in previous.tolist():  # the running sum, in time order
                        energy += self.step * p
                    self.energy_commanded = energy
            self._P_ref_history.extend(p_ref[-self._P_ref_history.maxlen:].tolist())
        if self._P_elec is not None and self._P_ref is not None:
            # P_elec at t_k: the wheel motors' draw over the step from t_k, for the command made at t_k
            difference = np.abs(rows[:, self._P_elec] - rows[:, self._P_ref])
            self.electrical_err_max = _max(self.electrical_err_max, difference)
            self.P_ref_peak = max(self.P_ref_peak, float(np.max(np.abs(rows[:, self._P_ref]))))
        if self._T_W is not None:
            if self.T_W_first is None:
                self.T_W_first = float(rows[0, self._T_W])
            self.T_W_last = float(rows[-1, self._T_W])
        if self._H is not None:
            H = rows[:, self._H]
            if self.H0 is None:
                self.H0 = H[0].tolist()
            drift = np.sqrt(np.sum((H - np.asarray(self.H0)) ** 2, axis=1))
            self.H_drift_max = max(self.H_drift_max, float(np.max(drift)))
        if self.bus is not None:
            self.bus.update_rows(rows)
        self.drives.update_rows(rows)

    def summary(self) -> tuple[dict, list[str]]:
        """(figures, warnings); figures are SI unless the name says otherwise; never NaN or infinite."""
        out: dict = {"metrics_points": self.points}
        warnings: list[str] = []
        h = self.step or 0.0
        if self.err_last is not None:
            out["attitude_error_final_deg"] = self.err_last
            out["attitude_error_max_deg"] = self.err_max
            out["settling_threshold_deg"] = SETTLING_THRESHOLD_DEG
            if self._above_at_last:
                out["settling_time_s"] = None
            else:
                out["settling_time_s"] = self._last_above_next if self._last_above_next is not None else self.t_first
            if self.err_late_max is not None:
                out[f"attitude_error_max_after_{int(LATE_WINDOW_START_S)}s_deg"] = self.err_late_max
        if self.rate_err_last is not None:
            out["rate_error_final_rad_s"] = self.rate_err_last
        if self.gimbal_rate_peak is not None:
            out["peak_gimbal_rate_rad_s"] = self.gimbal_rate_peak
            out["peak_gimbal_rate_deg_s"] = math.degrees(self.gimbal_rate_peak)
        if self.delta_min is not None:
            out["min_singularity_measure_Nms"] = self.delta_min
        if self.power_err_max is not None:
            out["power_tracking_error_max_W"] = self.power_err_max
            out["power_tracking_lag_steps"] = self.lag
        if self.electrical_err_max is not None:
            out["wheel_electrical_power_error_max_W"] = self.electrical_err_max
            if self.P_ref_peak > 0.0:
                out["wheel_electrical_power_error_rel"] = self.electrical_err_max / self.P_ref_peak
        if self.power_same_time_max is not None:
            out["power_difference_same_time_max_W"] = self.power_same_time_max
        if self.T_W_first is not None and self._P_ref is not None and self.step:
            stored = self.T_W_last - self.T_W_first
            out["energy_stored_J"] = stored
            out["energy_error_J"] = stored - self.energy_commanded
        if self.H0 is not None:
            H0 = math.sqrt(sum(x * x for x in self.H0))
            out["momentum_drift_Nms"] = self.H_drift_max
            if H0 > 0.0:
                out["momentum_drift_rel"] = self.H_drift_max / H0
            else:
                out["momentum_drift_rel"] = None
                out["momentum_drift_rel_reason"] = "|H_N(0)| = 0: a relative drift is undefined; see momentum_drift_Nms"
        if self.robust_points:
            warnings.append(f"the steering used a damped (singularity-robust) inverse at {self.robust_points} of "
                            f"{self.points} points ({self.robust_points * h:g} s): near a singular configuration")
        if self.singular_points:
            warnings.append(f"the singularity measure was below {SINGULAR_FRACTION:g} |H| at {self.singular_points} "
                            f"of {self.points} points ({self.singular_points * h:g} s; min delta = "
                            f"{self.delta_min:.4g} N m s)")
        for j, count in enumerate(self.rest_points, start=1):
            if count:
                warnings.append(f"wheel {j} was at rest (|Omega| < {WHEEL_AT_REST_RAD_S:g} rad/s) at {count} of "
                                f"{self.points} points ({count * h:g} s): no wheel torque or power from it")
        if self.bus is not None:
            stored = self.T_W_last - self.T_W_first if self.T_W_first is not None else None
            warnings.extend(self.bus.summary(out, stored))
        warnings.extend(self.drives.summary(out))
        out["warnings"] = warnings
        return finite_or_none(out), warnings


class BusMetrics:
    """The power bus of a run (PowerSystem outputs, docs/model.md §18), point by point: the energy the
    storage was to absorb, the bus energy error, shed and unserved energy, the eclipses and the
    state of charge (with the depth of discharge of each eclipse)."""

    COLUMNS = ("P_storage", "E_bus", "eclipse", "P_shed", "P_unserved", "SOC", "P_array")
    PREFIX = "PowerSystem."

    @classmethod
    def present(cls, col: dict[str, int]) -> bool:
        return all(cls.PREFIX + c in col for c in cls.COLUMNS)

    def __init__(self, col: dict[str, int], step: float | None):
        self.i = {c: col[self.PREFIX + c] for c in self.COLUMNS}
        self.flywheel_mass = col.get(self.PREFIX + "flywheel_mass")
        self.battery_mass = col.get("Battery.mass")
        # depth of discharge: of a battery's capacity, else of the flywheels' usable energy range
        self.soc_dod = col.get("Battery.SOC", self.i["SOC"])
        self.step = step or 0.0
        self.to_storage = self.throughput = self.shed = self.unserved = 0.0
        self.limited_points = 0
        self.E_bus_max = 0.0
        self.E_bus_last = None
        self.soc_min = self.soc_max = self.soc_last = None
        self.P_array_max = 0.0
        self.entries: list[float] = []
        self.exits: list[float] = []
        self.in_eclipse = None
        self.dod: list[float] = []  # SOC at each eclipse entry minus the lowest SOC until its exit
        self.discharged: list[float] = []  # energy the storage gave the bus in each eclipse [J]
        self._soc_entry = self._soc_low = None
        self._held = None  # the last row of the previous block (its flows are held over the next step)
        self.masses: tuple[float | None, float | None] = (None, None)

    def update_rows(self, rows: np.ndarray) -> None:
        i, h = self.i, self.step
        held = rows if self._held is None else np.vstack((self._held, rows))
        steps = held[:-1]  # each of these points' flows held over the step after it
        self.to_storage += h * float(np.sum(steps[:, i["P_storage"]]))
        self.throughput += h * float(np.sum(np.abs(steps[:, i["P_storage"]])))
        self.shed += h * float(np.sum(steps[:, i["P_shed"]]))
        self.unserved += h * float(np.sum(steps[:, i["P_unserved"]]))
        self.limited_points += int(np.count_nonzero((rows[:, i["P_shed"]] > 0) | (rows[:, i["P_unserved"]] > 0)))
        self.E_bus_max = max(self.E_bus_max, float(np.max(np.abs(rows[:, i["E_bus"]]))))
        self.E_bus_last = float(rows[-1, i["E_bus"]])
        soc = rows[:, i["SOC"]]
        self.soc_min = _min(self.soc_min, soc)
        self.soc_max = _max(self.soc_max, soc)
        self.soc_last = float(soc[-1])
        self.P_array_max = max(self.P_array_max, float(np.max(rows[:, i["P_array"]])))
        for row in rows:  # eclipse transitions: few per orbit, each point checked
            dark = row[i["eclipse"]] > 0.5
            soc_now = float(row[self.soc_dod])
            if self.in_eclipse is None:
                self.in_eclipse = dark
                if dark:
                    self._soc_entry = self._soc_low = soc_now
                    self.discharged.append(0.0)
                continue
            if dark and not self.in_eclipse:
                self.entries.append(float(row[0]))
                self._soc_entry = self._soc_low = soc_now
                self.discharged.append(0.0)
            elif not dark and self.in_eclipse:
                self.exits.append(float(row[0]))
                self.dod.append(self._soc_entry - self._soc_low)
            if dark:
                self._soc_low = min(self._soc_low, soc_now)
                self.discharged[-1] += h * max(0.0, -float(row[i["P_storage"]]))
            self.in_eclipse = dark
        last = rows[-1]
        self.masses = (float(last[self.flywheel_mass]) if self.flywheel_mass is not None else None,
                       float(last[self.battery_mass]) if self.battery_mass is not None else None)
        self._held = rows[-1:].copy()

    def summary(self, out: dict, stored: float | None) -> list[str]:
        """Add the bus figures to ``out``; returns the warnings.  ``stored``: the flywheels' ΔT_W
        (None without a Plant)."""
        from vscmg.core.power import WH, battery_default

        out.update({
            "bus_energy_to_storage_J": self.to_storage, "bus_energy_throughput_J": self.throughput,
            "bus_energy_error_final_J": self.E_bus_last, "bus_energy_error_max_J": self.E_bus_max,
            "energy_shed_J": self.shed, "energy_unserved_J": self.unserved,
            "storage_limited_s": self.limited_points * self.step,
            "soc_min": self.soc_min, "soc_max": self.soc_max, "soc_final": self.soc_last,
            "array_power_max_W": self.P_array_max,
            "eclipse_entries_s": self.entries, "eclipse_exits_s": self.exits,
            "depth_of_discharge_per_eclipse": self.dod,
            "storage_discharge_per_eclipse_J": self.discharged,
        })
        flywheels, battery = self.masses
        if flywheels is not None:
            out["flywheel_rotor_mass_kg"] = flywheels
        if battery is not None:
            out["battery_mass_kg"] = battery
        elif self.discharged:  # what a battery doing the flywheels' storage job would weigh
            depth = battery_default("soc_max") - battery_default("soc_min")  # the Battery block's defaults
            out["battery_equivalent_mass_kg"] = (max(self.discharged) / battery_default("eta_discharge") / depth / WH
                                                 / battery_default("specific_energy"))
        if stored is not None and battery is None and self.throughput > 0.0:
            out["storage_energy_error_J"] = stored - self.to_storage
            out["storage_energy_error_rel"] = abs(stored - self.to_storage) / self.throughput
        warnings = []
        if self.limited_points:
            warnings.append(f"the storage was full or empty at {self.limited_points} points "
                            f"({self.limited_points * self.step:g} s): {self.shed:.4g} J of array power shed, "
                            f"{self.unserved:.4g} J of load not served")
        return warnings


class DriveMetrics:
    """The motor drives of a torque-input run (docs/model.md §16), point by point: per motor set and unit
    the time at a limit (``X.saturated[j]``, held over the step after each point), the worst
    shortfall (``X.torque_shortfall[j]``) and the peak torque, and the plant's peak load torques."""

    LOADS = ("u_g_load", "u_s_load")

    def __init__(self, columns: list[str], plant: str, step: float | None):
        self.step = step or 0.0
        self.sets: dict[str, tuple[list[int], list[int], list[int]]] = {}
        for c in columns:
            if c.endswith(".saturated[1]"):
                name = c[: -len(".saturated[1]")]
                torque = next((t for t in ("u_g_motor", "u_s_motor") if f"{name}.{t}[1]" in columns), None)
                self.sets[name] = (unit_indices(columns, f"{name}.saturated"),
                                   unit_indices(columns, f"{name}.torque_shortfall"),
                                   unit_indices(columns, f"{name}.{torque}") if torque else [])
        self.loads = {load: unit_indices(columns, f"{plant}.{load}") for load in self.LOADS}
        self.loads = {k: v for k, v in self.loads.items() if v}
        self.saturated = {name: np.zeros(len(idx[0]), dtype=np.int64) for name, idx in self.sets.items()}
        self.shortfall = {name: np.zeros(len(idx[0])) for name, idx in self.sets.items()}
        self.torque_peak = {name: np.zeros(len(idx[2])) for name, idx in self.sets.items()}
        self.load_peak = {k: np.zeros(len(v)) for k, v in self.loads.items()}
        self.first_saturated: dict[str, float | None] = dict.fromkeys(self.sets)

    def update_rows(self, rows: np.ndarray) -> None:
        for name, (sat, short, torque) in self.sets.items():
            flags = rows[:, sat] > 0.5
            self.saturated[name] += np.count_nonzero(flags, axis=0)
            self.shortfall[name] = np.maximum(self.shortfall[name], np.max(rows[:, short], axis=0))
            if torque:
                self.torque_peak[name] = np.maximum(self.torque_peak[name], np.max(np.abs(rows[:, torque]), axis=0))
            if self.first_saturated[name] is None and flags.any():
                self.first_saturated[name] = float(rows[int(np.flatnonzero(flags.any(axis=1))[0]), 0])
        for load, idx in self.loads.items():
            self.load_peak[load] = np.maximum(self.load_peak[load], np.max(np.abs(rows[:, idx]), axis=0))

    def summary(self, out: dict) -> list[str]:
        """Add the drive figures to ``out``; returns a warning per motor set that reached a limit."""
        warnings = []
        for load, peak in self.load_peak.items():
            out[f"{load}_peak_Nm"] = peak.tolist()
        for name in self.sets:
            seconds = (self.saturated[name] * self.step).tolist()
            out.setdefault("drive_saturation", {})[name] = {
                "time_saturated_s": seconds, "worst_shortfall_Nm": self.shortfall[name].tolist(),
                "torque_peak_Nm": self.torque_peak[name].tolist(), "first_saturated_s": self.first_saturated[name]}
            units = [f"{j} ({t:g} s, worst shortfall {w:.4g} N m)" for j, (t, w, c) in
                     enumerate(zip(seconds, self.shortfall[name], self.saturated[name], strict=True), start=1) if c]
            if units:
                warnings.append(f"{name}: the drive was at its current, voltage or torque limit from t = "
                                f"{self.first_saturated[name]:g} s, units " + "; ".join(units) +
                                ": the motor is undersized for the load")
        return warnings


def _max(current: float | None, values: np.ndarray) -> float:
    peak = float(np.max(values))
    return peak if current is None else max(current, peak)


def _min(current: float | None, values: np.ndarray) -> float:
    low = float(np.min(values))
    return low if current is None else min(current, low)


def finite_or_none(value):
    """The same structure with every NaN or infinite float replaced by None (strict JSON)."""
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def fraction_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Clopper-Pearson (exact binomial) interval [low, high] of a fraction from ``successes`` of
    ``trials``: ``low`` is the fraction at which ``successes`` or more would happen with
    probability (1 - confidence)/2, ``high`` the one at which ``successes`` or fewer would;
    0 and 1 at the ends.  The beta quantiles are the inverse regularised incomplete beta
    function (scipy.special.betaincinv(a, b, q) = scipy.stats.beta.ppf(q, a, b)): scipy.special
    imports in a fraction of scipy.stats' time (README, Speed)."""
    from scipy.special import betaincinv

    if not 0 <= successes <= trials or trials == 0:
        raise ValueError(f"fraction_interval: {successes} successes of {trials} trials")
    tail = (1.0 - confidence) / 2.0
    low = 0.0 if successes == 0 else float(betaincinv(successes, trials - successes + 1, tail))
    high = 1.0 if successes == trials else float(betaincinv(successes + 1, trials - successes, 1.0 - tail))
    return low, high
