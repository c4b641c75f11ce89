"""Scenario parameters of the thesis (Table 5.1, docs/model.md §12.1)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .dynamics import StateLayout
from .spacecraft import Spacecraft, table_5_1_spacecraft

RPM = 2.0 * np.pi / 60.0
"""One revolution per minute in rad/s."""
REGULATION_STOP_TIME = 1000.0
"""Length [s] of the regulation scenario (thesis Figs. 6.1-6.5): the default experiment."""
COMMUNICATION_STEP = 0.1
"""Communication step [s] of the thesis' runs: the default experiment's step."""
SERVO_STEP = 1e-3
"""Communication step [s] of the torque-input plant and the servo drives (1 kHz; docs/model.md §16):
their FMUs' default experiment, with SERVO_STOP_TIME."""
SERVO_STOP_TIME = 60.0
"""Length [s] of the servo FMUs' default experiment: the first minute of the tracking manoeuvre
(``tracking-torque``), 60 000 steps."""


@dataclass(frozen=True)
class InitialState:
    """Initial plant state: beta (N->B), omega [rad/s] in B, gamma [rad], gamma_dot [rad/s], Omega [rad/s]."""

    beta: np.ndarray
    omega: np.ndarray
    gamma: np.ndarray
    gamma_dot: np.ndarray
    Omega: np.ndarray

    def vector(self) -> np.ndarray:
        return StateLayout(len(self.gamma)).pack(self.beta, self.omega, self.gamma, self.gamma_dot, self.Omega)


TABLE_5_1_WHEEL_SPEEDS_RPM = (50000.0, 60000.0, 55000.0, 65000.0)


def table_5_1_initial_state(n: int = 4) -> InitialState:
    """Regulation initial state of Table 5.1 (n = 4).

    For other n (no thesis values): gamma = 0 and the Table 5.1 wheel speeds cycled.
    """
    if n == 4:
        gamma = np.array([np.pi / 4, -np.pi / 4, -np.pi / 4, np.pi / 4])
    else:
        gamma = np.zeros(n)
    speeds = np.resize(np.array(TABLE_5_1_WHEEL_SPEEDS_RPM), n) * RPM
    return InitialState(
        beta=np.array([0.5, 0.5, 0.5, 0.5]),
        omega=np.zeros(3),
        gamma=gamma,
        gamma_dot=np.zeros(n),
        Omega=speeds,
    )


@dataclass(frozen=True)
class Table51:
    """All Table 5.1 values in one place (SI units)."""

    spacecraft: Spacecraft = field(default_factory=table_5_1_spacecraft)
    initial: InitialState = field(default_factory=table_5_1_initial_state)
    K: np.ndarray = field(default_factory=lambda: np.diag([700.0, 700.0, 700.0]))
    k: float = 35.0
    W_s0: float = 40.0
    W_g0: float = 1.0
    mu: float = 1e-4
    lam: float = 1.0
    beta_r: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
