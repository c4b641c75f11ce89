"""The realistic hardware of the workbench's sets: sensor values, the hardware set's gimbal drive
and gyro, the servo gains and the rates at which the multi-rate sets run their blocks (docs/models.md,
docs/model.md §16 and §19); vscmg.system.workbench builds the parameter sets from them."""

from __future__ import annotations

import numpy as np

from vscmg.core.scenarios import SERVO_STEP

REALISTIC_SENSORS = {
    # tactical-grade fibre-optic gyro (LN-200S class)
    "gyro_arw": 0.07, "gyro_bias_instability": 1.0, "gyro_rrw": 0.01, "gyro_bias_time": 300.0,
    "gyro_bias_turn_on": 1.0,
    # small-satellite star tracker (ST-16 / NST class): 7" cross-boresight, 50" about the boresight, 5 Hz
    "star_tracker_noise_xy": 7.0, "star_tracker_noise_z": 50.0, "star_tracker_rate": 5.0,
    # 16-bit absolute gimbal encoders, 0.01 deg backlash of the encoder drive, resolver-grade gimbal rate
    "gamma_quantum": 2.0 * np.pi / 65536.0, "gamma_backlash": np.radians(0.01),
    "gamma_dot_noise": 1e-5,
    # wheel tachometers: 0.05 rad/s noise, 0.01 rad/s resolution
    "Omega_noise": 0.05, "Omega_quantum": 0.01,
}
"""The ``sensors-realistic`` values (docs/models.md says which parts they are typical of)."""

TORQUE_SERVOS = {"GimbalMotors.rate_gain": 300.0, "WheelMotors.h_hold": SERVO_STEP, "GimbalMotors.h_hold": SERVO_STEP}
"""The torque-input system's servos: a 300 1/s gimbal-rate loop (K h = 0.3 at 1 kHz, above the
nutation frequencies, so it damps them) and the motors told the step before the first one."""

HARDWARE_GIMBAL_MOTOR = {
    # a brushless torque motor through a 160:1 harmonic drive, sized for the regulation slew's
    # ~170 N m gyroscopic load with 20 % margin: 15 A x 0.1 N m/A x 160 x 0.85 = 204 N m; L/R =
    # 0.4 ms, inside the 300 1/s rate loop (with 4 ms the loop is unstable: measured)
    "k_t": 0.1, "k_e": 0.1, "R": 0.5, "L": 2e-4, "V_max": 28.0, "i_max": 15.0, "gear_ratio": 160.0,
    "gear_efficiency": 0.85, "J_m": 1e-5, "friction_coulomb": 0.5, "friction_viscous": 1.0,
}
"""The ``hardware-realistic`` gimbal drive (docs/models.md)."""

SPACE_GRADE_GYRO = {"gyro_arw": 0.005, "gyro_bias_instability": 0.003, "gyro_rrw": 0.0003, "gyro_bias_time": 3600.0,
                    "gyro_bias_turn_on": 0.05}
"""A navigation-grade spacecraft inertial reference unit (Honeywell MIMU / SIRU class), the gyro
of spacecraft that fly control moment gyroscopes (docs/models.md)."""

CONTROL_STEP = 0.1
"""The attitude loop's sampling interval [s] on the multi-rate sets: the thesis' 10 Hz controller."""

SENSING_STEP = 0.02
"""The gyro's output interval and the Estimator's propagation step [s] on ``hardware-realistic``:
50 Hz, an inertial reference unit's output rate, five samples per control step (holding the rate
over 20 ms adds ~1e-4 of the 0.1 s step's attitude error, which the filter would read as bias)."""

TORQUE_RATES = (("Reference", CONTROL_STEP), ("Controller", CONTROL_STEP), ("Sensors", CONTROL_STEP),
                ("Disturbance", CONTROL_STEP))
"""``tracking-torque``: the TorquePlant and the servo drives at 1 kHz (SERVO_STEP), the rest as
the thesis' 10 Hz loop: ideal sensors sampled when the Controller samples, the Reference's
pointing and the gravity-gradient torque changing on the orbit's time scale."""

HARDWARE_RATES = (("Reference", CONTROL_STEP), ("Controller", CONTROL_STEP), ("Disturbance", CONTROL_STEP),
                  ("Sensors", SENSING_STEP), ("Estimator", SENSING_STEP))
"""``hardware-realistic``: the plant and drives at 1 kHz, the gyro, star tracker and Estimator at
50 Hz, the Controller, Reference and Disturbance at 10 Hz."""

HARDWARE_POWER_GAIN = 100.0
"""Power loop gain [1/s] of ``hardware-realistic``: the drawn power follows a change of the
losses with a 10 ms time constant."""
