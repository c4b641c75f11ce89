"""The slaves as ordinary modules: imported from the package (vscmg.components), made and stepped
in-process through the same entry points a host calls, and equal to what their FMU declares."""

import importlib
import math

import numpy as np
import pytest
from fmpy import read_model_description

from vscmg.components import slave_module
from vscmg.system.workbench import ALL_COMPONENTS


class InProcess:
    """A slave made in this interpreter, read and written by variable name."""

    def __init__(self, block: str, n: int = 4, **parameters):
        module = importlib.import_module(f"vscmg.components.{slave_module(block)}")
        self.slave = getattr(module, block)(instance_name=f"{block.lower()}_in_process", n=n)
        self.vr = {v.name: vr for vr, v in self.slave.vars.items()}
        self.slave.setup_experiment(0.0)
        self.slave.enter_initialization_mode()
        for name, value in parameters.items():
            self.set(name, value)
        self.slave.exit_initialization_mode()

    def names(self, prefix: str) -> list[str]:
        return [name for name in self.vr if name == prefix or name.startswith(prefix + "[")]

    def get(self, prefix: str) -> np.ndarray:
        return np.array(self.slave.get_real([self.vr[name] for name in self.names(prefix)]))

    def set(self, prefix: str, values) -> None:
        names = self.names(prefix)
        vrs = [self.vr[name] for name in names]
        values = list(np.broadcast_to(values, (len(names),)))
        if type(self.slave.vars[vrs[0]]).__name__ == "Integer":
            self.slave.set_integer(vrs, [int(v) for v in values])
        else:
            self.slave.set_real(vrs, values)

    def step(self, t: float, h: float) -> None:
        assert self.slave.do_step(t, h)


@pytest.mark.parametrize("model", ALL_COMPONENTS)
def test_every_slave_is_the_object_its_fmu_declares(fmus, model):
    """In-process and inside the FMU the same variables, with the same value references."""
    slave = InProcess(model).slave
    variables = read_model_description(str(fmus[model])).modelVariables
    declared = {v.name: (v.valueReference, v.causality) for v in variables}
    assert {v.name: (vr, v.causality.name) for vr, v in slave.vars.items()} == declared


def test_the_plant_conserves_momentum_in_process():
    """Torque-free and with the motors idle, H_N stays put (docs/model.md §4) and the quaternion a unit one."""
    plant = InProcess("Plant")
    plant.set("gamma_ddot", 0.01)  # the gimbals move: momentum is exchanged, not created
    h0 = plant.get("H_N")
    for k in range(20):
        plant.step(0.1 * k, 0.1)
    assert np.linalg.norm(plant.get("H_N") - h0) <= 1e-12 * np.linalg.norm(h0)
    assert np.linalg.norm(plant.get("beta")) == pytest.approx(1.0, abs=1e-12)
    assert plant.get("gamma_dot") == pytest.approx(np.full(4, 0.02), abs=1e-12)  # 2 s of 0.01 rad/s^2


def test_a_three_unit_slave_from_the_keyword():
    plant = InProcess("Plant", n=3)
    assert "gamma[3]" in plant.vr and "gamma[4]" not in plant.vr and len(plant.get("Omega")) == 3


def test_the_controller_at_its_reference_asks_for_nothing():
    """Measured attitude = reference, at rest, no power asked: no torque, no motion (docs/model.md §7)."""
    controller = InProcess("Controller")
    beta = np.array([0.5, 0.5, 0.5, 0.5])
    controller.set("beta_r", beta)
    controller.set("beta_m", beta)
    controller.set("omega_m", 0.0)
    controller.set("omega_r", 0.0)
    controller.set("P_ref", 0.0)
    assert controller.get("tau_r") == pytest.approx(np.zeros(3), abs=1e-12)
    assert controller.get("gamma_ddot_c") == pytest.approx(np.zeros(4), abs=1e-12)


def test_ideal_blocks_pass_their_inputs_on():
    sensors = InProcess("Sensors")
    sensors.set("omega", [1e-3, -2e-3, 3e-3])
    assert sensors.get("omega_m") == pytest.approx([1e-3, -2e-3, 3e-3], abs=0.0)
    motors = InProcess("WheelMotors")
    motors.set("Omega_dot_c", [1.0, 2.0, -3.0, 0.5])
    assert motors.get("Omega_dot") == pytest.approx([1.0, 2.0, -3.0, 0.5], abs=0.0)
    assert InProcess("Disturbance").get("tau_d") == pytest.approx(np.zeros(3), abs=0.0)


def test_a_bad_parameter_is_named_in_process():
    with pytest.raises(Exception, match="Plant: parameter 'tolerance'"):
        InProcess("Plant", tolerance=1.0)


def test_a_new_disturbance_model_brings_its_input_and_code_without_an_adapter_change():
    """The extension point (issue 18): one class in the core; the Disturbance slave declares its
    input, lists its code and derives tau_d's dependencies from what the model declares."""
    from vscmg.core.disturbances import DISTURBANCES, DisturbanceModel, ModelInput

    class Drag(DisturbanceModel):
        NAME, CODE = "test_drag", 99
        INPUTS = {"v_N": ModelInput("axes", "m/s", "Velocity, N component {i} [m/s] (test_drag)")}

        def torque(self, t, h, x):
            return 1e-3 * x.v_N

    DISTURBANCES.register(Drag)
    try:
        with pytest.raises(ValueError, match="share choice code 99"):
            DISTURBANCES.register(type("Other", (Drag,), {"NAME": "other"}))
        disturbance = InProcess("Disturbance", model=99)
        assert disturbance.names("v_N") == ["v_N[1]", "v_N[2]", "v_N[3]"]
        assert "99 = test_drag" in disturbance.slave.vars[disturbance.vr["model"]].description
        xml = disturbance.slave.to_xml()  # the modelDescription: tau_d now depends on v_N
        index = {sv.get("name"): str(k) for k, sv in enumerate(xml.find("ModelVariables"), start=1)}
        unknown = next(u for u in xml.find("ModelStructure/Outputs") if u.get("index") == index["tau_d[1]"])
        assert {index["v_N[1]"], index["v_N[3]"]} <= set(unknown.get("dependencies").split())
        disturbance.set("v_N", [100.0, -200.0, 300.0])
        assert disturbance.get("tau_d") == pytest.approx([0.1, -0.2, 0.3], rel=1e-15)
    finally:
        DISTURBANCES._models.pop("test_drag", None)


def test_a_new_sensor_model_brings_its_input_and_code_without_an_adapter_change():
    """As for the disturbances: one class in vscmg/core/sensors.py with an INPUTS entry; the Sensors
    slave declares the input, lists the model's code and hands the model the input's value."""
    from vscmg.core.registry import ModelInput
    from vscmg.core.sensors import SENSORS, IdealSensors

    class Thermal(IdealSensors):  # the gyro's scale factor set from outside (a thermal model's output)
        NAME, CODE = "test_thermal", 98
        INPUTS = {"k_gyro": ModelInput("axes", "1", "Gyro scale-factor error, B axis {i} (test_thermal)")}

        def measure_into(self, state, t, out):
            out[:] = state
            out[4:7] *= 1.0 + self.inputs["k_gyro"]

    SENSORS.register(Thermal)
    try:
        sensors = InProcess("Sensors", model=98)
        assert sensors.names("k_gyro") == ["k_gyro[1]", "k_gyro[2]", "k_gyro[3]"]
        assert "98 = test_thermal" in sensors.slave.vars[sensors.vr["model"]].description
        sensors.set("omega", [0.1, 0.2, 0.3])
        sensors.set("k_gyro", [0.0, 1e-3, -1e-3])
        assert sensors.get("omega_m") == pytest.approx([0.1, 0.2 * 1.001, 0.3 * 0.999], rel=1e-14)
    finally:
        SENSORS._models.pop("test_thermal", None)


def test_the_controller_power_loop_gives_the_steering_law_p_ref_plus_its_correction():
    """P_cmd = P_ref + x; x grows by h lambda (P_ref - P_meas) in the step; the commands' wheel power
    sum I_Ws Omega Omega_dot_c is P_cmd (the null motion's power row, docs/model.md §8); P_meas changes no
    output at the same point."""
    controller = InProcess("Controller", power_gain=50.0, power_correction_max=100.0)
    controller.set("P_ref", 1000.0)
    I_Ws, Omega = controller.get("I_Ws"), controller.get("Omega_m")
    assert controller.get("P_cmd")[0] == 1000.0
    before = controller.get("Omega_dot_c")
    controller.set("P_meas", 1040.0)
    assert np.array_equal(controller.get("Omega_dot_c"), before)
    controller.step(0.0, 1e-3)
    P_cmd = controller.get("P_cmd")[0]
    assert P_cmd == pytest.approx(1000.0 + math.expm1(-1e-3 * 50.0) * 40.0, rel=1e-12)
    assert float(I_Ws * Omega @ controller.get("Omega_dot_c")) == pytest.approx(P_cmd, rel=1e-9)


def test_a_bad_power_gain_is_named():
    with pytest.raises(Exception, match="Controller: parameter 'power_gain'"):
        InProcess("Controller", power_gain=-1.0)
