"""Declared direct feedthrough (ModelStructure/Outputs dependencies) against actual behaviour.

For each input scalar we perturb it, read every output at the same instant and
note which outputs moved: every moved output must be declared dependent on that
input, and every declared dependency must be seen to move (for the Controller:
under at least one of the two laws).
"""

import numpy as np
import pytest
from fmpy import read_model_description

from vscmg.cosim.fmi import Slave


def declared(path) -> dict[str, set[str]]:
    md = read_model_description(str(path))
    return {u.variable.name: {d.name for d in (u.dependencies or [])} for u in md.outputs}


def observed(path, parameters, point) -> dict[str, set[str]]:
    with Slave(path) as slave:
        slave.initialize(0.0, parameters=parameters)
        outputs = slave.names("output")
        slave.set_values(point)
        base = slave.get_values(outputs)
        moved = {name: set() for name in outputs}
        for name, value in point.items():
            # quaternion elements: small enough to stay within the unit-norm tolerance (1e-6)
            delta = 1e-6 if "beta" in name else 1e-6 * (abs(value) + 1.0)
            slave.set_values({name: value + delta})
            now = slave.get_values(outputs)
            for out in outputs:
                if abs(now[out] - base[out]) > 1e-14 * max(abs(base[out]), 1.0):  # independent = bit-identical
                    moved[out].add(name)
            slave.set_values({name: value})
        assert slave.get_values(outputs) == base  # reading is free of side effects
    return moved


def _quaternion(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def controller_point(rng, n=4):
    point = {}
    for prefix, q in (("beta_r", _quaternion(rng)), ("beta_m", _quaternion(rng))):
        point.update({f"{prefix}[{i}]": q[i] for i in range(4)})
    for i in range(1, 4):
        point[f"omega_r[{i}]"] = rng.normal(scale=0.05)
        point[f"omega_r_dot[{i}]"] = rng.normal(scale=1e-3)
        point[f"omega_m[{i}]"] = rng.normal(scale=0.05)
    for j in range(1, n + 1):
        point[f"gamma_m[{j}]"] = rng.uniform(-3, 3)
        point[f"gamma_dot_m[{j}]"] = rng.normal(scale=0.2)
        point[f"Omega_m[{j}]"] = rng.uniform(4000, 6000)
    point["P_ref"] = 700.0
    return point


def test_controller_dependencies(fmus):
    rng = np.random.default_rng(7)
    point = controller_point(rng)
    decl = declared(fmus["Controller"])
    union = {name: set() for name in decl}
    for law in (1, 2):
        seen = observed(fmus["Controller"], {"law": law, "mu": 1e-3}, point)  # mu: W_s visibly sensitive
        for out, inputs in seen.items():
            assert inputs <= decl[out], f"law {law}: {out} moved with undeclared {inputs - decl[out]}"
            union[out] |= inputs
    for out, inputs in decl.items():
        if out == "robust_inverse":  # a flag: declared like the steering outputs, constant here
            assert inputs == decl["Omega_dot_c[1]"]
            continue
        if out == "inputs_valid":  # a flag on the quaternion norms
            assert inputs == {f"beta_{x}[{i}]" for x in "rm" for i in range(4)}
            continue
        assert inputs == union[out], f"{out}: declared but never seen {inputs - union[out]}"
    # spot checks of the structure
    assert "gamma_dot_m[1]" in decl["gamma_ddot_c[1]"] and "gamma_dot_m[1]" not in decl["Omega_dot_c[1]"]
    assert "P_ref" not in decl["tau_r[1]"] and "P_ref" in decl["Omega_dot_c[2]"]


@pytest.mark.parametrize("model, speed, dc", [("WheelMotors", "Omega", 3), ("GimbalMotors", "gamma_dot", 3)])
def test_motor_dependencies_are_per_unit(fmus, model, speed, dc):
    """The DC models use both the command and the speed; P_elec sums every unit.  The servo drive
    (docs/model.md §16) also reads the load torque (and the gimbals the desired rate): declared for every
    drive, as modelDescription dependencies cannot follow a parameter; the acceleration drive
    (observed here) uses only the command and the speed."""
    command = "Omega_dot_c" if model == "WheelMotors" else "gamma_ddot_c"
    servo_inputs = ["u_s_load"] if model == "WheelMotors" else ["u_g_load", "gamma_dot_d"]
    point = {f"{command}[{j}]": 0.01 * j for j in range(1, 5)}
    point.update({f"{speed}[{j}]": (1000.0 if model == "WheelMotors" else 0.05) * j for j in range(1, 5)})
    used = set(point)
    point.update({f"{name}[{j}]": 0.1 * j for name in servo_inputs for j in range(1, 5)})
    seen = observed(fmus[model], {"model": dc}, point)
    decl = declared(fmus[model])
    for out, inputs in decl.items():
        if out == "P_elec":
            assert inputs == set(point) and seen[out] == used
            continue
        j = out[out.index("[") + 1:-1]
        assert inputs == {f"{command}[{j}]", f"{speed}[{j}]", *(f"{name}[{j}]" for name in servo_inputs)}
        if out.startswith("current"):  # below the voltage limit the drive cancels the back-EMF
            assert seen[out] == {f"{command}[{j}]"}, out
        elif out.startswith(("torque_demand", "saturated", "torque_shortfall", "torque_limit")):
            assert seen[out] == set(), out  # servo outputs: 0 in the acceleration drive
        else:
            assert seen[out] == {f"{command}[{j}]", f"{speed}[{j}]"}, out


def test_sensor_dependencies_are_element_wise(fmus):
    rng = np.random.default_rng(8)
    q = _quaternion(rng)
    point = {f"beta[{i}]": q[i] for i in range(4)}
    point.update({f"omega[{i}]": rng.normal() for i in range(1, 4)})
    for name in ("gamma", "gamma_dot", "Omega"):
        point.update({f"{name}[{j}]": rng.normal() for j in range(1, 5)})
    seen = observed(fmus["Sensors"], {}, point)
    for out, inputs in declared(fmus["Sensors"]).items():
        if out.startswith("gyro_bias"):  # the true bias: the sensor's own state, no input
            assert inputs == set() and seen[out] == set()
            continue
        if out.startswith("beta_m"):  # a star-tracker error rotates the whole quaternion
            assert inputs == {f"beta[{i}]" for i in range(4)}
            assert seen[out] == {out.replace("_m[", "[")}  # the ideal model copies element by element
            continue
        assert inputs == {out.replace("_m[", "[")}
        assert seen[out] == inputs


def test_disturbance_depends_on_the_state_it_uses(fmus):
    rng = np.random.default_rng(10)
    q = _quaternion(rng)
    point = {f"beta[{i}]": q[i] for i in range(4)}
    point.update({f"r_N[{i}]": rng.normal() * 7e6 for i in (1, 2, 3)})
    point.update({f"I_T[{r},{c}]": (1000.0 * r if r == c else 10.0) for r in (1, 2, 3) for c in (1, 2, 3)})
    point.update({f"gamma[{j}]": rng.normal() for j in range(1, 5)})
    point.update({f"Omega[{j}]": 5000.0 + j for j in range(1, 5)})
    params = {"model": 5, "model_2": 6, **{f"U_d[{j}]": 1e-5 for j in range(1, 5)}}
    seen = observed(fmus["Disturbance"], params, point)
    for out, inputs in declared(fmus["Disturbance"]).items():
        i = int(out[-2])
        assert inputs == {name for name in point if not name.startswith(f"I_T[{i},")}, out
        assert seen[out] == inputs, out


@pytest.mark.parametrize("model", ["Plant", "Reference"])
def test_state_and_time_driven_fmus_have_no_feedthrough(fmus, model):
    decl = declared(fmus[model])
    assert decl and all(not inputs for inputs in decl.values())
    if model == "Plant":
        rng = np.random.default_rng(9)
        point = {f"gamma_ddot[{j}]": rng.normal() for j in range(1, 5)}
        point.update({f"Omega_dot[{j}]": rng.normal() for j in range(1, 5)})
        point.update({f"tau_d[{i}]": rng.normal() for i in range(1, 4)})
        seen = observed(fmus["Plant"], {"omega_init[2]": 0.02}, point)
        assert all(not inputs for inputs in seen.values())
