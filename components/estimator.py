"""Estimator FMU: attitude and gyro bias from the star tracker and the gyro (docs/model.md §17).

A multiplicative EKF (vscmg/core/estimator.py) between the Sensors and the Controller: inputs
``beta_m``, ``omega_m`` (the Sensors' outputs), outputs ``beta_e``, ``omega_e = omega_m - b_hat``,
``bias_e`` and the 1-sigma ``sigma_theta``, ``sigma_bias``.  Its noise parameters have the
Sensors' names and units, so one parameter set tunes both.  At each point the estimate is the
prior propagated to it, updated with ``beta_m`` when that is a new star-tracker sample (it
differs from the last one used: the Sensors hold a sample between updates); ``do_step(t, h)``
keeps that estimate and propagates it over the step with the gyro rate held.  Until the first
usable ``beta_m`` the outputs are zero (the Controller then commands nothing).
"""

import math

import numpy as np

from ..core.attitude import NO_ATTITUDE_NORM
from ..core.errors import ParameterError
from ..core.estimator import AttitudeEstimator
from ..core.native import mekf_propagate
from ..core.sensors import (
    ARCSEC,
    DEG_PER_HOUR,
    DEG_PER_HOUR_ROOT_HOUR,
    DEG_PER_ROOT_HOUR,
    bias_instability_sigma,
)
from ..fmu import BODY_AXES, QUATERNION, WorkbenchSlave, check_finite, labels

USER_UNITS = {"gyro_arw": "deg/sqrt(h)", "gyro_rrw": "deg/h/sqrt(h)", "gyro_bias_instability": "deg/h",
              "gyro_bias_turn_on": "deg/h", "star_tracker_noise_xy": "arcsec", "star_tracker_noise_z": "arcsec"}
"""The noise parameters a user gives, with the units they are given in."""
POSITIVE = ("star_tracker_noise_xy", "star_tracker_noise_z")
"""Those a filter cannot do without (a zero would make its measurement covariance singular)."""


class Estimator(WorkbenchSlave):
    MODEL = "Estimator"
    description = "Multiplicative extended Kalman filter: attitude and gyro bias from the star tracker and the " \
                  "gyro, with 1-sigma bounds"

    def declare(self, io):
        axes, quat = labels(BODY_AXES), labels(QUATERNION)
        for name, unit, text, start in (
            ("gyro_arw", "deg/sqrt(h)", "Gyro angle random walk N the filter assumes [deg/sqrt(h)]", 0.07),
            ("gyro_rrw", "deg/h/sqrt(h)", "Gyro rate random walk K [deg/h/sqrt(h)]", 0.01),
            ("gyro_bias_instability", "deg/h", "Gyro bias instability B [deg/h]: added to the bias random walk "
             "as 2 B^2 / T", 1.0),
            ("gyro_bias_time", "s", "Correlation time T of the bias instability [s]", 300.0),
            ("gyro_bias_turn_on", "deg/h", "1 sigma of the initial bias [deg/h] (the filter starts from b = 0)",
             1.0),
            ("star_tracker_noise_xy", "arcsec", "Star tracker 1 sigma about B x and y [arcsec]", 7.0),
            ("star_tracker_noise_z", "arcsec", "Star tracker 1 sigma about B z (boresight) [arcsec]", 50.0),
        ):
            io.real(name, "parameter", [""], unit, text, start=start)
        self.beta_m = io.real("beta_m", "input", quat, "1", "Measured attitude quaternion N->B (star tracker), "
                              "element {i}")
        self.omega_m = io.real("omega_m", "input", axes, "rad/s", "Measured body rate (gyro), B component {i} "
                               "[rad/s]")
        inputs = ("beta_m", "omega_m")
        self.beta_e = io.real("beta_e", "output", quat, "1", "Estimated attitude quaternion N->B, element {i} "
                              "(0 until the first star-tracker sample)", depends_on=inputs)
        self.omega_e = io.real("omega_e", "output", axes, "rad/s", "Estimated body rate omega_m - bias_e, B "
                               "component {i} [rad/s]", depends_on=inputs)
        self.bias_e = io.real("bias_e", "output", axes, "rad/s", "Estimated gyro bias, B component {i} [rad/s]",
                              depends_on=inputs)
        self.sigma_theta = io.real("sigma_theta", "output", axes, "rad", "1 sigma of the attitude estimate about "
                                   "B axis {i} [rad]", depends_on=inputs)
        self.sigma_bias = io.real("sigma_bias", "output", axes, "rad/s", "1 sigma of the bias estimate, B "
                                  "component {i} [rad/s]", depends_on=inputs)

    def configure(self):
        v = self.io.value
        check_finite(self.io)
        T = float(v("gyro_bias_time")[0])
        if not T > 0.0:
            raise ParameterError("gyro_bias_time", f"must be positive; got {T:g}")
        for name, unit in USER_UNITS.items():  # in the user's names and units, before they are converted
            value = float(v(name)[0])
            if value < 0.0 or (name in POSITIVE and value == 0.0):
                rule = "must be positive" if name in POSITIVE else "must not be negative"
                raise ParameterError(name, f"{rule}; got {value:g} {unit}")
        rrw = float(v("gyro_rrw")[0]) * DEG_PER_HOUR_ROOT_HOUR
        gm = bias_instability_sigma(float(v("gyro_bias_instability")[0]))  # the Sensors' Gauss-Markov bias
        turn_on = float(v("gyro_bias_turn_on")[0]) * DEG_PER_HOUR
        self.settings = dict(
            sigma_v=float(v("gyro_arw")[0]) * DEG_PER_ROOT_HOUR,
            sigma_u=math.sqrt(rrw * rrw + 2.0 * gm * gm / T),  # a random walk as strong as its driving noise
            sigma_st=np.array([v("star_tracker_noise_xy")[0]] * 2 + [v("star_tracker_noise_z")[0]]) * ARCSEC,
            sigma_bias0=math.sqrt(turn_on * turn_on + gm * gm),
        )
        self.settings["sigma_theta0"] = 3.0 * float(np.max(self.settings["sigma_st"]))
        AttitudeEstimator(**self.settings)  # checks the values (ParameterError naming the parameter)
        self.lib = self.compiled_kernels()  # the propagation in compiled code where it was built

    def initialize(self):
        self.filter = AttitudeEstimator(**self.settings)
        self.last_sample = None

    def _posterior(self):
        """(filter with the current sample applied, whether it was used): a copy, the prior kept."""
        beta_m = self.beta_m
        if not np.all(np.isfinite(beta_m)) or not np.all(np.isfinite(self.omega_m)):
            raise ValueError(f"{self.MODEL}: an input (beta_m or omega_m) is not finite")
        usable = float(np.sqrt(beta_m @ beta_m)) >= NO_ATTITUDE_NORM
        new = usable and (self.last_sample is None or not np.array_equal(beta_m, self.last_sample))
        f = self.filter
        if not new:
            return f, False
        post = AttitudeEstimator.__new__(AttitudeEstimator)
        post.__dict__.update(f.__dict__)
        if f.initialised:
            post.update(beta_m)
        else:
            post.initialise(beta_m)
        return post, True

    def compute(self):
        self.post, self.used = post, _ = self._posterior()
        if not post.initialised:
            self.io.block(["beta_e", "omega_e", "bias_e", "sigma_theta", "sigma_bias"])[:] = 0.0
            return
        self.beta_e[:] = post.beta
        self.omega_e[:] = post.rate(self.omega_m)
        self.bias_e[:] = post.bias
        self.sigma_theta[:] = post.sigma_theta
        self.sigma_bias[:] = post.sigma_bias

    def advance(self, current_time, step_size):
        self.io.refresh()  # the posterior of the current point (compute), from the inputs set for it
        post, used = self.post, self.used
        if used:
            self.last_sample = self.beta_m.copy()
        self.filter = post
        if not post.initialised:
            return
        if self.lib is not None:
            mekf_propagate(self.lib, post, self.omega_m, step_size)
        else:
            post.propagate(self.omega_m, step_size)
