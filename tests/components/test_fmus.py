"""The FMUs as other tools see them: validation, model description, stand-alone runs."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from vscmg.cosim.fmi import FmuError, Slave

SPEC_NAMES = {  # docs/model.md §15 (n = 4)
    "Reference": (["beta_r[0]", "beta_r[3]", "omega_r[1]", "omega_r_dot[3]", "P_ref", "r_N[1]", "s_N[3]", "eclipse"],
                  []),
    "Controller": (["gamma_ddot_c[4]", "Omega_dot_c[1]", "tau_r[3]", "delta", "W_s"],
                   ["beta_r[0]", "omega_r[1]", "omega_r_dot[3]", "P_ref", "beta_m[3]", "omega_m[2]", "gamma_m[4]",
                    "gamma_dot_m[1]", "Omega_m[2]"]),
    "WheelMotors": (["Omega_dot[1]", "u_s_motor[4]"], ["Omega_dot_c[1]", "Omega[4]"]),
    "GimbalMotors": (["gamma_ddot[2]", "u_g_motor[3]"], ["gamma_ddot_c[1]", "gamma_dot[4]"]),
    "Plant": (["beta[0]", "omega[3]", "gamma[4]", "gamma_dot[1]", "Omega[2]", "omega_dot[1]", "H_B[2]", "H_N[3]",
               "H_norm", "T_W", "P_W", "u_s[1]", "u_g[4]"], ["gamma_ddot[1]", "Omega_dot[4]", "tau_d[3]"]),
    "Sensors": (["beta_m[0]", "omega_m[1]", "gamma_m[4]", "gamma_dot_m[2]", "Omega_m[3]", "gyro_bias[1]"],
                ["beta[0]", "omega[3]", "gamma[1]", "gamma_dot[4]", "Omega[2]"]),
    "Disturbance": (["tau_d[1]", "tau_d[2]", "tau_d[3]"], []),
    "PowerSystem": (["P_ref", "P_array", "P_load", "P_storage", "SOC", "E_bus", "eclipse"],
                    ["beta[0]", "r_N[1]", "s_N[3]", "T_W", "P_W", "P_elec"]),
    "Battery": (["P_taken", "E", "SOC", "SOC_usable", "mass"], ["P_ref"]),
    "Estimator": (["beta_e[0]", "omega_e[3]", "bias_e[1]", "sigma_theta[2]", "sigma_bias[3]"],
                  ["beta_m[0]", "omega_m[3]"]),
}


@pytest.mark.slow
@pytest.mark.parametrize("model", list(SPEC_NAMES))
def test_fmu_validates_and_declares_the_public_interface(fmus, model):
    path = str(fmus[model])
    assert validate_fmu(path) == []
    md = read_model_description(path)
    assert md.modelName == model and md.coSimulation.modelIdentifier == model
    by_name = {v.name: v for v in md.modelVariables}
    outputs, inputs = SPEC_NAMES[model]
    for name in outputs:
        assert by_name[name].causality == "output", name
    for name in inputs:
        assert by_name[name].causality == "input", name
    for v in md.modelVariables:
        assert v.description, f"{model}.{v.name} has no description"
        if v.type == "Real":
            assert v.unit is not None, f"{model}.{v.name} has no unit"
            assert v.unit in {u.name for u in md.unitDefinitions}
    # every output is an initial unknown, in index order
    assert [u.variable.name for u in md.initialUnknowns] == [u.variable.name for u in md.outputs]
    assert [v.name for v in md.modelVariables if v.causality == "output"] == [u.variable.name for u in md.outputs]


def test_spec_parameter_names(fmus):
    plant = {v.name for v in read_model_description(str(fmus["Plant"])).modelVariables}
    for name in ["I_sc[1,1]", "I_sc[3,3]", "I_Ws[1]", "I_Wt[2]", "I_Wg[3]", "I_Gs[4]", "I_Gt[1]", "I_Gg[2]",
                 "g_g[1,1]", "g_g[4,3]", "g_s0[2,2]", "beta_init[0]", "omega_init[3]", "gamma_init[4]",
                 "gamma_dot_init[1]", "Omega_init[2]"]:
        assert name in plant
    controller = {v.name for v in read_model_description(str(fmus["Controller"])).modelVariables}
    for name in ["K[1,1]", "K[3,3]", "k", "W_s0", "W_g0", "mu", "lambda", "law", "I_sc[2,2]", "g_s0[4,1]"]:
        assert name in controller


def test_omega_display_unit_is_rpm(fmus):
    md = read_model_description(str(fmus["Plant"]))
    unit = {u.name: u for u in md.unitDefinitions}["rad/s"]
    rpm = {d.name: d for d in unit.displayUnits}["rpm"]
    assert rpm.factor == pytest.approx(60 / (2 * np.pi))


@pytest.mark.parametrize("model", list(SPEC_NAMES))
def test_each_fmu_runs_alone_under_simulate_fmu(fmus, model):
    result = simulate_fmu(str(fmus[model]), stop_time=2.0, output_interval=0.5)
    assert len(result) == 5
    for name in result.dtype.names:
        assert np.all(np.isfinite(result[name])), name


def test_plant_outputs_are_valid_right_after_initialisation(fmus):
    with Slave(fmus["Plant"]) as plant:
        plant.initialize(0.0)
        v = plant.get_values(["beta[0]", "beta[1]", "H_norm", "Omega[1]", "T_W", "gamma[1]"])
    assert v["beta[0]"] == 0.5 and v["beta[1]"] == 0.5
    assert v["H_norm"] == pytest.approx(7646.6, abs=0.1)
    assert v["Omega[1]"] == pytest.approx(50000 * 2 * np.pi / 60)
    assert v["gamma[1]"] == pytest.approx(np.pi / 4)
    assert v["T_W"] > 4e7


def test_two_fmus_and_two_instances_in_one_process(fmus):
    """pythonfmu slaves share one interpreter: instances must not share state."""
    with Slave(fmus["Plant"], "plant_a") as a, Slave(fmus["Plant"], "plant_b") as b, \
            Slave(fmus["Controller"]) as c:
        a.initialize(0.0)
        b.initialize(0.0, parameters={"omega_init[1]": 0.01, "Omega_init[1]": 1000.0})
        c.initialize(0.0)
        a.set_values({"Omega_dot[1]": 5.0})
        for k in range(10):
            a.do_step(k * 0.1, 0.1)
            b.do_step(k * 0.1, 0.1)
        va = a.get_values(["Omega[1]", "omega[1]"])
        vb = b.get_values(["Omega[1]", "omega[1]"])
        assert va["Omega[1]"] == pytest.approx(50000 * 2 * np.pi / 60 + 5.0, rel=1e-12)
        assert vb["Omega[1]"] == pytest.approx(1000.0)
        assert va["omega[1]"] != vb["omega[1]"]
        assert np.isfinite(c.get_values(["delta"])["delta"])


def test_fmus_need_neither_the_repository_nor_the_package(fmus, tmp_path):
    """Run from another folder with every 'vscmg' import blocked: the FMUs use their own bundle."""
    script = textwrap.dedent(f"""
        import sys, importlib.abc
        sys.path = [p for p in sys.path if p not in ('', {str(fmus['Plant'].parents[0])!r})]
        class Block(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path, target=None):
                if name == 'vscmg' or name.startswith('vscmg.') or name == 'build_fmus':
                    raise ImportError('blocked: ' + name)
        sys.meta_path.insert(0, Block())
        from fmpy import simulate_fmu
        r = simulate_fmu({str(fmus['Plant'])!r}, stop_time=1.0, output_interval=0.5)
        r2 = simulate_fmu({str(fmus['Controller'])!r}, stop_time=1.0, output_interval=0.5)
        print('OK', r['H_norm'][-1], r2['delta'][-1])
    """)
    done = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("OK 7646.5")


def test_three_unit_build(fmus3):
    names = {v.name for v in read_model_description(str(fmus3["Plant"])).modelVariables}
    assert "gamma[3]" in names and "gamma[4]" not in names and "g_g[3,3]" in names
    with Slave(fmus3["Plant"]) as plant, Slave(fmus3["Controller"]) as ctrl:
        plant.initialize(0.0)
        ctrl.initialize(0.0)
        state = plant.get_values(["g_g[1,1]", "g_s0[1,2]", "gamma[1]"])
        assert state == {"g_g[1,1]": 1.0, "g_s0[1,2]": 1.0, "gamma[1]": 0.0}  # three-axis variant
        assert np.isfinite(ctrl.get_values(["delta"])["delta"])


@pytest.mark.parametrize(
    "model, parameters, words",
    [
        ("Plant", {"beta_init[0]": 0.9}, ["Plant", "beta_init", "unit quaternion"]),
        ("Plant", {"I_sc[2,2]": -5.0}, ["Plant", "I_sc", "positive definite"]),
        ("Plant", {"I_sc[1,2]": 100.0}, ["Plant", "I_sc", "symmetric"]),
        ("Plant", {"g_g[2,1]": 0.0}, ["Plant", "g_g[2,1..3]", "unit vector"]),
        ("Plant", {"g_s0[1,1]": 0.6, "g_s0[1,2]": 0.8}, ["Plant", "g_s0[1,1..3]", "perpendicular"]),
        ("Plant", {"I_Ws[3]": 0.0}, ["Plant", "I_Ws[3]", "positive"]),
        ("Controller", {"K[2,2]": -1.0}, ["Controller", "'K'", "positive definite"]),
        ("Controller", {"k": 0.0}, ["Controller", "'k'", "positive"]),
        ("Controller", {"law": 3}, ["Controller", "law", "1 (controller I) or 2"]),
        ("Controller", {"lambda": -1.0}, ["Controller", "lambda", "positive"]),
        ("WheelMotors", {"model": 4}, ["WheelMotors", "model", "1 = ideal, 2 = gain, 3 = dc_motor; got 4"]),
        ("WheelMotors", {"Omega_min": 10.0, "Omega_max": 5.0}, ["WheelMotors", "Omega_max", "exceed"]),
        ("GimbalMotors", {"gamma_dot_max": -1.0}, ["GimbalMotors", "gamma_dot_max", "negative"]),
        ("Sensors", {"model": 0}, ["Sensors", "model", "1 = ideal, 2 = realistic; got 0"]),
        ("Disturbance", {"model": 9}, ["Disturbance", "model",
                                                "4 = table, 5 = gravity_gradient, 6 = wheel_imbalance; got 9"]),
        ("Reference", {"mode": 4}, ["Reference", "mode", "1 = regulation, 2 = orbit, 3 = table; got 4"]),
        ("Reference", {"power_time[3]": 100.0}, ["Reference", "power_time[3]", "increase"]),
        ("Reference", {"power_table": "no_such.csv"}, ["Reference", "power_table", "not found"]),
    ],
)
def test_bad_parameters_name_the_fmu_the_variable_and_the_rule(fmus, model, parameters, words):
    with Slave(fmus[model]) as slave:
        with pytest.raises(FmuError) as info:
            slave.initialize(0.0, parameters=parameters)
            slave.get_values(slave.names("output"))  # feedthrough FMUs validate on first use at the latest
    text = str(info.value)
    for word in words:
        assert word in text, text
    assert "fmi2ExitInitializationMode" in text


def test_non_finite_plant_input_stops_with_time_and_name(fmus):
    with Slave(fmus["Plant"]) as plant:
        plant.initialize(0.0)
        plant.do_step(0.0, 0.1)
        plant.set_values({"Omega_dot[2]": float("nan")})
        with pytest.raises(FmuError, match=r"Plant: fmi2DoStep failed at t = 0.1 s.*Omega_dot\[2\].*not finite"):
            plant.do_step(0.1, 0.1)


def test_reference_power_profile_from_csv(fmus, tmp_path):
    table = tmp_path / "profile.csv"
    table.write_text("time,power\n0,-100\n10,100\n")
    with Slave(fmus["Reference"]) as ref:
        ref.initialize(0.0, parameters={"power_table": str(table)})
        assert ref.get_values(["P_ref"])["P_ref"] == -100.0
        for k in range(50):
            ref.do_step(k * 0.1, 0.1)
        assert ref.get_values(["P_ref"])["P_ref"] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("cache", ["1", "0"])
def test_the_slaves_path_stays_as_short_as_the_fmus_alive(fmus, monkeypatch, cache):
    """Each FMU puts its own slave folder first on the shared bundle's path and drops those of
    deleted extractions: a campaign instantiating FMUs ten thousand times keeps a short path (it
    grew by one entry per instantiation).  Unpacked once into the cache, an FMU's folder is the
    same at every instantiation; unpacked afresh, each is gone after its instance."""
    import os

    monkeypatch.setenv("VSCMG_FMU_CACHE", cache)
    with Slave(fmus["Sensors"]) as sensors:
        sensors.initialize(0.0)
    path = sys.modules["vscmg_fmu.components"].__path__
    before = len(path)
    for _ in range(20):
        with Slave(fmus["Sensors"]) as sensors:
            sensors.initialize(0.0)
    with Slave(fmus["Plant"]) as plant:
        plant.initialize(0.0)
        assert len(path) <= before + 1 and len(set(path)) == len(path), path
        assert all(os.path.isdir(p) for p in path), path
