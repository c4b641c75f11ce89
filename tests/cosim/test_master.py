"""The co-simulation master on the workbench's system.ssp."""

import numpy as np
import pytest

from vscmg.core.closed_loop import simulate_closed_loop
from vscmg.core.control import ControlGains
from vscmg.core.reference import PowerProfile
from vscmg.core.scenarios import Table51
from vscmg.core.steering import SteeringGains
from vscmg.cosim.master import Master, SimulationError
from vscmg.cosim.schedule import check_cycles
from vscmg.cosim.service import run
from vscmg.errors import AlgebraicLoopError, ConfigurationError
from vscmg.results.files import attitude_error_deg, summarize
from vscmg.system import build as build_fmus

KINKS = PowerProfile.default().times


@pytest.mark.slow
@pytest.mark.parametrize("law", [1, 2])
def test_regulation_acceptance(regulation_runs, law):
    result = regulation_runs[law]
    t = result["time"]
    err = attitude_error_deg(result.data)
    assert err[0] == pytest.approx(120.0)  # beta(0) = [.5,.5,.5,.5] is a 120 deg rotation from [1,0,0,0]
    assert err[t >= 400].max() < 0.1
    # Power: P_W(t_k) is the power over [t_{k-1}, t_k] with the commands computed for P_ref(t_{k-1}).
    P_W, P_ref = result["Plant.P_W"], result["Reference.P_ref"]
    assert np.max(np.abs(P_W[1:] - P_ref[:-1])) < 1.0
    # The same-time difference adds only the zero-order-hold lag: slope of the profile times h.
    slope = np.abs(np.diff(P_ref)) / 0.1
    assert np.all(np.abs(P_W[1:] - P_ref[1:]) <= slope * 0.1 + 1.0)
    H = result.vector("Plant", "H_N", range(1, 4))
    assert np.max(np.linalg.norm(H - H[0], axis=1)) / np.linalg.norm(H[0]) <= 1e-10
    summary = summarize(result)
    assert summary["completed"] and summary["momentum_drift_rel"] <= 1e-10
    assert summary["power_tracking_error_max_W"] < 1.0
    assert summary["settling_time_s"] < 400.0


def test_controllers_agree_in_regulation(regulation_runs):
    """The laws give the same tau_r in regulation (docs/model.md §7), so the runs coincide."""
    a, b = regulation_runs[1], regulation_runs[2]
    np.testing.assert_allclose(a.vector("Controller", "tau_r", (1, 2, 3)),
                               b.vector("Controller", "tau_r", (1, 2, 3)), atol=1e-8)


@pytest.mark.slow
def test_master_equals_the_core_loop_in_one_process(regulation_runs):
    t51 = Table51()
    ref = __import__("vscmg.core.reference", fromlist=["x"]).ConstantAttitudeReference(t51.beta_r, np.zeros(3))
    core = simulate_closed_loop(t51.spacecraft, ControlGains(t51.K, t51.k, 1), SteeringGains(),
                                t51.initial.vector(), ref, PowerProfile.default(), 1000.0, 0.1)
    fmu = regulation_runs[1]
    names = ([f"beta[{i}]" for i in range(4)] + [f"omega[{i}]" for i in (1, 2, 3)]
             + [f"{v}[{j}]" for v in ("gamma", "gamma_dot", "Omega") for j in range(1, 5)])
    states = np.column_stack([fmu[f"Plant.{n}"] for n in names])
    np.testing.assert_allclose(states, core.state, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(fmu.vector("Controller", "tau_r", (1, 2, 3)), core.tau_r, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(fmu.vector("Controller", "Omega_dot_c", range(1, 5)), core.Omega_dot_c,
                               rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fmu["Plant.P_W"], core.P_W, rtol=1e-9, atol=1e-9)


def test_time_grid_is_exact_and_the_output_interval_thins_it(system_ssp):
    result = run(system_ssp, stop=3.0, step=0.1)
    np.testing.assert_array_equal(result["time"], 0.1 * np.arange(31))
    thin = run(system_ssp, stop=3.0, step=0.1, output_interval=0.5)
    np.testing.assert_array_equal(thin["time"], 0.5 * np.arange(7))
    np.testing.assert_array_equal(thin["Plant.omega[2]"], result["Plant.omega[2]"][::5])


@pytest.mark.slow
def test_jacobi_mode_against_fmpy_simulate_ssp(system_ssp):
    """fmpy's simulate_ssp is a Jacobi master too; its differences from ours are explained here.

    1. fmpy labels each row with the time at the *start* of the step but records the outputs read
       after it, so its row k holds t_{k+1} values (P_ref of row k is the profile at t_{k+1}).
    2. fmpy starts every connection at 0: the Controller sees no attitude (inputs_valid = 0) for
       two steps, so its commands reach the plant three steps later than ours, which start from
       consistent inputs (feedthrough propagated once at t0).  With the spacecraft at rest
       meanwhile, its trajectory is ours shifted by 3 rows, up to the effect of the power profile
       being sampled 3 steps apart (tests/interop/test_python_hosts.py compares every set).
    3. fmpy accumulates time (t += h) where we use t0 + k h.
    """
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssv

    stop = 200.0
    ps = read_ssv(str(system_ssp), resource="resources/regulation-controller1.ssv")
    theirs = simulate_ssp(str(system_ssp), stop_time=stop, step_size=0.1, parameter_set=ps)
    ours = run(system_ssp, stop=stop, step=0.1, mode="jacobi")
    profile = PowerProfile.default()
    k = np.arange(len(theirs) - 1)
    np.testing.assert_allclose(theirs["Reference.P_ref"][:-1], [profile(0.1 * (i + 1)) for i in k], atol=1e-9)
    np.testing.assert_allclose(ours["Reference.P_ref"], [profile(t) for t in ours["time"]], atol=1e-9)
    np.testing.assert_array_equal(theirs["Controller.inputs_valid"][:3], [0, 0, 1])
    assert np.all(ours["Controller.inputs_valid"] == 1)
    assert np.any(theirs["time"] != 0.1 * np.arange(len(theirs)))  # accumulated round-off
    np.testing.assert_array_equal(ours["time"], 0.1 * np.arange(len(ours["time"])))
    m = len(ours["time"]) - 4
    for name, tol in (("Plant.omega[1]", 1e-5), ("Plant.omega[3]", 1e-5), ("Plant.beta[0]", 1e-5),
                      ("Plant.gamma[2]", 1e-3)):
        np.testing.assert_allclose(theirs[name][3:3 + m], ours[name][:m], atol=tol, err_msg=name)
    # and Jacobi differs from propagation by the extra delay per feedthrough block
    prop = run(system_ssp, stop=stop, step=0.1)
    assert np.max(np.abs(prop["Plant.omega[1]"] - ours["Plant.omega[1]"])) > 1e-5


def test_replacing_a_component_by_a_second_build_gives_identical_results(system_ssp, tmp_path):
    second = build_fmus.build_all(tmp_path, n=4, models=["Sensors"], quiet=True)["Sensors"]
    a = run(system_ssp, stop=20.0)
    b = run(system_ssp, stop=20.0, replace={"Sensors": second})
    assert b.meta["components"]["Sensors"] == str(second)
    for name in a.columns:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_incompatible_replacement_fails_before_the_run(system_ssp, fmus, fmus3):
    with pytest.raises(ConfigurationError, match=r"--replace Sensors=.*Disturbance.fmu: incompatible with "
                                                 r"component Sensors: missing (output|input) "):
        Master(system_ssp, replace={"Sensors": fmus["Disturbance"]})
    with pytest.raises(ConfigurationError, match=r"incompatible with component Plant: missing .*gamma\[4\]"):
        Master(system_ssp, replace={"Plant": fmus3["Plant"]})
    with pytest.raises(ConfigurationError, match="no component 'Sensor'"):
        Master(system_ssp, replace={"Sensor": fmus["Sensors"]})
    with pytest.raises(ConfigurationError, match="file not found"):
        Master(system_ssp, replace={"Sensors": "nope.fmu"})


@pytest.mark.parametrize(
    "kwargs, pattern",
    [
        (dict(parameter_set="tracking-controller9"), r"no parameter set 'tracking-controller9' \(available: "
                                                     r"actuators-dc, actuators-gain, hardware-realistic, "
                                                     r"ipacs-battery, ipacs-orbit, regulation-controller1, .*\)"),
        (dict(overrides={"Controller.kk": "1"}), r"--set 'Controller.kk': Controller has no variable 'kk'"),
        (dict(overrides={"Controler.k": "1"}), r"no component 'Controler'"),
        (dict(overrides={"Plant.omega[1]": "1"}), r"Plant.omega\[1\] is an output, not a parameter"),
        (dict(overrides={"Controller.law": "1.5"}), r"'1.5' is not a valid Integer value"),
        (dict(overrides={"Controller.k": "abc"}), r"'abc' is not a valid Real value"),
    ],
)
def test_bad_configuration_is_reported_before_anything_runs(system_ssp, kwargs, pattern):
    with pytest.raises(ConfigurationError, match=pattern):
        Master(system_ssp, **kwargs)


@pytest.mark.parametrize(
    "kwargs, pattern",
    [(dict(step=-0.1), "step must be positive"), (dict(step=0.0), "step must be positive"),
     (dict(stop_time=-5.0), "must be after the start time"), (dict(stop_time=1.05, step=0.1), "whole number"),
     (dict(stop_time=1.0, output_interval=0.15), "multiple of the step"), (dict(mode="gauss"), "mode")],
)
def test_bad_experiment_settings(system_ssp, kwargs, pattern):
    with pytest.raises(ConfigurationError, match=pattern):
        Master(system_ssp).run(**kwargs)


def test_overrides_take_effect(system_ssp):
    base = run(system_ssp, stop=10.0)
    stiff = run(system_ssp, stop=10.0, set=["Controller.k=350", "Controller.K[1,1]=1400"])
    assert stiff.meta["parameters"]["Controller.k"] == 350.0
    assert not np.allclose(base["Controller.tau_r[1]"][1:], stiff["Controller.tau_r[1]"][1:])


def test_an_fmu_failure_stops_the_run_and_keeps_the_results(system_ssp):
    huge = ["Disturbance.model=sinusoidal", "Disturbance.amplitude[1]=1e300", "Disturbance.frequency[1]=1"]
    with pytest.raises(SimulationError) as info:
        run(system_ssp, stop=10.0, set=huge)
    message = str(info.value)
    assert message.startswith("Plant: fmi2DoStep failed at t = 0.1 s")
    assert "non-finite" in message
    partial = info.value.result
    assert not partial.meta["completed"] and partial.meta["error"] == message
    np.testing.assert_array_equal(partial["time"], [0.0, 0.1])


def test_algebraic_loops_are_reported_with_their_variables():
    deps = {("A", "y"): {("B", "z")}, ("B", "z"): {("A", "y")}, ("C", "w"): set()}
    with pytest.raises(AlgebraicLoopError, match=r"algebraic loop through A, B: .*A\.y.*B\.z"):
        check_cycles(deps)
    check_cycles({("A", "y"): {("B", "z")}, ("B", "z"): set()})  # a chain is fine


def test_a_master_runs_once(system_ssp):
    master = Master(system_ssp)
    master.run(stop_time=0.5)
    with pytest.raises(ConfigurationError, match="runs once"):
        master.run(stop_time=0.5)


def test_an_attached_observer_sees_every_point_and_reports_into_the_meta(system_ssp):
    """The metrics are an observer: another one sees the same points (recorded or not)."""
    class Counter:
        def __init__(self, columns, step, lag, roles):
            self.columns, self.points = columns, 0
            assert step == 0.1 and roles.power_command == "Reference.P_ref" and roles.plant == "Plant"

        def update_rows(self, rows):
            self.points += len(rows)

        def summary(self):
            return {"points": self.points, "columns": len(self.columns)}, ["counted"]

    result = Master(system_ssp, observer=Counter).run(stop_time=2.0, output_interval=1.0)
    assert len(result.data) == 3 and result.meta["metrics"]["points"] == 21
    assert result.meta["metrics"]["columns"] == len(result.columns) and result.meta["warnings"] == ["counted"]


def test_the_python_api_says_what_it_takes(system_ssp):
    """A tuple of assignments works like the list; other types, and summarize of something that is
    not a Result, are one clear error naming what was given."""
    from vscmg.errors import ConfigurationError
    from vscmg.results.files import summarize

    result = run(system_ssp, stop=0.2, set=("Controller.k=350",), supervised=False)
    assert result.meta["parameters"]["Controller.k"] == 350.0
    with pytest.raises(ConfigurationError, match=r"set= takes a mapping .* got int 5"):
        run(system_ssp, stop=0.2, set=5)
    with pytest.raises(TypeError, match="summarize takes the Result of a run .* got dict"):
        summarize({"time": [0.0]})
    for kwargs, words in ((dict(ssp=5), r"ssp= takes the path of an SSP archive, got int 5"),
                          (dict(replace=["x"]), r"replace= takes a mapping .* got list \['x'\]"),
                          (dict(rates=[1]), r"rates= takes a mapping .* got list \[1\]")):
        with pytest.raises(ConfigurationError, match=words):
            run(**{"ssp": system_ssp, "stop": 0.2, **kwargs})
    with pytest.raises(ConfigurationError, match="--replace Controller=nothere.fmu: file not found"):
        run(system_ssp, stop=0.2, replace=["Controller=nothere.fmu"])  # strings, as on the command line


@pytest.mark.parametrize("supervised", [False, True])
def test_a_python_run_larger_than_memory_is_refused_before_it_starts(system_ssp, supervised):
    """Supervised, the spool was only held to the disk's free space and then read into memory whole."""
    import time

    from vscmg.cosim.service import run
    from vscmg.errors import ConfigurationError

    started = time.monotonic()
    with pytest.raises(ConfigurationError, match=r"the run would record 30000001 rows x \d+ columns = [\d.]+ GiB, "
                                                 r"more than the 8 GiB kept in memory"):
        run(system_ssp, stop=3e6, supervised=supervised)
    assert time.monotonic() - started < 30.0  # refused at the start, not after hours of stepping
