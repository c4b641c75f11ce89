"""Study files, Monte-Carlo dispersions and campaigns (vscmg/campaigns/study.py, vscmg/campaigns/campaign.py)."""

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vscmg.campaigns.campaign import Campaign
from vscmg.campaigns.study import builtin_studies, expand, load_study
from vscmg.errors import CampaignError, StudyError

SHORT = """
name = "short"
description = "two short variants"
[base]
parameters = "regulation-controller1"
stop = {stop}
[[variant]]
name = "baseline"
[[variant]]
name = "k350"
label = "k = 350"
set = {{ "Controller.k" = 350.0 }}
{extra}
[[figure]]
name = "response"
title = "response"
signals = ["Controller.beta_err[0..3]"]
"""

MC = """
name = "mc"
description = "a small campaign"
per_run_figures = false
[base]
parameters = "regulation-controller1"
stop = 2.0
[montecarlo]
runs = {runs}
seed = {seed}
[[montecarlo.disperse]]
parameter = "Plant.I_sc[1,1]"
distribution = "truncated_normal"
relative = 0.1
low = 14000.0
high = 16000.0
[[montecarlo.disperse]]
parameter = "Plant.I_Ws"
distribution = "uniform"
relative = 0.05
[[montecarlo.disperse]]
parameter = "Plant.beta_init"
distribution = "unit_quaternion"
[[montecarlo.disperse]]
parameter = "Sensors.seed"
distribution = "seed"
"""


def study_file(tmp_path, text, name="study.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.slow
def test_every_builtin_study_loads_and_expands(system_ssp, tmp_path):
    names = set(builtin_studies())  # every file of vscmg/studies; among them the thesis' batteries
    assert {"controller-comparison", "control-parameters", "system-parameters", "integration", "actuators",
            "three-actuators", "monte-carlo-regulation"} <= names
    for name in names - {"three-actuators"}:  # that one needs the 3-unit system (built by the CLI)
        campaign = Campaign(load_study(name), system_ssp, tmp_path / name)
        assert campaign.records and len({r.hash for r in campaign.records}) == len(campaign.records)
    assert [f.kind for f in load_study("integration").figures] == ["overlay", "work-precision"]
    mc = Campaign(load_study("monte-carlo-regulation"), system_ssp, tmp_path / "mc")
    assert len(mc.records) >= 100
    system = {r.spec.name: r.spec.overrides for r in Campaign(load_study("system-parameters"), system_ssp,
                                                               tmp_path / "sys").records}
    assert float(system["platform-x1.5"]["spacecraft.I_sc[1,1]"]) == pytest.approx(1.5 * 15053.0)  # set once
    assert system["spin1-x2"] == {"spacecraft.I_Ws[1]": repr(1.4)}


DISPERSE = '[montecarlo]\nruns = 3\n[[montecarlo.disperse]]\nparameter = "Plant.I_sc"\n'
BAD_STUDY_FILES = [  # (file text, what the one line must say)
    ('name = "x"\nbogus = 1\n', "unknown entry 'bogus' (known: name, description"),
    ('[base]\nstpo = 10.0\n', "[base]: unknown entry 'stpo' (did you mean 'stop'?)"),
    ('[montecarlo]\nruns = 2\nsede = 1\n', "[montecarlo]: unknown entry 'sede' (did you mean 'seed'?)"),
    (DISPERSE + 'distribution = "normal"\nrelativ = 0.1\n', "unknown entry 'relativ' (did you mean 'relative'?)"),
    ('metrics = "wall_time_s"\n', "metrics: must be an array of strings; got 'wall_time_s'"),
    ('metrics = []\n', "metrics: must name at least one metric"),
    ('per_run_figures = "no"\n', "per_run_figures: must be true or false; got 'no'"),
    ('[montecarlo]\nruns = 2\nseed = 1.7\n', "[montecarlo] seed: must be an integer >= 0; got 1.7"),
    ('[montecarlo]\nruns = 2\nseed = "abc"\n', "[montecarlo] seed: must be an integer >= 0; got 'abc'"),
    (DISPERSE + 'distribution = "normal"\nstd = -100.0\n', "std: must be a number > 0; got -100.0"),
    ('[variant]\nname = "a"\n', "variant: must be an array of tables, written [[variant]] (one per entry)"),
    ('[base]\nunits = "three"\n', "[base] units: must be an integer >= 3 (the number of VSCMG units); got 'three'"),
    ('[base]\nunits = 0\n', "[base] units: must be an integer >= 3 (the number of VSCMG units); got 0"),
    ('[base]\nstop = -5.0\n', "[base] stop: must be a number > 0"),
    ('[base]\nset = { "Controller.k" = [1, 2] }\n', "'Controller.k': must be a number, a boolean or a string"),
    ('[base]\nset = { "k" = 1.0 }\n', "'k' is not a Component.variable name"),
    ('[montecarlo]\nruns = 1000000000\n', "[montecarlo] runs: must be an integer from 1 to 100000"),
    ('[montecarlo]\nruns = 60000\n[[variant]]\nname = "a"\n[[variant]]\nname = "b"\n',
     "60000 runs x 2 variants is more than 100000 runs"),
    ('[montecarlo]\nseed = 1\n', "[montecarlo] needs 'runs'"),
    ('name = "../../../../x"\n', "name: must be a name of letters, digits and _.+-"),
    ('name = ".."\n', "name: must be a name of letters, digits and _.+-"),
    ('[[variant]]\nname = "a"\n[[variant]]\nname = "a"\n', "variant name 'a' is used twice"),
    ('[[variant]]\nname = "a b"\n', "[[variant]] 1 name: must be a name of letters"),
    ('[[variant]]\nlabel = "x"\n', "[[variant]] 1 needs a name"),
    (DISPERSE + 'distribution = "cauchy"\n', "distribution: must be one of normal, uniform"),
    (DISPERSE + 'distribution = "normal"\n', "normal needs 'relative' or 'std'"),
    (DISPERSE + 'distribution = "seed"\nstd = 1.0\n', "seed takes no std"),
    (DISPERSE + 'distribution = "uniform"\nlow = 2.0\nhigh = 1.0\n', "low must be below high"),
    ('[montecarlo]\nruns = 0\n', "runs: must be an integer from 1 to 100000; got 0"),
    ('[[figure]]\nname = "f"\nkind = "pie"\n', "kind: must be one of overlay, work-precision"),
    ('[[figure]]\nname = "f"\n', "[[figure]] 1 needs 'signals'"),
    ('outputs = ["npz", "pdf"]\n', "outputs: must be an array of npz, mat, csv, figures"),
    ('outputs = ["npz"]\nper_run_figures = true\n', "give 'outputs' or 'per_run_figures', not both"),
    ('outputs = ["csv"]\n[[figure]]\nname = "f"\nsignals = ["Plant.omega[1]"]\n',
     "the overlay figure 'f' is drawn from each run's results.npz; add \"npz\" to outputs"),
    ('name = \n', "study file"),
]


@pytest.mark.parametrize("text, words", BAD_STUDY_FILES)
def test_bad_study_files_name_the_file_and_the_entry(tmp_path, text, words):
    path = study_file(tmp_path, text)
    with pytest.raises(StudyError, match=re.escape(words)) as info:
        load_study(path)
    assert str(path) in str(info.value)
    with pytest.raises(StudyError, match="built-in studies are"):
        load_study(tmp_path / "missing.toml")


def expanded(tmp_path, runs, seed, base=None):
    base = base or {"regulation-controller1": {"Plant.I_sc[1,1]": "15053.0",
                                               **{f"Plant.I_Ws[{j}]": "0.7" for j in range(1, 5)}}}
    return expand(load_study(study_file(tmp_path, MC.format(runs=runs, seed=seed), f"mc{runs}{seed}.toml")), base)


def test_monte_carlo_is_reproducible_and_run_i_does_not_depend_on_n(tmp_path):
    a, b, c = expanded(tmp_path, 5, 1), expanded(tmp_path, 5, 1), expanded(tmp_path, 3, 1)
    assert [r.overrides for r in a] == [r.overrides for r in b]
    assert [r.overrides for r in a[:3]] == [r.overrides for r in c]
    other = expanded(tmp_path, 5, 2)
    assert all(x.overrides != y.overrides for x, y in zip(a, other, strict=True))
    many = expanded(tmp_path, 200, 3)
    inertia = np.array([float(r.overrides["Plant.I_sc[1,1]"]) for r in many])
    assert np.all((inertia >= 14000.0) & (inertia <= 16000.0))
    spin = np.array([[float(r.overrides[f"Plant.I_Ws[{j}]"]) for j in range(1, 5)] for r in many])
    assert np.all(np.abs(spin / 0.7 - 1.0) <= 0.05) and np.std(spin) > 0.01
    q = np.array([[float(r.overrides[f"Plant.beta_init[{i}]"]) for i in range(4)] for r in many])
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    assert abs(q.mean(axis=0)).max() < 0.15  # no preferred attitude
    assert len({r.overrides["Sensors.seed"] for r in many}) == 200


@pytest.mark.slow
def test_campaign_runs_resumes_and_reruns_what_changed(system_ssp, tmp_path):
    out = tmp_path / "out"
    study = load_study(study_file(tmp_path, SHORT.format(stop=3.0, extra="")))
    records = Campaign(study, system_ssp, out).run(workers=2)
    assert [r.status for r in records] == ["done", "done"]
    for name in ("baseline", "k350"):
        run = out / "runs" / name
        assert {"results.npz", "results.csv", "summary.json", "run.json", "response.png"} <= {p.name for p in
                                                                                               run.iterdir()}
    rows = (out / "summary.csv").read_text().splitlines()
    # a column per parameter the study sets (empty where a run keeps the set's value), then the metrics
    assert rows[0].startswith("run,variant,status,overrides,Controller.k,attitude_error_final_deg,settling_time_s")
    assert rows[1].startswith("baseline,baseline,done,,,")
    assert rows[2].startswith("k350,k350,done,Controller.k=350.0,350.0,")
    assert (out / "response.png").is_file() and "| k350 (done) |" in (out / "summary.md").read_text()
    stamp = (out / "runs" / "baseline" / "results.npz").stat().st_mtime_ns
    again = Campaign(study, system_ssp, out).run(workers=2)
    assert [r.status for r in again] == ["skipped", "skipped"]
    assert (out / "runs" / "baseline" / "results.npz").stat().st_mtime_ns == stamp
    changed = load_study(study_file(tmp_path, SHORT.format(stop=3.0, extra="").replace("350.0", "300.0"), "b.toml"))
    third = Campaign(changed, system_ssp, out).run(workers=1)
    assert [r.status for r in third] == ["skipped", "done"]


@pytest.mark.slow
def test_a_failing_run_is_recorded_and_the_campaign_goes_on(system_ssp, tmp_path):
    # set up and initialised fine (a bad value would stop the study first: test_bad_study), it
    # diverges in its second step under a 1e308 N m sinusoidal torque
    extra = ('[[variant]]\nname = "broken"\nset = { "Disturbance.model" = 3, "Disturbance.amplitude[1]" = 1e308, '
             '"Disturbance.frequency[1]" = 1.0 }\n')
    study = load_study(study_file(tmp_path, SHORT.format(stop=2.0, extra=extra)))
    records = Campaign(study, system_ssp, tmp_path / "out").run(workers=2)
    status = {r.spec.name: r for r in records}
    assert status["baseline"].status == status["k350"].status == "done"
    assert status["broken"].status == "failed" and "non-finite" in status["broken"].error
    info = json.loads((tmp_path / "out" / "runs" / "broken" / "run.json").read_text()) if (
        tmp_path / "out" / "runs" / "broken" / "run.json").exists() else None
    assert info is not None and info["status"] == "failed"
    assert "broken,broken,failed" in (tmp_path / "out" / "summary.csv").read_text()


@pytest.mark.slow
def test_worst_run_rerun_command_reproduces_it(system_ssp, tmp_path):
    text = MC.format(runs=4, seed=5).replace('[[montecarlo.disperse]]\nparameter = "Sensors.seed"\n'
                                             'distribution = "seed"\n', "")
    campaign = Campaign(load_study(study_file(tmp_path, text)), system_ssp, tmp_path / "out")
    campaign.run(workers=2)
    worst = campaign.worst()[0]
    command = json.loads((campaign.run_dir(worst) / "run.json").read_text())["rerun"]
    assert command.startswith("vscmg run ")
    args = [sys.executable, "-m", "vscmg", *__import__("shlex").split(command)[1:], "--no-plots", "--quiet"]
    subprocess.run(args, check=True, cwd=tmp_path, capture_output=True)
    again = json.loads((tmp_path / "out" / "rerun" / worst.spec.name / "summary.json").read_text())
    assert again["attitude_error_final_deg"] == pytest.approx(worst.summary["attitude_error_final_deg"], rel=1e-12)
    assert (tmp_path / "out" / "statistics.csv").read_text().startswith("metric,runs,mean,std,p5,p50,p95")
    settled, finished = campaign.settled()
    expected = sum(isinstance(r.summary.get("settling_time_s"), float) for r in campaign.records)
    assert finished == 4 and settled == expected
    assert (f"Settled to 0.1 deg within the run: {settled} of 4 finished runs ("
            in (tmp_path / "out" / "summary.md").read_text())
    campaign.figures()
    assert (tmp_path / "out" / "histograms.png").is_file()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def dask_cluster(tmp_path):
    """A real scheduler and two single-thread workers on 127.0.0.1, in their own folders."""
    dask = shutil.which("dask", path=os.path.dirname(sys.executable))
    if dask is None:
        pytest.skip("the 'dask' command is not installed")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = []
    env = {**os.environ}
    try:
        procs.append(subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                       "--no-dashboard", "--scheduler-file", str(tmp_path / "scheduler.json")],
                                      cwd=tmp_path, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, env=env))
        for k in range(2):
            home = tmp_path / f"worker{k}"
            home.mkdir()
            procs.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--no-dashboard",
                                           "--local-directory", str(home)], cwd=home, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL, env={**env, "TMPDIR": str(home)}))
        from distributed import Client

        deadline = time.time() + 60
        with Client(address, timeout="30s") as client:
            while len(client.scheduler_info()["workers"]) < 2:
                if time.time() > deadline:
                    pytest.fail("the two Dask workers did not start")
                time.sleep(0.2)
        yield address, [tmp_path / "worker0", tmp_path / "worker1"], tmp_path / "scheduler.json"
    finally:
        for p in reversed(procs):
            p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


@pytest.mark.slow
def test_campaign_on_a_dask_cluster_with_two_workers(system_ssp, tmp_path, dask_cluster):
    address, homes, scheduler_file = dask_cluster
    study = load_study(study_file(tmp_path, MC.format(runs=4, seed=9)))
    records = Campaign(study, system_ssp, tmp_path / "out").run(scheduler=address)
    assert [r.status for r in records] == ["done"] * 4
    for r in records:
        assert (tmp_path / "out" / "runs" / r.spec.name / "summary.json").is_file()  # a campaign keeps summaries
    # the SSP reached the workers as bytes: each worker that ran something holds its own copy
    copies = [p for home in homes for p in home.rglob("system.ssp")]
    assert copies and all(p.stat().st_size == Path(system_ssp).stat().st_size for p in copies)
    # the same cluster as a Client of the caller's (left open), and from the scheduler's file on the command line
    from distributed import Client

    with Client(address) as client:
        again = Campaign(study, system_ssp, tmp_path / "out-client").run(scheduler=client)
        assert [r.status for r in again] == ["done"] * 4 and client.status == "running"
        assert [r.summary["attitude_error_final_deg"] for r in again] == [r.summary["attitude_error_final_deg"]
                                                                          for r in records]
    done = subprocess.run([sys.executable, "-m", "vscmg", "study", str(study.source), "--ssp", str(system_ssp),
                           "--out", str(tmp_path / "out-file"), "--scheduler-file", str(scheduler_file)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"runs into {tmp_path / 'out-file'} on the scheduler of {scheduler_file}" in done.stderr
    assert "4 of 4 runs finished" in done.stderr


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_and_a_rerun_continues(system_ssp, tmp_path):
    text = SHORT.format(stop=40.0, extra="".join(f'[[variant]]\nname = "v{k}"\nset = {{ "Controller.k" = {30 + k}.0 }}'
                                                 f"\n" for k in range(4)))
    path = study_file(tmp_path, text)
    out = tmp_path / "out"
    args = [sys.executable, "-m", "vscmg", "study", str(path), "--ssp", str(system_ssp), "--out", str(out)]
    # its own process group, signalled as a whole, as a Ctrl-C in a terminal does (the workers too)
    proc = subprocess.Popen(args + ["--workers", "2"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    deadline = time.time() + 240
    while not list(out.glob("runs/*/run.json")):
        assert proc.poll() is None and time.time() < deadline
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "rerun the same command to continue" in err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err  # the workers ignore it
    finished = len(list(out.glob("runs/*/run.json")))
    assert 1 <= finished < 6
    done = subprocess.run(args + ["--quiet"], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert f"({finished} from an earlier run)" in done.stderr
    assert len(list(out.glob("runs/*/run.json"))) == 6


@pytest.mark.parametrize("args, words", [
    (["nosuch"], "no study 'nosuch'"),
    (["{mini}", "--ssp", "nosuch.ssp"], "'nosuch.ssp': no such SSP file"),
    (["{bad}"], "[base] parameters: 'nope' is not a parameter set"),
])
def test_study_command_errors_are_one_line_and_write_nothing(system_ssp, tmp_path, args, words):
    mini = study_file(tmp_path, SHORT.format(stop=1.0, extra=""), "mini.toml")
    bad = study_file(tmp_path, 'name = "x"\n[base]\nparameters = "nope"\n', "bad.toml")
    argv = [a.format(mini=mini, bad=bad) for a in args]
    if "--ssp" not in argv:
        argv += ["--ssp", str(system_ssp)]
    done = subprocess.run([sys.executable, "-m", "vscmg", "study", *argv, "--out", str(tmp_path / "out")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and words in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_a_table_a_run_reads_is_part_of_its_hash_and_travels_with_it(system_ssp, tmp_path):
    """Editing a table reruns what used it; the worker gets the table's bytes, not its path."""
    from vscmg.campaigns.campaign import execute_run

    table = tmp_path / "torque.csv"
    table.write_text("time,tau_d[1],tau_d[2],tau_d[3]\n0,0.01,0,0\n100,0.01,0,0\n")
    text = ('name = "tables"\nper_run_figures = false\n[base]\nstop = 1.0\n[[variant]]\nname = "plain"\n'
            f'[[variant]]\nname = "table"\nset = {{ "Disturbance.model" = 4, "Disturbance.table" = "{table}" }}\n')
    study = load_study(study_file(tmp_path, text))
    first = Campaign(study, system_ssp, tmp_path / "out")
    hashes = {r.spec.name: r.hash for r in first.records}
    shipped = {r.spec.name: first.data_files(r.spec) for r in first.records}
    assert shipped == {"plain": {}, "table": {"Disturbance.table": table}}
    spec = next(r.spec for r in first.records if r.spec.name == "table")
    moved = tmp_path / "elsewhere.csv"  # the worker sees bytes: the client's path need not exist there
    table.rename(moved)
    data = moved.read_bytes()
    outcome = execute_run(spec, (first._digest(system_ssp), system_ssp.read_bytes()), {}, ("npz",),
                          {"Disturbance.table": ("torque.csv", __import__("hashlib").sha256(data).hexdigest(), data)})
    assert outcome["error"] is None and outcome["summary"]["completed"]
    moved.rename(table)
    table.write_text("time,tau_d[1],tau_d[2],tau_d[3]\n0,0.02,0,0\n100,0.02,0,0\n")
    again = {r.spec.name: r.hash for r in Campaign(study, system_ssp, tmp_path / "out").records}
    assert again["plain"] == hashes["plain"] and again["table"] != hashes["table"]


@pytest.mark.slow
def test_each_run_keeps_what_the_study_asks_for(system_ssp, tmp_path):
    """outputs: every file by default, the summary alone for a Monte-Carlo campaign, or a choice."""
    chosen = load_study(study_file(tmp_path, 'name = "pick"\noutputs = ["npz"]\n[base]\nstop = 1.0\n', "pick.toml"))
    Campaign(chosen, system_ssp, tmp_path / "pick").run(workers=1)
    assert sorted(p.name for p in (tmp_path / "pick" / "runs" / "baseline").iterdir()) == [
        "results.npz", "run.json", "summary.json"]
    mc = load_study(study_file(tmp_path, MC.format(runs=2, seed=1).replace("per_run_figures = false\n", ""), "m.toml"))
    assert mc.outputs == ()
    campaign = Campaign(mc, system_ssp, tmp_path / "mc")
    campaign.run(workers=1)
    for rec in campaign.records:
        assert sorted(p.name for p in campaign.run_dir(rec).iterdir()) == ["run.json", "summary.json"]
    assert (tmp_path / "mc" / "histograms.png").is_file()  # from the summaries
    assert load_study(study_file(tmp_path, 'name = "all"\n', "all.toml")).outputs == ("npz", "mat", "csv", "figures")


@pytest.mark.parametrize("successes, trials", [(0, 10), (10, 10), (27, 28), (95, 100), (3, 7)])
def test_the_settled_fraction_interval_is_the_exact_binomial_one(successes, trials):
    """At the lower end, `successes` or more happen with probability 2.5 %; at the upper end,
    `successes` or fewer (summed binomial terms, independent of the beta quantiles used)."""
    from math import comb

    from vscmg.results.metrics import fraction_interval

    def at_least(k, p):
        return sum(comb(trials, i) * p**i * (1 - p) ** (trials - i) for i in range(k, trials + 1))

    low, high = fraction_interval(successes, trials)
    assert 0.0 <= low <= successes / trials <= high <= 1.0
    if successes > 0:
        assert at_least(successes, low) == pytest.approx(0.025, rel=1e-6)
    else:
        assert low == 0.0
    if successes < trials:
        assert 1.0 - at_least(successes + 1, high) == pytest.approx(0.025, rel=1e-6)
    else:
        assert high == 1.0
    with pytest.raises(ValueError, match="fraction_interval"):
        fraction_interval(trials + 1, trials)


def test_a_campaign_run_has_a_step_timeout_unless_the_study_sets_one(system_ssp, tmp_path, monkeypatch):
    """A hung FMU in a study without step_timeout held its worker for ever; every run now gets the
    default (DEFAULT_STEP_TIMEOUT), and a study's own value wins."""
    from vscmg.campaigns import campaign, worker
    from vscmg.cosim import service

    seen = []
    real = service.simulate
    monkeypatch.setattr(service, "simulate", lambda *a, step_timeout=None, **k: seen.append(step_timeout) or
                        real(*a, step_timeout=step_timeout, **k))
    for extra, expected in (("", worker.DEFAULT_STEP_TIMEOUT), ("step_timeout = 7.5\n", 7.5)):
        text = f'name = "timeouts"\nper_run_figures = false\n[base]\nstop = 0.2\n{extra}'
        spec = campaign.Campaign(load_study(study_file(tmp_path, text)), system_ssp, tmp_path / "out").records[0].spec
        outcome = worker.execute_run(spec, (campaign.file_digest(system_ssp), system_ssp.read_bytes()), {}, ("npz",))
        assert outcome["error"] is None and seen[-1] == expected
    assert worker.DEFAULT_STEP_TIMEOUT == 300.0


def test_an_empty_replace_in_a_variant_means_no_replacement(tmp_path):
    """replace = {} in a variant kept the base's replacement; it now runs the system's own FMU,
    and a variant's non-empty table still adds to the base's."""
    fmu = tmp_path / "Sensors.fmu"
    fmu.write_bytes(b"PK")
    text = (f'name = "swaps"\n[base]\nstop = 1.0\nreplace = {{ "Sensors" = "{fmu}" }}\n'
            '[[variant]]\nname = "own"\nreplace = {}\n'
            f'[[variant]]\nname = "both"\nreplace = {{ "Disturbance" = "{fmu}" }}\n'
            '[[variant]]\nname = "base"\n')
    specs = {s.variant: s for s in expand(load_study(study_file(tmp_path, text)), {None: {}})}
    assert specs["own"].replace == {}
    assert set(specs["both"].replace) == {"Sensors", "Disturbance"} and set(specs["base"].replace) == {"Sensors"}


def test_a_study_gives_its_runs_rates_and_a_mode(system_ssp, tmp_path):
    """rates and mode in [base] or a variant reach the run (and its hash only when given: runs made
    before they existed keep theirs)."""
    from vscmg.campaigns import campaign, worker

    text = ('name = "rated"\nper_run_figures = false\n[base]\nstop = 1.0\n[[variant]]\nname = "plain"\n'
            '[[variant]]\nname = "slow"\nrates = { Controller = 0.5 }\n'
            '[[variant]]\nname = "jacobi"\nmode = "jacobi"\n')
    records = {r.spec.name: r for r in campaign.Campaign(load_study(study_file(tmp_path, text)), system_ssp,
                                                         tmp_path / "out").records}
    assert records["slow"].spec.rates == {"Controller": 0.5} and records["jacobi"].spec.mode == "jacobi"
    assert records["plain"].spec.rates == {} and records["plain"].spec.mode is None
    ssp = (campaign.file_digest(system_ssp), system_ssp.read_bytes())
    summaries = {name: worker.execute_run(records[name].spec, ssp, {}, ())["summary"] for name in records}
    assert summaries["slow"]["mode"] == "multirate" and summaries["slow"]["rates"] == {"Controller": 0.5}
    assert summaries["jacobi"]["mode"] == "jacobi" and summaries["plain"]["mode"] == "propagate"
    assert len({r.hash for r in records.values()}) == 3


def test_a_killed_campaigns_scratch_is_removed_by_the_next(system_ssp, tmp_path):
    from vscmg.campaigns import campaign

    text = 'name = "scratch"\nper_run_figures = false\n[base]\nstop = 1.0\n'
    c = campaign.Campaign(load_study(study_file(tmp_path, text)), system_ssp, tmp_path / "out")
    stale = tmp_path / "out" / campaign.RUNS_DIR / ".vscmg-run-abc123"
    (stale / "part").mkdir(parents=True)
    kept = tmp_path / "out" / campaign.RUNS_DIR / "baseline"
    kept.mkdir()
    c._remove_stale_scratch()
    assert not stale.exists() and kept.is_dir()


def test_a_study_from_a_dict_is_checked_like_a_file():
    study = load_study({"name": "gains", "base": {"stop": 1.0},
                        "variant": [{"name": f"k{k}", "set": {"Controller.k": k}} for k in (300, 350)]})
    assert study.name == "gains" and [v["name"] for v in study.variants] == ["k300", "k350"]
    with pytest.raises(StudyError, match=r"\[\[variant\]\] 1: unknown entry 'nam' \(did you mean 'name'\?\)"):
        load_study({"variant": [{"nam": "x"}]})
    with pytest.raises(StudyError, match="load_study takes a built-in study's name, a study file or a dict"):
        load_study(5)


@pytest.mark.parametrize("args, kwargs, words", [
    (("system.ssp", 5, "out"), {}, "Campaign: ssp must be a path (str or pathlib.Path); got int 5"),
    (("system.ssp", "system.ssp", None), {}, "Campaign: out must be a path"),
])
def test_a_campaign_given_the_wrong_types_says_which_argument(system_ssp, tmp_path, args, kwargs, words):
    study = {"name": "t", "base": {"stop": 0.5}}
    with pytest.raises(CampaignError, match=re.escape(words)):
        Campaign(study, *args[1:], **kwargs)
    campaign = Campaign(study, system_ssp, tmp_path / "out")
    for workers in ("two", 0, True):
        with pytest.raises(CampaignError, match="Campaign.run: workers must be a whole number >= 1 or None"):
            campaign.run(workers=workers)
    assert not (tmp_path / "out").exists()
