"""The Reference FMU's orbit and table modes (docs/model.md §12.4, thesis §4.1), as a master sees them."""

import numpy as np
import pytest

from vscmg.core.attitude import q_matrix
from vscmg.core.orbit import IRIDIUM_ELEMENTS, KeplerOrbit, in_shadow, sun_direction
from vscmg.cosim.fmi import FmuError, Slave
from vscmg.system import workbench
from vscmg.system.reference_table import export_reference

ORBIT = {k.split(".", 1)[1]: v for k, v in workbench.table_5_2_parameters().items() if k.startswith("Reference.")}
OUTPUTS = [f"beta_r[{i}]" for i in range(4)] + [f"omega_r[{i}]" for i in (1, 2, 3)] + \
          [f"omega_r_dot[{i}]" for i in (1, 2, 3)] + ["P_ref"]
PERIOD = 2 * np.pi / IRIDIUM_ELEMENTS["mean_motion"]


class Stepper:
    """Step a Reference FMU to arbitrary increasing times (variable communication steps)."""

    def __init__(self, slave):
        self.slave, self.t = slave, 0.0
        self.vrs = slave.value_references(OUTPUTS)

    def at(self, t):
        if t > self.t:
            self.slave.do_step(self.t, t - self.t)
            self.t = t
        v = np.array(self.slave.get_real(self.vrs))
        return v[:4], v[4:7], v[7:10], v[10]


@pytest.fixture
def orbit_reference(fmus):
    with Slave(fmus["Reference"]) as ref:
        ref.initialize(0.0, None, ORBIT)
        yield Stepper(ref)


def test_rates_match_central_differences_of_the_fmus_own_outputs(orbit_reference):
    rng = np.random.default_rng(70)
    h = 1e-3
    worst_w = worst_wd = 0.0
    for t in np.sort(rng.uniform(h, PERIOD, 1000)):
        b_m, w_m, _, _ = orbit_reference.at(t - h)
        beta, w, wd, _ = orbit_reference.at(t)
        b_p, w_p, _, _ = orbit_reference.at(t + h)
        w_fd = 2.0 * q_matrix(beta).T @ ((b_p - b_m) / (2 * h))
        worst_w = max(worst_w, np.max(np.abs(w_fd - w)))
        worst_wd = max(worst_wd, np.max(np.abs((w_p - w_m) / (2 * h) - wd)))
    assert worst_w < 1e-9 and worst_wd < 1e-9


def test_one_orbit_typical_values_and_continuous_sign(orbit_reference):
    beta0, w0, _, P0 = orbit_reference.at(0.0)
    np.testing.assert_allclose(w0, [0.52e-3, -1.11e-3, -0.26e-3], atol=0.01e-3)
    assert P0 == 1000.0  # the regulation power profile by default, as in the thesis
    previous, peak = beta0, 0.0
    for t in np.arange(1.0, PERIOD, 1.0):
        beta, w, _, _ = orbit_reference.at(t)
        assert beta @ previous > 0.99  # no sign jump (a 360 deg command for controller I)
        previous, peak = beta, max(peak, np.linalg.norm(w))
    assert peak == pytest.approx(0.044, abs=0.001)


@pytest.mark.slow
def test_table_mode_reproduces_orbit_mode_within_the_interpolation_bound(system_ssp, fmus, tmp_path):
    spacing, stop = 0.5, 1200.0  # covers the fast pass over the target near t = 600 s
    table = export_reference(system_ssp, tmp_path / "ref.csv", stop, spacing, "tracking-controller2")
    data = np.genfromtxt(table, delimiter=",", names=True)
    w_tab = np.column_stack([data[f"omega_r{i}"] for i in (1, 2, 3)])
    b_tab = np.column_stack([data[f"beta_r{i}"] for i in range(4)])
    # linear interpolation error <= h^2/8 max|f''|; f'' estimated from the table's second differences
    bound_w = spacing**2 / 8 * np.max(np.abs(np.diff(w_tab, 2, axis=0))) / spacing**2 * 1.5 + 1e-12
    bound_b = spacing**2 / 8 * np.max(np.abs(np.diff(b_tab, 2, axis=0))) / spacing**2 * 1.5 + 1e-12
    with Slave(fmus["Reference"], "orbit") as a, Slave(fmus["Reference"], "table") as b:
        a.initialize(0.0, stop, ORBIT)
        b.initialize(0.0, stop, {"mode": "table", "table": str(table), "power_mode": "table"})
        orbit, tab = Stepper(a), Stepper(b)
        worst_w = worst_b = 0.0
        for t in np.arange(0.0, stop, 0.1):
            b1, w1, _, p1 = orbit.at(t)
            b2, w2, _, p2 = tab.at(t)
            worst_w, worst_b = max(worst_w, np.max(np.abs(w1 - w2))), max(worst_b, np.max(np.abs(b1 - b2)))
            assert p1 == pytest.approx(p2, abs=1e-9)
    assert worst_w <= bound_w and worst_b <= bound_b
    assert worst_w > 0.0  # the table really was interpolated


@pytest.mark.parametrize("parameters, words", [
    ({"eccentricity": 1.0}, ["Reference", "'eccentricity'", "[0, 1)"]),
    ({"mean_motion": -1e-3}, ["Reference", "'mean_motion'", "positive"]),
    ({"epoch_jd": 12.0}, ["Reference", "'epoch_jd'", "must be a Julian date"]),
    ({"sun_direction[1]": 2.0}, ["Reference", "sun_direction", "unit vector"]),
    ({"mode": "table"}, ["Reference", "'table'", "needs the path"]),
    ({"mode": "table", "table": "missing.csv"}, ["Reference", "'table'", "missing.csv' not found"]),
    ({"power_mode": 7}, ["Reference", "power_mode", "1 = profile, 2 = orbit, 3 = table; got 7"]),
])
def test_bad_reference_parameters_fail_before_any_step(fmus, parameters, words):
    with Slave(fmus["Reference"]) as ref:
        with pytest.raises(FmuError) as info:
            ref.initialize(0.0, 100.0, {**ORBIT, **parameters})
    for word in words:
        assert word in str(info.value), str(info.value)


def test_malformed_or_short_tables_fail_at_initialisation(fmus, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time,beta_r[0],beta_r[1]\n0,1,0\n1,1,0\n")
    with Slave(fmus["Reference"]) as ref, pytest.raises(FmuError, match=r"Reference.*lacks the column"):
        ref.initialize(0.0, 10.0, {"mode": "table", "table": str(bad)})
    short = tmp_path / "short.csv"
    short.write_text(",".join(["time", "beta_r[0]", "beta_r[1]", "beta_r[2]", "beta_r[3]", "omega_r[1]",
                               "omega_r[2]", "omega_r[3]", "omega_r_dot[1]", "omega_r_dot[2]", "omega_r_dot[3]"])
                     + "\n0,1,0,0,0,0,0,0,0,0,0\n5,1,0,0,0,0,0,0,0,0,0\n")
    with Slave(fmus["Reference"]) as ref, pytest.raises(FmuError, match=r"covers 0 .. 5 s, the run needs 0 .. 10 s"):
        ref.initialize(0.0, 10.0, {"mode": "table", "table": str(short)})


@pytest.mark.parametrize("sun_in_plane", [False, True])
def test_orbit_power_mode_follows_the_shadow(fmus, sun_in_plane):
    """At the epoch the sun is 66 deg off the orbit plane (no eclipse, asin(R/r) = 64 deg); with
    the sun in the orbit plane about a third of the orbit is in shadow."""
    orbit = KeplerOrbit(**IRIDIUM_ELEMENTS)
    r0 = orbit.state(0.0)[0]
    sun = r0 / np.linalg.norm(r0) if sun_in_plane else sun_direction(ORBIT["epoch_jd"])
    extra = {f"sun_direction[{i + 1}]": float(sun[i]) for i in range(3)} if sun_in_plane else {}
    with Slave(fmus["Reference"]) as ref:
        ref.initialize(0.0, None, {**ORBIT, **extra, "mode": "regulation", "power_mode": "orbit",
                                   "P_sunlight": 900.0, "P_eclipse": -700.0})
        stepper = Stepper(ref)
        levels = []
        for t in np.arange(0.0, PERIOD, 20.0):
            P = stepper.at(t)[3]
            assert P == (-700.0 if in_shadow(orbit.state(t)[0], sun) else 900.0)
            levels.append(P)
    share = levels.count(-700.0) / len(levels)
    assert (0.3 < share < 0.45) if sun_in_plane else share == 0.0
