"""The power-system core (vscmg/core/power.py, docs/model.md §18) against closed forms and invariants."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from vscmg.core.attitude import dcm_from_quaternion
from vscmg.core.errors import ParameterError
from vscmg.core.orbit import (
    EARTH_RADIUS,
    IRIDIUM_ELEMENTS,
    IRIDIUM_EPOCH,
    KeplerOrbit,
    in_shadow,
    julian_date,
    sun_direction,
)
from vscmg.core.power import (
    SOLAR_CONSTANT,
    WH,
    Battery,
    BusRegulator,
    FlywheelCharge,
    SolarArray,
    flywheel_energy,
    sun_in_body,
)

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def about(axis, angle_deg):
    """Quaternion N->B of a rotation by ``angle_deg`` about ``axis``."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    half = math.radians(angle_deg) / 2.0
    return np.concatenate(([math.cos(half)], math.sin(half) * axis))


def test_sun_in_body_equals_the_direction_cosine_matrix_and_ignores_the_quaternion_scale():
    rng = np.random.default_rng(18)
    for _ in range(200):
        beta = rng.normal(size=4)
        s_N = rng.normal(size=3)
        s_N /= np.linalg.norm(s_N)
        expected = dcm_from_quaternion(beta / np.linalg.norm(beta)) @ s_N
        np.testing.assert_allclose(sun_in_body(beta, s_N), expected, atol=1e-15)
    # B turned +90 deg about z: the N x axis is -y in B
    np.testing.assert_allclose(sun_in_body(about([0, 0, 1], 90.0), [1.0, 0.0, 0.0]), [0.0, -1.0, 0.0], atol=1e-15)


def test_body_fixed_array_power_closed_forms():
    array = SolarArray(area=2.0, efficiency=0.3, mode="body_fixed", axis=np.array([1.0, 0.0, 0.0]))
    peak = 0.3 * 2.0 * SOLAR_CONSTANT
    assert array.peak == pytest.approx(peak)
    assert array.power(IDENTITY, [1.0, 0.0, 0.0], eclipse=False) == pytest.approx(peak, rel=1e-15)  # along the normal
    at_60 = [math.cos(math.radians(60.0)), math.sin(math.radians(60.0)), 0.0]
    assert array.power(IDENTITY, at_60, eclipse=False) == pytest.approx(peak / 2.0, rel=1e-12)
    assert array.power(IDENTITY, [-1.0, 0.0, 0.0], eclipse=False) == 0.0  # sun behind the array
    assert array.power(IDENTITY, [0.0, 1.0, 0.0], eclipse=False) == pytest.approx(0.0, abs=1e-12)  # edge-on
    assert array.power(IDENTITY, [1.0, 0.0, 0.0], eclipse=True) == 0.0  # in shadow
    # the attitude turns the normal away: 60 deg about z leaves cos 60 deg
    assert array.power(about([0, 0, 1], 60.0), [1.0, 0.0, 0.0], eclipse=False) == pytest.approx(peak / 2, rel=1e-12)


def test_sun_tracking_array_faces_the_sun_about_its_axis():
    array = SolarArray(area=4.4, efficiency=0.28, mode="sun_tracking", axis=np.array([0.0, 2.0, 0.0]))
    peak = array.peak
    rng = np.random.default_rng(3)
    for _ in range(50):  # any sun perpendicular to the axis: full power, whatever the direction in x-z
        phi = rng.uniform(0.0, 2.0 * math.pi)
        assert array.power(IDENTITY, [math.cos(phi), 0.0, math.sin(phi)], False) == pytest.approx(peak, rel=1e-12)
    # theta from the axis: sin(theta)
    theta = math.radians(30.0)
    sun = [math.sin(theta), math.cos(theta), 0.0]
    assert array.power(IDENTITY, sun, False) == pytest.approx(peak * math.sin(theta), rel=1e-12)
    assert array.power(IDENTITY, [0.0, 1.0, 0.0], False) == pytest.approx(0.0, abs=1e-12)  # sun along the axis
    # never above eta A S
    for _ in range(200):
        sun = rng.normal(size=3)
        assert array.power(rng.normal(size=4), sun / np.linalg.norm(sun), False) <= peak * (1 + 1e-15)


def test_array_parameters_are_checked():
    with pytest.raises(ParameterError, match="array_efficiency"):
        SolarArray(area=1.0, efficiency=1.5)
    with pytest.raises(ParameterError, match="array_axis"):
        SolarArray(area=1.0, efficiency=0.3, axis=np.zeros(3))
    with pytest.raises(ParameterError, match="array_area"):
        SolarArray(area=-1.0, efficiency=0.3)


def _shadow_margin(orbit, sun, t):
    """> 0 inside the shadow cylinder behind the Earth: R^2 - |r_perp|^2 (continuous in t)."""
    r = orbit.state(t)[0]
    along = r @ sun
    perp = r - along * sun
    return EARTH_RADIUS**2 - perp @ perp


def test_eclipse_entry_and_exit_of_the_iridium_orbit_against_root_finding_and_the_circular_orbit_formula():
    orbit = KeplerOrbit(**IRIDIUM_ELEMENTS)
    sun = sun_direction(julian_date(IRIDIUM_EPOCH) + 60.0)  # the ipacs-orbit sun (beta angle 12.4 deg)
    h = 0.1
    grid = np.arange(0.0, 2.0 * orbit.period, h)
    dark = np.array([in_shadow(orbit.state(t)[0], sun, EARTH_RADIUS) for t in grid])
    changes = np.flatnonzero(dark[1:] != dark[:-1]) + 1
    assert len(changes) == 4  # two eclipses in two orbits
    for k in changes:
        # the root of the cylinder condition between the last point before and the first after
        root = brentq(lambda t: _shadow_margin(orbit, sun, t), grid[k - 1], grid[k], xtol=1e-9)
        assert orbit.state(root)[0] @ sun < 0.0  # on the night side (the other root is in front of the Earth)
        assert grid[k - 1] < root <= grid[k]
    durations = grid[changes[1::2]] - grid[changes[0::2]]
    # circular orbit of radius a and beta angle b: the shadow half-angle phi has
    # cos(phi) = sqrt(a^2 - R^2) / (a cos b); the orbit is nearly circular (e = 0.0022)
    r, v, _ = orbit.state(0.0)
    normal = np.cross(r, v) / np.linalg.norm(np.cross(r, v))
    beta = math.asin(normal @ sun)
    a = orbit.semi_major_axis
    phi = math.acos(math.sqrt(a * a - EARTH_RADIUS**2) / (a * math.cos(beta)))
    expected = orbit.period * phi / math.pi
    np.testing.assert_allclose(durations, expected, rtol=0.01)
    assert math.degrees(beta) == pytest.approx(12.4, abs=0.1)


def test_no_eclipse_above_the_critical_beta_angle():
    orbit = KeplerOrbit(**IRIDIUM_ELEMENTS)
    sun = sun_direction(julian_date(IRIDIUM_EPOCH))  # the epoch's sun: beta 66.6 deg > asin(R / a) = 64.3 deg
    assert not any(in_shadow(orbit.state(t)[0], sun, EARTH_RADIUS) for t in np.arange(0.0, orbit.period, 10.0))


def test_flywheel_state_of_charge_from_the_speed_range():
    rpm = 2.0 * math.pi / 60.0
    charge = FlywheelCharge(np.full(4, 0.7), 20000.0 * rpm, 70000.0 * rpm)
    assert charge.soc(flywheel_energy(charge.inertia, 20000.0 * rpm)) == pytest.approx(0.0, abs=1e-15)
    assert charge.soc(flywheel_energy(charge.inertia, 70000.0 * rpm)) == pytest.approx(1.0, rel=1e-15)
    # the energy goes with the square of the speed: halfway in energy is sqrt((20^2 + 70^2)/2) krpm
    mid = math.sqrt((20000.0**2 + 70000.0**2) / 2.0) * rpm
    assert charge.soc(flywheel_energy(charge.inertia, mid)) == pytest.approx(0.5, rel=1e-12)
    assert flywheel_energy(np.array([0.7, 0.2]), np.array([10.0, 20.0])) == pytest.approx(0.5 * (70.0 + 80.0))
    with pytest.raises(ParameterError, match="Omega_max"):
        FlywheelCharge(np.full(4, 0.7), 100.0, 50.0)


def _run_bus(regulator, surplus, steps, h, gain=1.0, soc=0.5):
    """The regulator with a storage that takes ``gain`` x its command over each step, read back
    at the next point (the Plant's P_W timing); returns (P_ref, E_bus, taken) per point."""
    taken, rows = 0.0, []
    for k in range(steps):
        flows = regulator.point(surplus(k * h) + 500.0, 500.0, taken, soc)
        rows.append((flows.P_ref, flows.E_bus, taken, flows.P_storage))
        regulator.advance(h)
        taken = gain * flows.P_ref
    return np.array(rows)


def test_ideal_storage_keeps_the_bus_balanced_exactly():
    h = 0.1
    regulator = BusRegulator(k_p=0.1, k_i=0.0025)
    surplus = lambda t: 1000.0 if (t % 600.0) < 400.0 else -680.0  # noqa: E731
    rows = _run_bus(regulator, surplus, 20000, h)
    P_ref, E_bus, taken, P_storage = rows.T
    assert np.max(np.abs(E_bus)) < 1e-9
    np.testing.assert_allclose(P_ref, P_storage, atol=1e-9)
    # what the storage took over steps 0..N-2 is what the bus offered over them
    assert h * np.sum(taken[1:]) == pytest.approx(h * np.sum(P_storage[:-1]), rel=1e-12)


def test_regulator_absorbs_a_0_9_storage_gain():
    """With a storage that takes only 90 % of its command the bus energy error stays bounded and
    returns to zero; for a constant surplus s the command settles at s / 0.9 (integral action)."""
    h, s = 0.1, 1000.0
    regulator = BusRegulator(k_p=0.1, k_i=0.0025)
    rows = _run_bus(regulator, lambda t: s, 20000, h, gain=0.9)
    P_ref, E_bus = rows[:, 0], rows[:, 1]
    assert P_ref[-1] == pytest.approx(s / 0.9, rel=1e-6)
    assert abs(E_bus[-1]) < 1e-3
    # bounded: without the loop the bus would be 10 % x 1000 W x 2000 s = 200 kJ off
    assert np.max(np.abs(E_bus)) < 0.01 * 0.1 * s * 2000.0
    # without the correction (gains 0) the shortfall builds up linearly
    open_loop = _run_bus(BusRegulator(0.0, 0.0), lambda t: s, 2000, h, gain=0.9)
    assert open_loop[-1, 1] == pytest.approx(0.1 * s * h * 1999, rel=1e-9)  # points 1 .. 1999 each add a step


def test_full_storage_sheds_array_power_and_empty_storage_leaves_loads_unserved():
    regulator = BusRegulator(0.1, 0.0025)
    full = regulator.point(1500.0, 500.0, 0.0, soc=1.0)
    assert full.limited and full.P_ref == 0.0 and full.P_shed == pytest.approx(1000.0) and full.P_storage == 0.0
    regulator.reset()
    empty = regulator.point(0.0, 680.0, 0.0, soc=0.0)
    assert empty.limited and empty.P_ref == 0.0 and empty.P_unserved == pytest.approx(680.0)
    regulator.reset()
    discharging_full = regulator.point(0.0, 680.0, 0.0, soc=1.0)  # a full storage may still discharge
    assert not discharging_full.limited and discharging_full.P_ref == pytest.approx(-680.0)


def test_battery_energy_is_the_integral_of_the_power_with_its_efficiencies():
    battery = Battery(capacity=1000.0 * WH, eta_charge=0.9, eta_discharge=0.8, soc_min=0.2, soc_max=0.95,
                      soc_init=0.5)
    E0, h = battery.energy, 0.1
    for _ in range(1000):  # 100 s charging at 200 W
        assert battery.take(200.0, h) == 200.0
    assert battery.energy == pytest.approx(E0 + 0.9 * 200.0 * 100.0, rel=1e-12)
    E1 = battery.energy
    for _ in range(500):  # 50 s discharging at 400 W to the bus
        assert battery.take(-400.0, h) == -400.0
    assert battery.energy == pytest.approx(E1 - 400.0 * 50.0 / 0.8, rel=1e-12)
    assert battery.mass == pytest.approx(1000.0 / battery.specific_energy)


def test_battery_stops_exactly_at_its_soc_limits():
    battery = Battery(capacity=100.0 * WH, eta_charge=0.95, eta_discharge=0.95, soc_min=0.3, soc_max=0.9,
                      soc_init=0.89)
    taken = [battery.take(5000.0, 1.0) for _ in range(5)]
    assert battery.soc == pytest.approx(0.9, rel=1e-15)
    assert taken[0] == pytest.approx(0.01 * 100.0 * WH / 0.95) and taken[1:] == [0.0] * 4
    assert battery.usable == pytest.approx(1.0)
    for _ in range(200):
        battery.take(-5000.0, 1.0)
    assert battery.soc == pytest.approx(0.3, rel=1e-12) and battery.usable == pytest.approx(0.0, abs=1e-12)
    assert battery.take(-1.0, 1.0) == 0.0
    with pytest.raises(ParameterError, match="SOC_init"):
        Battery(capacity=WH, soc_init=0.1)
    with pytest.raises(ParameterError, match="eta_charge"):
        Battery(capacity=WH, eta_charge=0.0)
