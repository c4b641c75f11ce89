"""The estimator in the loop (``sensors-estimated``, docs/model.md §17): the Estimator between the realistic
Sensors and the Controller, judged against the Plant's true attitude and the Sensors' true bias."""

import numpy as np
import pytest

from vscmg.core.attitude import error_angles, error_rotation_vectors
from vscmg.cosim.service import run

STOP = 600.0


@pytest.fixture(scope="module")
def loops(system_ssp):
    return {name: run(system_ssp, parameters=name, stop=STOP) for name in ("sensors-estimated", "sensors-realistic")}


def _quaternions(d, prefix):
    return np.column_stack([d[f"{prefix}[{i}]"] for i in range(4)])


@pytest.mark.slow
def test_the_estimate_is_within_its_bounds_and_finds_the_bias(loops):
    d = loops["sensors-estimated"].data
    later = d["time"] >= 100.0
    truth, estimate = _quaternions(d, "Plant.beta")[later], _quaternions(d, "Estimator.beta_e")[later]
    error = error_rotation_vectors(truth, estimate)
    sigma = np.column_stack([d[f"Estimator.sigma_theta[{i}]"] for i in (1, 2, 3)])[later]
    inside = np.mean(np.abs(error) < 3.0 * sigma)
    assert inside > 0.97, inside  # a Gaussian error is inside 3 sigma 99.7 % of the time
    bias = np.column_stack([d[f"Sensors.gyro_bias[{i}]"] for i in (1, 2, 3)])[-1]
    found = np.column_stack([d[f"Estimator.bias_e[{i}]"] for i in (1, 2, 3)])[-1]
    sigma_b = np.column_stack([d[f"Estimator.sigma_bias[{i}]"] for i in (1, 2, 3)])[-1]
    assert np.all(np.abs(found - bias) < 3.0 * sigma_b), (found, bias, sigma_b)


def test_the_controller_points_better_on_the_estimate_than_on_the_raw_sensors(loops):
    finals = {}
    for name, result in loops.items():
        d = result.data
        finals[name] = float(np.degrees(error_angles(_quaternions(d, "Plant.beta")[-1:],
                                                     _quaternions(d, "Reference.beta_r")[-1:]))[0])
    # the raw gyro's bias leaves ~0.3 deg; the estimate removes it (measured 0.05 deg at 600 s)
    assert finals["sensors-estimated"] < 0.5 * finals["sensors-realistic"], finals
