"""The higher-fidelity blocks in the whole system: limits over a run, the shipped parameter
sets end to end, seeds, and a native (C) FMU swapped in for the Python Disturbance."""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vscmg.cosim.service import run

ROOT = Path(__file__).resolve().parents[2]
UNITS = range(1, 5)


def test_gimbal_rate_limit_holds_at_every_instant(system_ssp):
    """Held accelerations are cut so that gamma_dot never passes the limit inside a step
    (the plant's gamma_dot is linear within a step, so the communication points bound it)."""
    limit = 0.05
    result = run(system_ssp, stop=120.0, set={"GimbalMotors.gamma_dot_max": limit})
    rates = np.abs(result.vector("Plant", "gamma_dot", UNITS))
    assert rates.max() <= limit * (1.0 + 1e-12)
    assert rates.max() > 0.99 * limit  # the limit is active in this run


def test_wheel_speed_limits_hold(system_ssp):
    high = 6700.0  # Table 5.1 starts unit 4 at 65000 rpm = 6807 rad/s: above the limit, it may only come down
    result = run(system_ssp, stop=30.0, set={"WheelMotors.Omega_min": 1000.0, "WheelMotors.Omega_max": high})
    speeds = result.vector("Plant", "Omega", UNITS)
    assert np.all(np.diff(speeds[:, 3]) <= 1e-9)  # unit 4 never accelerates above the limit
    assert speeds[:, :3].max() <= high * (1.0 + 1e-12)


def metric(result, name):
    return result.meta["metrics"][name]


def test_actuators_gain_converges(system_ssp):
    result = run(system_ssp, "actuators-gain", stop=600.0)
    assert metric(result, "attitude_error_final_deg") < 0.1
    ratio = result["WheelMotors.Omega_dot[1]"][1:] / result["Controller.Omega_dot_c[1]"][1:]
    np.testing.assert_allclose(ratio, 0.9, rtol=1e-12)


def test_actuators_dc_run_respects_the_drive_limits(system_ssp):
    result = run(system_ssp, "actuators-dc", stop=200.0)
    assert result.meta["completed"]
    for comp, i_max, v_max in (("WheelMotors", 30.0, 160.0), ("GimbalMotors", 3.0, 28.0)):
        assert np.abs(result.vector(comp, "current", UNITS)).max() <= i_max
        assert np.abs(result.vector(comp, "voltage", UNITS)).max() <= v_max
    # the wheels charge while P_ref > 0: electrical power drawn exceeds the mechanical power stored
    charging = result["Reference.P_ref"][1:] > 0
    assert np.all(result["WheelMotors.P_elec"][1:][charging] > result["Plant.P_W"][1:][charging])
    # the delivered wheel acceleration follows the command up to friction (1e-3 + 1e-7 Omega N m) / I_Ws
    delivered, commanded = result.vector("WheelMotors", "Omega_dot", UNITS), result.vector("Controller",
                                                                                           "Omega_dot_c", UNITS)
    friction = (1e-3 + 1e-7 * result.vector("Plant", "Omega", UNITS)) / 0.7
    assert np.abs(delivered - commanded)[10:].max() <= 1.05 * friction.max() + 1e-3


def test_realistic_sensors_same_seed_same_run(system_ssp):
    a = run(system_ssp, "sensors-realistic", stop=5.0)
    b = run(system_ssp, "sensors-realistic", stop=5.0)
    c = run(system_ssp, "sensors-realistic", stop=5.0, set={"Sensors.seed": 2})
    for name in ("Sensors.omega_m[1]", "Sensors.beta_m[0]", "Plant.beta[1]"):
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert not np.array_equal(a["Sensors.omega_m[1]"], c["Sensors.omega_m[1]"])
    beta_m = a.vector("Sensors", "beta_m", range(4))
    np.testing.assert_allclose(np.linalg.norm(beta_m, axis=1), 1.0, atol=1e-14)


@pytest.mark.slow
def test_sensors_realistic_run_stays_near_the_target(system_ssp):
    result = run(system_ssp, "sensors-realistic", stop=400.0)
    assert result.meta["completed"]
    assert metric(result, "attitude_error_final_deg") < 1.0
    gamma_m = result.vector("Sensors", "gamma_m", UNITS)
    q = 2.0 * np.pi / 65536.0
    np.testing.assert_allclose(gamma_m / q, np.round(gamma_m / q), atol=1e-6)  # 16-bit encoders


def test_gravity_gradient_plus_imbalance_adds_up(system_ssp):
    base = {"Disturbance.model": "gravity_gradient"}
    gg = run(system_ssp, stop=2.0, set=base)
    both = run(system_ssp, stop=2.0, set={**base, "Disturbance.model_2": "wheel_imbalance",
                                          **{f"Disturbance.U_d[{j}]": 1e-6 for j in UNITS}})
    assert np.abs(gg.vector("Disturbance", "tau_d", (1, 2, 3))).max() > 1e-4  # LEO, 15 000 kg m^2
    assert not np.array_equal(gg["Disturbance.tau_d[1]"], both["Disturbance.tau_d[1]"])


@pytest.fixture(scope="module")
def native_disturbance(tmp_path_factory) -> Path:
    if shutil.which("cc") is None:
        pytest.skip("no C compiler 'cc' to build the native FMU")
    out = tmp_path_factory.mktemp("native") / "Disturbance.fmu"
    subprocess.run([sys.executable, str(ROOT / "examples" / "native_disturbance" / "build.py"), "--out", str(out)],
                   check=True, capture_output=True, text=True)
    return out


@pytest.mark.slow
def test_native_fmu_swapped_in_matches_the_python_block(system_ssp, native_disturbance):
    # the native model 3 is gravity gradient + offset: the Python block's gravity_gradient + constant
    settings = {"Disturbance.model": "gravity_gradient", "Disturbance.offset[2]": 0.01}
    ours = run(system_ssp, stop=300.0, set={**settings, "Disturbance.model_2": "constant"})
    native = run(system_ssp, stop=300.0, set=settings, replace={"Disturbance": native_disturbance})
    assert native.meta["components"]["Disturbance"] == str(native_disturbance)
    np.testing.assert_allclose(native.vector("Disturbance", "tau_d", (1, 2, 3)),
                               ours.vector("Disturbance", "tau_d", (1, 2, 3)), rtol=1e-9, atol=1e-13)
    for signal, index in (("beta", range(4)), ("omega", (1, 2, 3)), ("gamma", UNITS)):
        np.testing.assert_allclose(native.vector("Plant", signal, index), ours.vector("Plant", signal, index),
                                   rtol=0, atol=1e-9, err_msg=signal)
    np.testing.assert_allclose(native.vector("Plant", "Omega", UNITS), ours.vector("Plant", "Omega", UNITS),
                               rtol=1e-10)


def test_native_fmu_that_lacks_a_connector_is_refused(system_ssp, fmus):
    from vscmg.cosim.master import Master
    from vscmg.errors import ConfigurationError

    with pytest.raises(ConfigurationError, match=r"--replace Disturbance=.*incompatible with component Disturbance: "
                                                 r"missing input"):
        Master(system_ssp, replace={"Disturbance": fmus["Reference"]})


def test_disturbance_table_through_the_fmu(system_ssp, tmp_path):
    table = tmp_path / "tau.csv"
    table.write_text("# torque history\ntime,tau_d[1],tau_d[2],tau_d[3]\n0,0.0,0.1,0\n10,0.2,0.1,-0.05\n")
    result = run(system_ssp, stop=3.0, set={"Disturbance.model": "table", "Disturbance.table": str(table)})
    t = result["time"]
    np.testing.assert_allclose(result["Disturbance.tau_d[1]"], 0.02 * t, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(result["Disturbance.tau_d[3]"], -0.005 * t, rtol=1e-12, atol=1e-15)
    from vscmg.errors import InitializationError

    covers = r"Disturbance.*'table'.*covers 0 \.\. 10 s, the run needs 0 \.\. 20 s"
    with pytest.raises(InitializationError, match=covers):
        run(system_ssp, stop=20.0, set={"Disturbance.model": "table", "Disturbance.table": str(table)})


def test_native_and_python_disturbance_give_each_model_one_code(system_ssp, native_disturbance):
    """A parameter set written for one Disturbance selects the same model in the other: every model
    the native FMU offers has the Python FMU's code for the same name (both modelDescriptions)."""
    from fmpy import read_model_description

    from vscmg.cosim.fmi import choices
    from vscmg.cosim.ssp import extract_member, read_system

    python_fmu = extract_member(system_ssp, read_system(system_ssp).components["Disturbance"].source,
                                native_disturbance.parent)

    def model_choices(fmu):
        variable = next(v for v in read_model_description(str(fmu)).modelVariables if v.name == "model")
        return choices(variable)

    native, python = model_choices(native_disturbance), model_choices(python_fmu)
    assert set(native) == {"none", "constant", "gravity_gradient"}
    assert {name: python[name] for name in native} == native
