"""The VSCMG Workbench block diagram (thesis Fig. 4.2) and its scenario parameter sets.

Blocks are FMUs (docs/model.md §15 names); each connection joins an output and an input
of the same name (every element of a vector signal) unless an arrow renames it:

    Reference --beta_r, omega_r, omega_r_dot, P_ref--> Controller
    Sensors   --beta_m, omega_m, gamma_m, gamma_dot_m, Omega_m--> Controller
    Controller --Omega_dot_c--> WheelMotors --Omega_dot--> Plant
    Controller --gamma_ddot_c--> GimbalMotors --gamma_ddot--> Plant
    Disturbance --tau_d--> Plant
    Plant --beta, omega, gamma, gamma_dot, Omega--> Sensors
    Plant --Omega--> WheelMotors,  Plant --gamma_dot--> GimbalMotors  (speeds for the motor models)
    Plant --beta, I_T, gamma, Omega--> Disturbance,  Reference --r_N--> Disturbance
          (state-dependent disturbances: gravity gradient, wheel imbalance)
    WheelMotors --P_elec->P_meas--> Controller  (its electrical power loop; used when
          Controller.power_gain > 0, read in the step only: no algebraic loop)

System variants (further SSDs in the same archive, each for its own parameter sets):

* ``power`` (``ipacs-orbit``): the PowerSystem (solar array, loads, bus regulator) commands
  the wheels' power instead of the Reference's profile:
  Reference --r_N, s_N--> PowerSystem <--beta, T_W, P_W-- Plant,  WheelMotors --P_elec--> PowerSystem,
  PowerSystem --P_ref--> Controller;
* ``battery`` (``ipacs-battery``): the same bus with a Battery as its storage and the cluster
  doing attitude control only (Controller.P_ref unconnected, so 0):
  PowerSystem --P_ref--> Battery --P_taken->P_W, SOC_usable->SOC_storage--> PowerSystem.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vscmg.core.reference import ATTITUDE_MODES
from vscmg.core.scenarios import (
    COMMUNICATION_STEP,
    REGULATION_STOP_TIME,
    SERVO_STEP,
    Table51,
    table_5_1_initial_state,
)
from vscmg.core.spacecraft import default_geometry, table_5_1_spacecraft
from vscmg.system.hardware import (
    HARDWARE_GIMBAL_MOTOR,
    HARDWARE_POWER_GAIN,
    HARDWARE_RATES,
    REALISTIC_SENSORS,
    SENSING_STEP,
    SPACE_GRADE_GYRO,
    TORQUE_RATES,
    TORQUE_SERVOS,
)

COMPONENTS = ("Reference", "Controller", "WheelMotors", "GimbalMotors", "Plant", "Sensors", "Disturbance")
"""The blocks of the default system (SystemStructure.ssd)."""
POWER_COMPONENTS = ("PowerSystem", "Battery")
"""The power-bus blocks of the system variants."""
ESTIMATOR = "Estimator"
"""The attitude estimator of the ``estimator`` variant."""
TORQUE_PLANT = "TorquePlant"
"""The torque-input plant of the ``torque`` variant (docs/model.md §16)."""
ALL_COMPONENTS = COMPONENTS + POWER_COMPONENTS + (ESTIMATOR, TORQUE_PLANT)
"""Every FMU the workbench builds (FMU `WheelMotors` is the slave `components/wheel_motors.py`)."""

# (source component, destination component, signal base names)
CONNECTIONS: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("Reference", "Controller", ("beta_r", "omega_r", "omega_r_dot", "P_ref")),
    ("Sensors", "Controller", ("beta_m", "omega_m", "gamma_m", "gamma_dot_m", "Omega_m")),
    ("Controller", "WheelMotors", ("Omega_dot_c",)),
    ("Controller", "GimbalMotors", ("gamma_ddot_c",)),
    ("WheelMotors", "Plant", ("Omega_dot",)),
    ("GimbalMotors", "Plant", ("gamma_ddot",)),
    ("Disturbance", "Plant", ("tau_d",)),
    ("Plant", "Sensors", ("beta", "omega", "gamma", "gamma_dot", "Omega")),
    ("Plant", "WheelMotors", ("Omega",)),
    ("Plant", "GimbalMotors", ("gamma_dot",)),
    ("Plant", "Disturbance", ("beta", "I_T", "gamma", "Omega")),
    ("Reference", "Disturbance", ("r_N",)),
    ("WheelMotors", "Controller", (("P_elec", "P_meas"),)),
)

_ATTITUDE_REFERENCE = ("Reference", "Controller", ("beta_r", "omega_r", "omega_r_dot"))
_WITHOUT_P_REF = tuple(c for c in CONNECTIONS if c[:2] != ("Reference", "Controller"))
POWER_CONNECTIONS = (
    _ATTITUDE_REFERENCE, *_WITHOUT_P_REF,
    ("PowerSystem", "Controller", ("P_ref",)),
    ("Reference", "PowerSystem", ("r_N", "s_N")),
    ("Plant", "PowerSystem", ("beta", "T_W", "P_W")),
    ("WheelMotors", "PowerSystem", ("P_elec",)),
)
"""The ``power`` variant: the bus regulator's P_ref drives the wheels."""
BATTERY_CONNECTIONS = (
    _ATTITUDE_REFERENCE, *_WITHOUT_P_REF,
    ("Reference", "PowerSystem", ("r_N", "s_N")),
    ("Plant", "PowerSystem", ("beta",)),
    ("PowerSystem", "Battery", ("P_ref",)),
    ("Battery", "PowerSystem", (("P_taken", "P_W"), ("SOC_usable", "SOC_storage"))),
)
"""The ``battery`` variant: the bus regulator's P_ref drives a Battery; the Controller gets none."""
ESTIMATOR_CONNECTIONS = (
    *(c for c in CONNECTIONS if c[:2] != ("Sensors", "Controller")),
    ("Sensors", "Controller", ("gamma_m", "gamma_dot_m", "Omega_m")),
    ("Sensors", "Estimator", ("beta_m", "omega_m")),
    ("Estimator", "Controller", (("beta_e", "beta_m"), ("omega_e", "omega_m"))),
)
"""The ``estimator`` variant: the Estimator between the Sensors and the Controller (docs/model.md §17)."""


def _torque_input(connections):
    """``connections`` with the TorquePlant for the Plant: the motors give it torques and get its
    load torques, the gimbal servo the steering law's desired rate (docs/model.md §16)."""
    motors = {("WheelMotors", "Plant"): (("u_s_motor", "u_s"),), ("GimbalMotors", "Plant"): (("u_g_motor", "u_g"),)}
    out = []
    for source, destination, signals in connections:
        signals = motors.get((source, destination), signals)
        out.append((TORQUE_PLANT if source == "Plant" else source,
                    TORQUE_PLANT if destination == "Plant" else destination, signals))
    return (*out, (TORQUE_PLANT, "WheelMotors", ("u_s_load",)), (TORQUE_PLANT, "GimbalMotors", ("u_g_load",)),
            ("Controller", "GimbalMotors", ("gamma_dot_d",)))


SERVO_INPUTS = {"WheelMotors": ("u_s_load",), "GimbalMotors": ("u_g_load", "gamma_dot_d")}
"""Motor inputs only the servo drive reads (docs/model.md §16): unconnected (0) in the acceleration-input systems."""
TORQUE_CONNECTIONS = _torque_input(CONNECTIONS)
"""The ``torque`` variant: the TorquePlant driven by the motors' torques (servo drives)."""
HARDWARE_CONNECTIONS = _torque_input(ESTIMATOR_CONNECTIONS)
"""The ``hardware`` variant: the torque-input system with the Estimator (docs/model.md §16-17)."""
TORQUE_STEP = SERVO_STEP
"""Communication step [s] of the torque-input system.  The spinning wheels (I_Ws Omega ~ 4000 N m s)
and the light gimbals (J_g = 0.3 kg m^2) couple the gimbals to the body in nutation modes of
35, 90 and 126 rad/s (Table 5.1 state), and the gyroscopic load changes by up to ~70 N m/s: a
torque held over 0.1 s can be neither right nor corrected (docs/model.md §16; docs/model.md §16), so
the drives' servo loops run at 1 kHz, as real gimbal drives do."""
TORQUE_VARIANTS = ("torque", "hardware")
"""The torque-input system variants (their own step, TORQUE_STEP)."""
HARDWARE_STOP_TIME = 600.0
"""Length [s] of ``hardware-realistic``: the regulation slew and its settling (issue 19's 600 s)."""
TORQUE_STOP_TIME = 60.0
"""Length [s] of ``tracking-torque``: the first minute of the tracking manoeuvre, whose gimbal
loads peak (~110 N m) at t = 29 s."""
TORQUE_OUTPUT_INTERVAL = 0.1
"""Recording interval [s] of the torque-input runs (the metrics still see every step)."""
IPACS_ORBITS = 3
IPACS_STOP_TIME = 17781.0
"""Three orbits of Iridium 25578 [s] (3 x 5926.8 s), on the 0.1 s grid."""
IPACS_OUTPUT_INTERVAL = 1.0
"""Recording interval of the power-bus runs [s] (the metrics still see every step)."""

DEFAULT_STOP_TIME = REGULATION_STOP_TIME
DEFAULT_STEP = COMMUNICATION_STEP
DEFAULT_PARAMETER_SET = "regulation-controller1"


SYSTEM = "spacecraft"
"""Prefix of the system's own parameters: ``spacecraft.I_Ws[1]`` is the wheel inertia of unit 1
wherever the spacecraft is modelled (SSP annotation; vscmg.cosim.configuration expands it)."""
SPACECRAFT_MODELS = ("Plant", "TorquePlant", "Controller")
"""The blocks that model the whole spacecraft (declare_spacecraft's parameters)."""
SPACECRAFT_USES = {"g_g": ("Disturbance",), "g_s0": ("Disturbance",), "I_Ws": ("WheelMotors", "PowerSystem")}
"""Further blocks that take one spacecraft parameter under the same name."""


def system_parameters(n: int = 4) -> dict[str, tuple[str, ...]]:
    """``spacecraft.<parameter>`` -> every ``Component.<parameter>`` it sets (set the spacecraft once;
    naming a component's own parameter still overrides it, for model-mismatch studies)."""
    out = {}
    for element in spacecraft_parameters(n):
        name = element.split("[")[0]
        blocks = SPACECRAFT_MODELS + SPACECRAFT_USES.get(name, ())
        out[f"{SYSTEM}.{element}"] = tuple(f"{block}.{element}" for block in blocks)
    return out


def derived_parameters(n: int = 4) -> dict[str, tuple[str, ...]]:
    """``Component.<parameter>`` -> the system parameters whose sum it is: the gimbal motors' axis
    inertia J_g = I_Wg + I_Gg (wheel and gimbal structure about the gimbal axis, docs/model.md §9)."""
    return {f"GimbalMotors.J_g[{j}]": (f"{SYSTEM}.I_Wg[{j}]", f"{SYSTEM}.I_Gg[{j}]") for j in range(1, n + 1)}


def _vector(prefix: str, values, first: int = 1) -> dict[str, float]:
    return {f"{prefix}[{i + first}]": float(v) for i, v in enumerate(np.ravel(values))}


def _matrix(prefix: str, values) -> dict[str, float]:
    m = np.asarray(values)
    return {f"{prefix}[{r + 1},{c + 1}]": float(m[r, c]) for r in range(m.shape[0]) for c in range(m.shape[1])}


def spacecraft_parameters(n: int = 4) -> dict[str, float]:
    """The spacecraft's parameters (declare_spacecraft's names, element by element) with their
    Table 5.1 values: what every block that models the spacecraft is given."""
    g_g, g_s0 = default_geometry(n)
    sc = table_5_1_spacecraft(g_g, g_s0)
    values = {**_matrix("I_sc", sc.I_sc), **_matrix("g_g", g_g), **_matrix("g_s0", g_s0)}
    for name in ("I_Ws", "I_Wt", "I_Wg", "I_Gs", "I_Gt", "I_Gg"):
        values.update(_vector(name, getattr(sc, name)))
    return values


def table_5_1_parameters(n: int = 4, law: int = 1) -> dict[str, float | int]:
    """The regulation scenario (Table 5.1, docs/model.md §12.1) as SSP parameters ``Component.variable``."""
    t51 = Table51()
    g_g, g_s0 = default_geometry(n)
    sc = table_5_1_spacecraft(g_g, g_s0)
    init = table_5_1_initial_state(n)
    spacecraft = spacecraft_parameters(n)
    params: dict[str, float | int] = {}
    plant = {**spacecraft, **_vector("beta_init", init.beta, 0), **_vector("omega_init", init.omega),
             **_vector("gamma_init", init.gamma), **_vector("gamma_dot_init", init.gamma_dot),
             **_vector("Omega_init", init.Omega)}
    controller = {**spacecraft, **_matrix("K", t51.K), "k": t51.k, "W_s0": t51.W_s0, "W_g0": t51.W_g0,
                  "mu": t51.mu, "lambda": t51.lam}
    reference = _vector("beta_r_fixed", t51.beta_r, 0)
    for component, values in (("Plant", plant), ("Controller", controller), ("Reference", reference),
                              ("WheelMotors", _vector("I_Ws", sc.I_Ws)), ("GimbalMotors", _vector("J_g", sc.J_g))):
        params.update({f"{component}.{name}": value for name, value in values.items()})
    params["Controller.law"] = int(law)
    return params


def table_5_2_parameters(n: int = 4, law: int = 2) -> dict[str, float | int]:
    """The tracking scenario (Table 5.2, docs/model.md §12.2/12.4): Table 5.1 with the Iridium 25578
    target-pointing reference and the same power profile."""
    from vscmg.core.orbit import CAPE_CANAVERAL, EARTH_RATE, IRIDIUM_ELEMENTS, IRIDIUM_EPOCH, MU_EARTH, julian_date

    params: dict[str, float | int] = dict(table_5_1_parameters(n, law))
    params["Reference.mode"] = ATTITUDE_MODES.index("orbit") + 1
    params["Reference.epoch_jd"] = julian_date(IRIDIUM_EPOCH)
    params.update({f"Reference.{k}": float(v) for k, v in IRIDIUM_ELEMENTS.items()})
    params.update({"Reference.mu_earth": MU_EARTH, "Reference.earth_rate": EARTH_RATE})
    params.update(_vector("Reference.target_position", CAPE_CANAVERAL))
    return params


def _choice(family, name: str) -> int:
    """The choice code of model ``name`` of a family (its stable CODE)."""
    return family.get(name).CODE


def actuators_gain_parameters(n: int = 4) -> dict[str, float | int]:
    """Regulation with both motor sets at a uniform gain of 0.9 (thesis §6.5)."""
    from vscmg.core.actuators import GIMBAL_MOTORS, WHEEL_MOTORS

    params = dict(table_5_1_parameters(n, law=1))
    params.update({"WheelMotors.model": _choice(WHEEL_MOTORS, "gain"), "WheelMotors.gain": 0.9,
                   "GimbalMotors.model": _choice(GIMBAL_MOTORS, "gain"), "GimbalMotors.gain": 0.9})
    return params


def actuators_dc_parameters(n: int = 4) -> dict[str, float | int]:
    """Regulation with DC wheel motors and geared DC gimbal motors (docs/model.md §9; defaults in
    vscmg/core/actuators.py, sources in docs/models.md)."""
    from vscmg.core.actuators import GIMBAL_MOTORS, WHEEL_MOTORS

    params = dict(table_5_1_parameters(n, law=1))
    params.update({"WheelMotors.model": _choice(WHEEL_MOTORS, "dc_motor"),
                   "GimbalMotors.model": _choice(GIMBAL_MOTORS, "geared_dc_motor")})
    return params


def sensors_realistic_parameters(n: int = 4) -> dict[str, float | int]:
    """Regulation with the realistic sensor model and typical small-satellite values."""
    from vscmg.core.sensors import SENSORS

    params = dict(table_5_1_parameters(n, law=1))
    params["Sensors.model"] = _choice(SENSORS, "realistic")
    params["Sensors.seed"] = 1
    params.update({f"Sensors.{k}": float(v) for k, v in REALISTIC_SENSORS.items()})
    return params


def sensors_estimated_parameters(n: int = 4) -> dict[str, float | int]:
    """``sensors-realistic`` with the MEKF between the Sensors and the Controller, tuned from the
    same sensor values."""
    params = sensors_realistic_parameters(n)
    tuning = ("gyro_arw", "gyro_rrw", "gyro_bias_instability", "gyro_bias_time", "gyro_bias_turn_on",
              "star_tracker_noise_xy", "star_tracker_noise_z")
    params.update({f"Estimator.{k}": float(REALISTIC_SENSORS[k]) for k in tuning})
    return params


def _for_torque_plant(params: dict) -> dict:
    """A set's values with the Plant's parameters given to the TorquePlant (the same names)."""
    return {(f"{TORQUE_PLANT}.{k[6:]}" if k.startswith("Plant.") else k): v for k, v in params.items()}


def tracking_torque_parameters(n: int = 4) -> dict[str, float | int]:
    """Tracking (Table 5.2, controller I) on the torque-input plant with ideal servo drives and no
    limits: computed torque (the plant's load torque + inertia x command) with a fast gimbal-rate
    loop, so the gimbal motors' torques show the gyroscopic loads of the manoeuvre."""
    from vscmg.core.drives import DRIVE_MODES

    params = _for_torque_plant(table_5_2_parameters(n, law=1))
    servo = DRIVE_MODES.index("servo") + 1
    params.update({"WheelMotors.drive": servo, "GimbalMotors.drive": servo, **TORQUE_SERVOS})
    return params


def hardware_realistic_parameters(n: int = 4) -> dict[str, float | int]:
    """Regulation (Table 5.1, controller I) with real hardware: the torque-input plant, DC wheel
    motors and geared DC gimbal motors behind servos with friction compensation (1 kHz; the
    gimbal drives close a fast local loop on the steering law's desired rate, as real drives do),
    the realistic sensors with a spacecraft-grade gyro, and the Estimator tuned from them; the
    drives start running (armatures carrying current) and the Controller's power loop makes the
    wheels' electrical power track P_ref."""
    from vscmg.core.actuators import GIMBAL_MOTORS, WHEEL_MOTORS
    from vscmg.core.drives import DRIVE_MODES

    params = _for_torque_plant(sensors_estimated_parameters(n))
    for name, value in SPACE_GRADE_GYRO.items():
        params[f"Sensors.{name}"] = params[f"Estimator.{name}"] = value
    servo = DRIVE_MODES.index("servo") + 1
    params.update({"WheelMotors.drive": servo, "GimbalMotors.drive": servo, **TORQUE_SERVOS,
                   "WheelMotors.model": _choice(WHEEL_MOTORS, "dc_motor"),
                   "GimbalMotors.model": _choice(GIMBAL_MOTORS, "geared_dc_motor"),
                   "WheelMotors.friction_compensation": 1, "GimbalMotors.friction_compensation": 1,
                   "WheelMotors.speed_gain": 10.0, "GimbalMotors.rate_reference": 2,  # 2: desired (gamma_dot_d)
                   # drives already running at the start; the wheels' drawn power tracks P_ref
                   "WheelMotors.armature_start": 1, "GimbalMotors.armature_start": 1,
                   "Controller.power_gain": HARDWARE_POWER_GAIN, "Sensors.h_sample": SENSING_STEP})
    params.update({f"GimbalMotors.{k}": v for k, v in HARDWARE_GIMBAL_MOTOR.items()})
    return params


IPACS_SUN_DAYS = 60.0
"""Days after the Iridium 25578 epoch whose sun the power sets use: at the epoch (1999-05-23)
the orbit's beta angle is 66.6 deg, above the 64.3 deg at which a 700 km orbit leaves the
shadow, so it sees no eclipse; 60 days later (1999-07-22) beta is 12.4 deg and every orbit
has a 35-minute eclipse."""


def ipacs_orbit_parameters(n: int = 4) -> dict[str, float | int]:
    """Tracking (Table 5.2, controller I) over three orbits with the PowerSystem driving P_ref:
    a 4.4 m^2 sun-tracking array (28 %, 1677 W in sunlight) and a 680 W constant load, i.e.
    the +1000 W / -680 W literature levels of docs/model.md §12.3, now from the orbit and the bus."""
    from vscmg.core.orbit import IRIDIUM_EPOCH, julian_date, sun_direction

    params: dict[str, float | int] = dict(table_5_2_parameters(n, law=1))
    params.update(_vector("Reference.sun_direction", sun_direction(julian_date(IRIDIUM_EPOCH) + IPACS_SUN_DAYS)))
    sc = table_5_1_spacecraft(*default_geometry(n))
    params.update(_vector("PowerSystem.I_Ws", sc.I_Ws))
    return params


def ipacs_battery_parameters(n: int = 4) -> dict[str, float | int]:
    """``ipacs-orbit`` with a battery as the bus storage and the cluster doing attitude control only."""
    from vscmg.core.power import STORAGE_KINDS

    params = ipacs_orbit_parameters(n)
    params["PowerSystem.storage"] = STORAGE_KINDS.index("external") + 1
    return params


@dataclass(frozen=True)
class ParameterSet:
    """A shipped scenario: its name, what it is, its values for n units and the system variant
    (SSD) it runs on (None: the default system, SystemStructure.ssd).  A new set is one entry of
    SETS."""

    name: str
    description: str
    values: Callable[[int], dict]
    variant: str | None = None
    rates: tuple[tuple[str, float], ...] = ()
    """(component, communication step [s]) of the blocks that step slower than the system's step
    (the multi-rate master: docs/model.md §19)."""


SETS = (
    ParameterSet("regulation-controller1", "Regulation, Table 5.1, controller I (thesis 3.32): the thesis baseline",
                 lambda n: table_5_1_parameters(n, law=1)),
    ParameterSet("regulation-controller2", "Regulation, Table 5.1, controller II (thesis 3.35)",
                 lambda n: table_5_1_parameters(n, law=2)),
    ParameterSet("tracking-controller1", "Tracking, Table 5.2 (Iridium 25578 pointing at Cape Canaveral), "
                 "controller I", lambda n: table_5_2_parameters(n, law=1)),
    ParameterSet("tracking-controller2", "Tracking, Table 5.2 (Iridium 25578 pointing at Cape Canaveral), "
                 "controller II", lambda n: table_5_2_parameters(n, law=2)),
    ParameterSet("actuators-gain", "Regulation, controller I, wheel and gimbal motors at a uniform gain of 0.9 "
                 "(thesis §6.5)", actuators_gain_parameters),
    ParameterSet("actuators-dc", "Regulation, controller I, DC wheel motors and geared DC gimbal motors "
                 "(docs/model.md §9)",
                 actuators_dc_parameters),
    ParameterSet("sensors-realistic", "Regulation, controller I, gyro, star tracker, encoders and tachometers with "
                 "typical errors", sensors_realistic_parameters),
    ParameterSet("ipacs-orbit", "Tracking, controller I, three orbits: the PowerSystem (sun-tracking array, "
                 "eclipses, 680 W load, bus regulator) commands the flywheels' power", ipacs_orbit_parameters,
                 "power"),
    ParameterSet("ipacs-battery", "The ipacs-orbit mission with a 1.5 kWh battery as the bus storage; the cluster "
                 "does attitude control only", ipacs_battery_parameters, "battery"),
    ParameterSet("sensors-estimated", "sensors-realistic with the attitude estimator (MEKF, gyro bias) between the "
                 "Sensors and the Controller", sensors_estimated_parameters, "estimator"),
    ParameterSet("hardware-realistic", "Regulation, controller I, with real hardware: torque-input plant, DC servo "
                 "drives (1 kHz), realistic sensors with a spacecraft-grade gyro (50 Hz), the Estimator (50 Hz) and "
                 "the Controller (10 Hz)", hardware_realistic_parameters, "hardware", HARDWARE_RATES),
    ParameterSet("tracking-torque", "Tracking, controller I (10 Hz), on the torque-input plant with ideal servo drives "
                 "(1 kHz) and no limits: the motors' torques show the gyroscopic loads", tracking_torque_parameters,
                 "torque", TORQUE_RATES),
)
"""Every shipped parameter set, in the order the SSP lists them."""
PARAMETER_SETS = {s.name: s.description for s in SETS}
"""Name -> description of every shipped set."""


def sets_of(variant: str | None) -> tuple[str, ...]:
    """The sets that run on a system variant (None: the default system)."""
    return tuple(s.name for s in SETS if s.variant == variant)


TORQUE_STEP_SETS = tuple(name for variant in TORQUE_VARIANTS for name in sets_of(variant))
"""The sets of the torque-input systems (their own step, TORQUE_STEP)."""


def roles(components: tuple[str, ...], connections: tuple) -> dict[str, str | None]:
    """What plays which part in a structure (vscmg.roles.Roles' fields), as the build declares it: the
    plant (the TorquePlant where it replaces the Plant), the Reference, the Controller, and what drives
    the Controller's P_ref (None where nothing does)."""
    from vscmg.system.ssp_write import connection_pairs

    command = next((f"{src}.{out}" for src, dst, bases in connections if dst == "Controller"
                    for out, inp in connection_pairs(bases) if inp == "P_ref"), None)
    return {"plant": TORQUE_PLANT if TORQUE_PLANT in components else "Plant", "reference": "Reference",
            "controller": "Controller", "power_command": command}


def system_variants():
    """The further system structures of system.ssp (vscmg.system.ssp_write.SystemVariant), with their sets."""
    from vscmg.system.ssp_write import SystemVariant

    power = (*COMPONENTS, POWER_COMPONENTS[0])
    torque = tuple(TORQUE_PLANT if c == "Plant" else c for c in COMPONENTS)
    return (
        SystemVariant("power", power, POWER_CONNECTIONS, sets_of("power"), IPACS_STOP_TIME, IPACS_OUTPUT_INTERVAL,
                      "VSCMG Workbench with the power bus: the PowerSystem commands the flywheels' power",
                      roles=roles(power, POWER_CONNECTIONS)),
        SystemVariant("estimator", (*COMPONENTS, ESTIMATOR), ESTIMATOR_CONNECTIONS, sets_of("estimator"),
                      DEFAULT_STOP_TIME, None, "VSCMG Workbench with the attitude estimator (MEKF) between the "
                      "Sensors and the Controller", roles=roles((*COMPONENTS, ESTIMATOR), ESTIMATOR_CONNECTIONS)),
        SystemVariant("torque", torque, TORQUE_CONNECTIONS, sets_of("torque"), TORQUE_STOP_TIME,
                      TORQUE_OUTPUT_INTERVAL, "VSCMG Workbench on the torque-input plant: servo drives give the "
                      "TorquePlant the motor torques", step=TORQUE_STEP, roles=roles(torque, TORQUE_CONNECTIONS)),
        SystemVariant("hardware", (*torque, ESTIMATOR), HARDWARE_CONNECTIONS, sets_of("hardware"),
                      HARDWARE_STOP_TIME, TORQUE_OUTPUT_INTERVAL, "VSCMG Workbench with real hardware: the "
                      "torque-input plant, DC servo drives, realistic sensors and the attitude estimator",
                      step=TORQUE_STEP, roles=roles((*torque, ESTIMATOR), HARDWARE_CONNECTIONS)),
        SystemVariant("battery", (*power, POWER_COMPONENTS[1]), BATTERY_CONNECTIONS, sets_of("battery"),
                      IPACS_STOP_TIME, IPACS_OUTPUT_INTERVAL,
                      "VSCMG Workbench with the power bus on a battery; the cluster controls attitude only",
                      roles=roles((*power, POWER_COMPONENTS[1]), BATTERY_CONNECTIONS)),
    )
TRACKING_STOP_TIME = 5927.0
"""One orbit of Iridium 25578 [s] (period 5926.8 s), on the 0.1 s grid."""


def _named(name: str) -> ParameterSet:
    """The shipped set called ``name``; KeyError listing the known ones."""
    for s in SETS:
        if s.name == name:
            return s
    raise KeyError(f"unknown parameter set '{name}'; known: {', '.join(PARAMETER_SETS)}")


def parameter_set(name: str, n: int = 4) -> dict[str, float | int | str]:
    """Values of a named scenario parameter set."""
    return _named(name).values(n)


def rates_of(name: str) -> tuple[tuple[str, float], ...]:
    """(component, communication step [s]) of a named set's slower blocks (empty: one rate)."""
    return _named(name).rates


def single_rate(name: str, step: float | None = None) -> dict[str, float]:
    """Rates that run every block of set ``name`` at ``step`` (default: its system's step): what
    hosts that step every FMU alike do, to compare with them."""
    s = _named(name)
    if step is None:
        step = TORQUE_STEP if s.variant in TORQUE_VARIANTS else DEFAULT_STEP
    return {component: step for component, _ in s.rates}
