import math

import numpy as np
import pytest

from vscmg.core.errors import ParameterError
from vscmg.core.orbit import (
    CAPE_CANAVERAL,
    EARTH_RATE,
    IRIDIUM_ELEMENTS,
    IRIDIUM_EPOCH,
    MU_EARTH,
    KeplerOrbit,
    in_shadow,
    julian_date,
    rotating_target,
    sun_direction,
)

ORBIT = KeplerOrbit(**IRIDIUM_ELEMENTS)


def test_iridium_orbit_size_and_period():
    assert ORBIT.semi_major_axis == pytest.approx(7078.5e3, abs=100.0)
    assert ORBIT.period == pytest.approx(5926.8, abs=0.1)


def test_kepler_equation_and_vis_viva_hold_to_machine_precision():
    rng = np.random.default_rng(60)
    e = ORBIT.eccentricity
    for t in rng.uniform(-1e5, 1e5, 1000):
        E = ORBIT.eccentric_anomaly(t)
        M = math.remainder(ORBIT.mean_anomaly + ORBIT.mean_motion * t, 2 * math.pi)
        assert E - e * math.sin(E) - M == pytest.approx(0.0, abs=2e-15)
        r, v, _ = ORBIT.state(t)
        vis_viva = MU_EARTH * (2.0 / np.linalg.norm(r) - 1.0 / ORBIT.semi_major_axis)
        assert v @ v == pytest.approx(vis_viva, rel=1e-12)


def test_state_derivatives_and_conserved_angular_momentum():
    h = 1e-2
    for t in (0.0, 1234.5, 4000.0):
        r_p, v_p, _ = ORBIT.state(t + h)
        r_m, v_m, _ = ORBIT.state(t - h)
        r, v, a = ORBIT.state(t)
        np.testing.assert_allclose((r_p - r_m) / (2 * h), v, rtol=1e-9)
        np.testing.assert_allclose((v_p - v_m) / (2 * h), a, rtol=1e-7)
        np.testing.assert_allclose(np.cross(r, v), np.cross(*ORBIT.state(0.0)[:2]), rtol=1e-12)


def test_a_highly_eccentric_orbit_still_solves():
    orbit = KeplerOrbit(mean_motion=1e-3, eccentricity=0.95, inclination=0.3, raan=0.0, arg_perigee=1.0,
                        mean_anomaly=0.01)
    for t in np.linspace(0, 7000, 200):
        E = orbit.eccentric_anomaly(t)
        M = math.remainder(orbit.mean_anomaly + orbit.mean_motion * t, 2 * math.pi)
        assert E - 0.95 * math.sin(E) - M == pytest.approx(0.0, abs=1e-14)


@pytest.mark.parametrize("override, name", [
    (dict(eccentricity=1.0), "eccentricity"), (dict(eccentricity=-0.1), "eccentricity"),
    (dict(mean_motion=-1e-3), "mean_motion"), (dict(mean_motion=0.0), "mean_motion"),
    (dict(inclination=4.0), "inclination"), (dict(mu=-1.0), "mu_earth"), (dict(raan=float("nan")), "raan"),
])
def test_elements_out_of_range_are_named(override, name):
    with pytest.raises(ParameterError, match=f"'{name}'"):
        KeplerOrbit(**{**IRIDIUM_ELEMENTS, **override})


def test_solar_ephemeris_at_equinox_and_solstice():
    equinox = sun_direction(julian_date("2000-03-20T07:35:00Z"))
    assert math.degrees(math.acos(equinox[0])) < 0.05
    solstice = sun_direction(julian_date("2000-06-21T01:48:00Z"))
    eps = math.radians(23.439)
    np.testing.assert_allclose(solstice, [0.0, math.cos(eps), math.sin(eps)], atol=1e-3)
    assert np.linalg.norm(sun_direction(julian_date(IRIDIUM_EPOCH))) == pytest.approx(1.0)
    assert julian_date("2000-01-01T12:00:00Z") == pytest.approx(2451545.0)
    with pytest.raises(ParameterError, match="'epoch'.*ISO 8601"):
        julian_date("yesterday")


def test_rotating_target_and_shadow():
    r0 = np.array(CAPE_CANAVERAL)
    r, v, a = rotating_target(r0, EARTH_RATE, 3600.0)
    assert np.linalg.norm(r) == pytest.approx(np.linalg.norm(r0)) and r[2] == r0[2]
    np.testing.assert_allclose(v, np.cross([0, 0, EARTH_RATE], r))
    np.testing.assert_allclose(a, np.cross([0, 0, EARTH_RATE], v))
    sun = np.array([1.0, 0, 0])
    assert in_shadow(np.array([-7e6, 0, 0]), sun) and not in_shadow(np.array([7e6, 0, 0]), sun)
    assert not in_shadow(np.array([-7e6, 6.5e6, 0]), sun)
