"""The PowerSystem and Battery FMUs as a host drives them (docs/model.md §18): timing of the bus
bookkeeping, the storage limits, parameter errors that name the variable."""

import math

import numpy as np
import pytest

from vscmg.core.power import SOLAR_CONSTANT, WH
from vscmg.cosim.fmi import FmuError, Slave

SUNLIT = {"beta[0]": 1.0, "r_N[1]": 7.0e6, "s_N[1]": 1.0}  # sun along x: the default tracking array (axis y) is lit
PEAK = 0.28 * 4.4 * SOLAR_CONSTANT


def test_power_system_books_what_the_storage_took_one_step_later(fmus):
    """A storage that takes 90 % of each command, reported at the next point as the Plant's P_W is:
    E_bus(t_k+1) = E_bus(t_k) + h (surplus_k - P_W(t_k+1))."""
    h = 0.1
    with Slave(fmus["PowerSystem"]) as ps:
        ps.initialize(0.0)
        ps.set_values({**SUNLIT, "T_W": 5e7})
        expected_E, rows = 0.0, []
        for k in range(50):
            out = ps.get_values(["P_ref", "P_array", "P_load", "P_storage", "E_bus"])
            assert out["E_bus"] == pytest.approx(expected_E, abs=1e-9)
            rows.append(out)
            ps.do_step(k * h, h)
            taken = 0.9 * out["P_ref"]
            ps.set_values({"P_W": taken})
            expected_E += h * (out["P_storage"] - taken)
        assert rows[0]["P_array"] == pytest.approx(PEAK) and rows[0]["P_load"] == pytest.approx(680.0)
        assert rows[0]["P_ref"] == pytest.approx(PEAK - 680.0)  # no error yet: the surplus
        assert rows[-1]["P_ref"] > rows[0]["P_ref"]  # the shortfall raises the command


def test_power_system_eclipse_and_soc_from_its_inputs(fmus):
    rpm = 2.0 * math.pi / 60.0
    with Slave(fmus["PowerSystem"]) as ps:
        ps.initialize(0.0)
        T_mid = 0.5 * 4 * 0.7 * ((20000.0 * rpm) ** 2 + (70000.0 * rpm) ** 2) / 2.0
        ps.set_values({**SUNLIT, "r_N[1]": -7.0e6, "T_W": T_mid})  # behind the Earth: in its shadow
        out = ps.get_values(["eclipse", "P_array", "P_ref", "SOC"])
        assert out["eclipse"] == 1.0 and out["P_array"] == 0.0 and out["P_ref"] == pytest.approx(-680.0)
        assert out["SOC"] == pytest.approx(0.5, rel=1e-12)
        ps.set_values({"r_N[2]": 7.0e6, "r_N[1]": -1.0e6})  # far off the shadow axis: lit again
        assert ps.get_values(["eclipse"])["eclipse"] == 0.0


def test_power_system_rejects_bad_parameters_by_name(fmus):
    with Slave(fmus["PowerSystem"]) as ps, pytest.raises(FmuError, match="array_efficiency"):
        ps.initialize(0.0, parameters={"array_efficiency": 1.5})
    with Slave(fmus["PowerSystem"]) as ps, pytest.raises(FmuError, match="load_table"):
        ps.initialize(0.0, parameters={"load_mode": 3})


def test_power_system_reads_a_load_table(fmus, tmp_path):
    table = tmp_path / "loads.csv"
    table.write_text("time,P_load\n0,100\n10,300\n")
    with Slave(fmus["PowerSystem"]) as ps:
        ps.initialize(0.0, parameters={"load_mode": 3, "load_table": str(table)})
        ps.do_step(0.0, 5.0)
        assert ps.get_values(["P_load"])["P_load"] == pytest.approx(200.0)


@pytest.mark.parametrize("block, parameters, what", [
    ("PowerSystem", {"load_mode": 3}, "load_table"),
    ("Reference", {}, "power_table"),
])
def test_a_table_that_ends_before_the_run_is_refused(fmus, tmp_path, block, parameters, what):
    """A CSV table covering 0-5 s was held to the end of a 20 s run without a word; now the run is
    refused at its set-up, naming the parameter and both spans."""
    table = tmp_path / "short.csv"
    table.write_text("time,power\n0,100\n5,300\n")
    with Slave(fmus[block]) as slave, pytest.raises(FmuError, match=rf"'{what}': .*'{table}' covers 0 \.\. 5 s, the "
                                                                     r"run needs 0 \.\. 20 s"):
        slave.initialize(0.0, 20.0, parameters={**parameters, what: str(table)})


def test_battery_fmu_integrates_its_command_with_the_charge_efficiency(fmus):
    with Slave(fmus["Battery"]) as battery:
        battery.initialize(0.0, parameters={"capacity": 100.0, "SOC_init": 0.8})
        E0 = battery.get_values(["E"])["E"]
        assert E0 == pytest.approx(0.8 * 100.0 * WH)
        battery.set_values({"P_ref": 200.0})
        for k in range(10):
            battery.do_step(k * 1.0, 1.0)
        out = battery.get_values(["E", "P_taken", "SOC", "SOC_usable", "mass"])
        assert out["E"] == pytest.approx(E0 + 0.95 * 200.0 * 10.0, rel=1e-12)
        assert out["P_taken"] == 200.0 and out["mass"] == pytest.approx(100.0 / 150.0)
        assert out["SOC_usable"] == pytest.approx((out["SOC"] - 0.7) / 0.3)
        battery.set_values({"P_ref": float("nan")})
        with pytest.raises(FmuError, match="not finite"):
            battery.do_step(10.0, 1.0)


def test_reference_outputs_the_sun_and_the_shadow_in_regulation_mode(fmus):
    with Slave(fmus["Reference"]) as ref:
        ref.initialize(0.0)
        out = ref.get_values([f"s_N[{i}]" for i in (1, 2, 3)] + ["eclipse"])
    s_N = np.array([out[f"s_N[{i}]"] for i in (1, 2, 3)])
    assert np.linalg.norm(s_N) == pytest.approx(1.0, rel=1e-12) and out["eclipse"] in (0.0, 1.0)


def test_power_system_books_the_wheel_motors_electrical_power_with_the_command(fmus):
    """taken_from = electrical: P_elec, set with the command at t_k, is the power over [t_k, t_k+1]."""
    h = 0.1
    with Slave(fmus["PowerSystem"]) as ps:
        ps.initialize(0.0, parameters={"taken_from": 2})
        ps.set_values({**SUNLIT, "T_W": 5e7})
        expected_E = 0.0
        for k in range(20):
            out = ps.get_values(["P_ref", "P_storage", "E_bus"])
            assert out["E_bus"] == pytest.approx(expected_E, abs=1e-9)
            drawn = 0.9 * out["P_ref"] + 40.0  # a gain error and 40 W of drag
            ps.set_values({"P_elec": drawn, "P_W": 1e6})  # P_W is not what this mode books
            ps.do_step(k * h, h)
            expected_E += h * (out["P_storage"] - drawn)


def test_an_empty_table_is_one_clear_line(fmus, tmp_path, recwarn):
    """numpy's 'Empty input file' warning (its own source path first) came before the error."""
    table = tmp_path / "empty.csv"
    table.write_text("")
    empty = rf"'load_table': load table '{table}' is empty"
    with Slave(fmus["PowerSystem"]) as ps, pytest.raises(FmuError, match=empty):
        ps.initialize(0.0, parameters={"load_mode": 3, "load_table": str(table)})
    assert not [w for w in recwarn if "Empty input" in str(w.message)]


def test_a_negative_load_names_its_table_line(fmus, tmp_path):
    """It was blamed on load_level (or load_time[3] for a time error) although the table was the source."""
    table = tmp_path / "loads.csv"
    table.write_text("time,P_load\n0,100\n1,-200\n30,0\n")
    with Slave(fmus["PowerSystem"]) as ps, pytest.raises(FmuError, match=r"'load_table': load table .* line 3: "
                                                                           r"loads must not be negative; got -200 W"):
        ps.initialize(0.0, parameters={"load_mode": 3, "load_table": str(table)})
