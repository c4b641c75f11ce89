"""The power-bus systems (docs/model.md §18): ipacs-orbit (flywheel storage) and ipacs-battery, run through
the first eclipse of the orbit (entry 2236.9 s, exit 4331.4 s), checked by their energy balances."""

import numpy as np
import pytest

from vscmg.core.power import SOLAR_CONSTANT
from vscmg.cosim.service import run
from vscmg.results.files import BUS_METRICS, summarize
from vscmg.results.metrics import RunMetrics
from vscmg.system.workbench import parameter_set

STOP = 4500.0
SUN = {f"Reference.sun_direction[{i}]": v for i, v in
       ((i, parameter_set("ipacs-orbit")[f"Reference.sun_direction[{i}]"]) for i in (1, 2, 3))}


@pytest.fixture(scope="module")
def bus_runs(system_ssp):
    """ipacs-orbit, the same with 0.9-gain wheel motors, ipacs-battery and tracking-controller1
    under the same sun, to 4500 s (recorded every second, metrics at every step)."""
    gain = {"WheelMotors.model": "2", "WheelMotors.gain": "0.9"}
    return {
        "flywheels": run(system_ssp, parameters="ipacs-orbit", stop=STOP),
        "gain": run(system_ssp, parameters="ipacs-orbit", stop=STOP, set=gain),
        "battery": run(system_ssp, parameters="ipacs-battery", stop=STOP),
        "tracking": run(system_ssp, parameters="tracking-controller1", stop=STOP, output_interval=1.0,
                        set={k: repr(v) for k, v in SUN.items()}),
    }


@pytest.mark.slow
def test_power_bus_runs_in_its_own_system_structure(bus_runs):
    meta = bus_runs["flywheels"].meta
    assert meta["structure"] == "power.ssd" and meta["power_command"] == "PowerSystem.P_ref"
    assert bus_runs["battery"].meta["structure"] == "battery.ssd"
    assert bus_runs["battery"].meta["power_command"] is None  # the Controller's P_ref is unconnected: 0
    assert bus_runs["tracking"].meta["power_command"] == "Reference.P_ref"
    assert meta["output_interval"] == pytest.approx(1.0)  # the variant's recording interval


def test_flywheel_energy_bookkeeping_closes(bus_runs):
    s = summarize(bus_runs["flywheels"])
    # what the wheels stored against what the bus offered them: within 0.1 % (docs/model.md §18 target)
    assert s["storage_energy_error_rel"] < 1e-3
    assert abs(s["storage_energy_error_J"]) < 1e-3 * abs(s["bus_energy_to_storage_J"])
    assert s["bus_energy_error_max_J"] < 1.0  # ideal motors: the wheels take what they are told
    assert set(BUS_METRICS) - {"battery_mass_kg"} <= set(s)
    assert s["flywheel_rotor_mass_kg"] == pytest.approx(4 * 31.0)
    assert s["energy_shed_J"] == 0.0 and s["energy_unserved_J"] == 0.0


def test_the_bus_absorbs_a_0_9_wheel_motor_gain(bus_runs):
    s = summarize(bus_runs["gain"])
    # the wheels take 90 % of each command; the regulator asks for more until the bus balances
    assert s["storage_energy_error_rel"] < 1e-3
    assert abs(s["bus_energy_error_final_J"]) < 10.0
    # bounded: 10 % of the bus throughput (1.3e6 J here) would have gone missing with P_ref = surplus
    assert s["bus_energy_error_max_J"] < 1e-2 * 0.1 * s["bus_energy_throughput_J"]
    # against its own (corrected) P_ref the wheels fall ~10 % short of the net energy
    assert abs(s["energy_error_J"]) > 0.05 * abs(s["bus_energy_to_storage_J"])


def test_array_eclipse_and_soc_stay_physical(bus_runs, system_ssp):
    data = bus_runs["flywheels"].data
    dark = data["PowerSystem.eclipse"] > 0.5
    np.testing.assert_array_equal(dark, data["Reference.eclipse"] > 0.5)  # the same shadow in both blocks
    assert np.all(data["PowerSystem.P_array"][dark] == 0.0)
    assert np.max(data["PowerSystem.P_array"]) <= 0.28 * 4.4 * SOLAR_CONSTANT * (1 + 1e-12)
    assert np.all((data["PowerSystem.SOC"] > 0.0) & (data["PowerSystem.SOC"] < 1.0))
    s = summarize(bus_runs["flywheels"])
    assert s["eclipse_entries_s"] == pytest.approx([2236.9]) and s["eclipse_exits_s"] == pytest.approx([4331.4])
    assert len(s["depth_of_discharge_per_eclipse"]) == 1 and 0.0 < s["depth_of_discharge_per_eclipse"][0] < 0.1


def test_battery_system_keeps_soc_within_limits_and_sheds_when_full(bus_runs):
    data = bus_runs["battery"].data
    soc = data["Battery.SOC"]
    assert np.all((soc >= 0.7 - 1e-12) & (soc <= 1.0 + 1e-12))
    s = summarize(bus_runs["battery"])
    assert s["energy_shed_J"] > 0.0 and any("full or empty" in w for w in s["warnings"])
    assert s["battery_mass_kg"] == pytest.approx(1500.0 / 150.0)
    assert 0.2 < s["depth_of_discharge_per_eclipse"][0] < 0.3  # of the capacity, inside the 30 % window
    # the cluster does attitude control only: the wheels keep their energy (to 0.1 % of what the
    # flywheel system stored meanwhile)
    flywheels = summarize(bus_runs["flywheels"])
    T_W = data["Plant.T_W"]
    assert abs(T_W[-1] - T_W[0]) < 1e-3 * abs(flywheels["energy_stored_J"])


def test_the_power_loop_leaves_the_pointing_as_good_as_the_profile(bus_runs):
    tracking = summarize(bus_runs["tracking"])["attitude_error_final_deg"]
    for name in ("flywheels", "battery"):  # (the 0.9 gain also weakens the wheels' share of the torque)
        assert summarize(bus_runs[name])["attitude_error_final_deg"] < 2.0 * tracking, name


def test_bus_metrics_from_the_recorded_rows_match_the_running_ones(bus_runs):
    """Every step's flows are summed in the run; the 1 s rows give the same figures to 1 %."""
    result = bus_runs["flywheels"]
    running = result.meta["metrics"]
    columns = list(result.data.dtype.names)
    metrics = RunMetrics(columns, 1.0, None, result.roles)
    assert result.roles.power_command == "PowerSystem.P_ref"
    metrics.update_rows(np.column_stack([result.data[c] for c in columns]))
    recorded, _ = metrics.summary()
    assert recorded["bus_energy_to_storage_J"] == pytest.approx(running["bus_energy_to_storage_J"], rel=1e-2)
    assert recorded["eclipse_entries_s"] == pytest.approx(running["eclipse_entries_s"], abs=1.0)


def test_full_flywheels_shed_the_array_power_and_say_so(system_ssp):
    """A speed range whose top is 200 kJ above the start: the wheels fill within ~200 s of the
    1000 W surplus, then the bus sheds the surplus and the wheels stop charging."""
    from vscmg.core.power import flywheel_energy

    T_W0 = flywheel_energy(np.full(4, 0.7), np.array([50000.0, 60000.0, 55000.0, 65000.0]) * np.pi / 30.0)
    top = float(np.sqrt(2.0 * (T_W0 + 2e5) / (4 * 0.7)))  # the speed at which all four wheels hold T_W0 + 200 kJ
    result = run(system_ssp, parameters="ipacs-orbit", stop=600.0, set={"PowerSystem.Omega_max": repr(top)})
    s = summarize(result)
    assert s["soc_max"] == pytest.approx(1.0, abs=1e-3)
    assert s["energy_shed_J"] > 0.5 * 1000.0 * 300.0 and s["storage_limited_s"] > 300.0
    assert any("full or empty" in w for w in s["warnings"])
    T_W = result.data["Plant.T_W"]
    assert T_W[-1] - T_W0 == pytest.approx(2e5, rel=1e-2)  # charged to the top, no further
