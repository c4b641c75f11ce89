#!/usr/bin/env python3
"""Benchmark: this tree against a reference commit, side by side, as whole processes (issues 11, 21).

It checks the reference commit out into a temporary git worktree, builds its FMUs there, and then
runs, alternating between the two trees so that both meet the same machine:

* the default ``vscmg run`` (1000 s regulation, h = 0.1 s): whole process (wall and CPU, the
  helper and supervised child processes included), also with ``--no-plots``; simulation (the
  master's wall time) per communication step, with and without its start-up (the FMUs'
  instantiation and initialisation, timed by a 1-step run), time per FMU, peak memory;
* the one-orbit tracking run (``-p tracking-controller1 --stop 5927``, ``--orbit-repeat``): the same;
* fmpy's ``simulate_ssp`` and OMSimulator on each tree's ``system.ssp`` (default set, 1000 s,
  h = 0.1 s), whole processes, against that tree's default run (in the same repetitions);
* a campaign (``--campaign-runs`` Monte-Carlo runs of 1000 s regulation, controller gain k
  dispersed) with 1 and 2 local workers: runs per hour, the largest worker's peak memory and its
  growth over the second half of the campaign, bytes written per run;
* accuracy: this tree's trajectories against the reference's (beta and gamma [rad], Omega relative)
  and the inertial momentum drift of each.

Prints a Markdown table (and writes it to ``--out`` if given).  A measurement: nothing is asserted.

    python benchmarks/speed.py [--reference c68bf3b] [--repeat 3] [--orbit-repeat 0] [--campaign-runs 32]
                               [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ORBIT_STOP = 5927.0
FMPY_CODE = """
import sys
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssv
ps = read_ssv(sys.argv[1], resource="resources/" + sys.argv[2] + ".ssv")
simulate_ssp(sys.argv[1], stop_time=float(sys.argv[3]), step_size=0.1, parameter_set=ps)
"""
_CHILD_CPU = [0.0]
"""CPU seconds of the children waited for so far (RUSAGE_CHILDREN is one total per process)."""


@dataclass
class Tree:
    """A source tree whose ``vscmg`` runs with this interpreter (PYTHONPATH = the tree)."""

    label: str
    root: Path
    runs: dict[str, list[dict]] = field(default_factory=dict)

    def env(self) -> dict:
        # Python caches the tree's bytecode, as in a user's checkout (a warm-up run writes it)
        env = {**os.environ, "PYTHONPATH": str(self.root)}
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        return env

    def process(self, args: list[str], program: str | None = None, env: dict | None = None,
                sample: bool = False) -> dict:
        """Run ``python args`` (or ``program args``) in the tree; wall time [s], CPU time [s] (user +
        system, with every child it waited for) and peak memory [MB]; ``sample``: also the memory
        of each descendant process over time (``samples``: [(t, {pid: MB})])."""
        t0 = time.perf_counter()
        proc = subprocess.Popen([program or sys.executable, *args], cwd=self.root, env=env or self.env(),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        samples: list = []
        if sample:
            watcher = threading.Thread(target=_watch, args=(proc, samples, t0), daemon=True)
            watcher.start()
        out, err = proc.communicate()  # (reads both pipes: a chatty child never blocks)
        wall = time.perf_counter() - t0
        if sample:
            watcher.join()
        if proc.returncode != 0:
            raise RuntimeError(f"{self.label}: {' '.join(args)} failed ({proc.returncode}): {err.strip()[-2000:]}")
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)  # every child this benchmark waited for
        cpu = usage.ru_utime + usage.ru_stime - _CHILD_CPU[0]
        _CHILD_CPU[0] = usage.ru_utime + usage.ru_stime
        return {"whole_s": wall, "cpu_s": cpu, "peak_MB": usage.ru_maxrss / 1024.0, "stdout": out,
                "samples": samples}



    def vscmg_run(self, kind: str, out: Path, extra: list[str]) -> dict:
        shutil.rmtree(out, ignore_errors=True)
        record = self.process(["-m", "vscmg", "run", "--out", str(out), "--quiet", *extra])
        summary = json.loads((out / "summary.json").read_text())
        record["sim_s"] = summary["wall_time_s"]
        record["fmu_s"] = {name: share * summary["wall_time_s"] for name, share in summary["time_share"].items()}
        record["drift"] = summary.get("momentum_drift_rel")
        record["folder"] = out
        self.runs.setdefault(kind, []).append(record)
        return record


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (Linux /proc)."""
    found, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            for task in os.listdir(f"/proc/{p}/task"):
                children = Path(f"/proc/{p}/task/{task}/children").read_text().split()
                found += [int(c) for c in children]
                todo += [int(c) for c in children]
        except OSError:
            continue
    return found


def _rss_MB(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def _watch(proc: subprocess.Popen, samples: list, t0: float) -> None:
    """Sample the resident memory of ``proc``'s descendants every 0.25 s until it ends."""
    while proc.poll() is None:
        row = {pid: rss for pid in _descendants(proc.pid) if (rss := _rss_MB(pid)) is not None}
        samples.append((time.perf_counter() - t0, row))
        time.sleep(0.25)


from study_throughput import STUDY as CAMPAIGN  # noqa: E402 - the same campaign (stop, runs to fill in)


def steady_rate(runs_dir: Path, workers: int, started: float, wall: float) -> dict:
    """A campaign's throughput once every worker is under way, from when the client recorded each
    run (its ``run.json``, written as the outcome arrives): runs per hour between the
    ``workers``-th completion and the last, and the fixed cost the whole process adds to that
    rate (start-up: imports, the cluster, the workers' first runs; the final tables), so that
    ``fixed_s + N / rate`` is the wall time of N runs.  ``started``: the process's start (epoch
    seconds); ``wall``: its wall time [s]."""
    times = sorted(f.stat().st_mtime - started for f in runs_dir.glob("*/run.json"))
    if len(times) <= workers + 1:
        return {"steady_runs_per_h": float("nan"), "fixed_s": float("nan"), "first_done_s": float("nan")}
    window = times[-1] - times[workers - 1]
    rate = (len(times) - workers) / window * 3600.0
    return {"steady_runs_per_h": rate, "fixed_s": wall - len(times) / rate * 3600.0, "first_done_s": times[0]}


def _campaign(tree: Tree, work: Path, runs: int, workers: int) -> dict:
    """One campaign of ``runs`` runs on ``workers`` local workers in ``tree``."""
    study = work / f"campaign-{runs}.toml"
    study.write_text(CAMPAIGN.format(runs=runs, stop=1000.0))
    out = work / f"campaign-{tree.label.replace(' ', '_')}-{workers}"
    shutil.rmtree(out, ignore_errors=True)
    started = time.time()
    record = tree.process(["-m", "vscmg", "study", str(study), "--out", str(out), "--workers", str(workers)],
                          sample=True)
    steady = steady_rate(out / "runs", workers, started, record["whole_s"])
    written = sum(f.stat().st_size for f in (out / "runs").rglob("*") if f.is_file())
    # the largest worker: the descendant with the highest peak; its memory in the second half
    peaks: dict[int, float] = {}
    for _, row in record["samples"]:
        for pid, rss in row.items():
            peaks[pid] = max(peaks.get(pid, 0.0), rss)
    workers_rss = sorted(peaks, key=peaks.get, reverse=True)[:workers]
    growth = 0.0
    for pid in workers_rss:
        series = [(t, row[pid]) for t, row in record["samples"] if pid in row]
        if len(series) > 4:
            half = series[len(series) // 2][1]
            growth = max(growth, max(r for _, r in series[len(series) // 2:]) - half)
    shutil.rmtree(out, ignore_errors=True)
    return {"wall_s": record["whole_s"], "cpu_s": record["cpu_s"], "runs_per_h": runs / record["whole_s"] * 3600.0,
            "worker_peak_MB": max((peaks[p] for p in workers_rss), default=float("nan")),
            "worker_growth_MB": growth, "bytes_per_run": written / runs, **steady}


def _omsimulator() -> str | None:
    found = os.environ.get("VSCMG_OMSIMULATOR") or shutil.which("OMSimulator")
    beside = ROOT.parent / "shared" / "tools" / "fmi" / "bin" / "OMSimulator"
    return found or (str(beside) if beside.is_file() else None)


def _omsimulator_env() -> dict:
    """What a non-Python host needs to run pythonfmu FMUs (README, other FMI tools)."""
    import sysconfig

    import numpy

    libpython = sysconfig.get_config_var("LIBDIR") + "/" + sysconfig.get_config_var("LDLIBRARY")
    return {**os.environ, "LD_PRELOAD": libpython, "PYTHONHOME": sys.base_prefix,
            "PYTHONPATH": os.path.dirname(os.path.dirname(numpy.__file__))}


def _omsimulator_run(tree: Tree, work: Path, program: str, i: int) -> dict:
    folder = work / f"oms-{tree.label.replace(' ', '_')}-{i}"
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    ssp = folder / "default.ssp"
    tree.process(["-m", "vscmg", "export-ssp", "-p", "regulation-controller1", "--out", str(ssp)])
    return tree.process(["--stopTime=1000", "--emitEvents=false", f"--resultFile={folder / 'r.mat'}",
                         f"--tempDir={folder / 'tmp'}", str(ssp)], program=program, env=_omsimulator_env())


def _git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *args], check=True, capture_output=True, text=True).stdout.strip()


def _checkout(commit: str, where: Path) -> Tree:
    _git("worktree", "add", "--detach", str(where), commit)
    tree = Tree(f"{commit[:10]}", where)
    print(f"building the FMUs of {commit} ...", file=sys.stderr)
    tree.process(["build_fmus.py"])
    return tree


_STEAL_START: list[int] = []


def _cpu_times() -> tuple[int, int]:
    """(total, stolen) CPU ticks since boot (Linux /proc/stat; zeros elsewhere)."""
    try:
        fields = [int(x) for x in Path("/proc/stat").read_text().split("\n")[0].split()[1:9]]
    except (OSError, ValueError):
        return 0, 0
    return sum(fields), fields[7]


def _steal() -> float:
    """Percentage of the CPU time the hypervisor took since the benchmark started."""
    total, stolen = _cpu_times()
    t0, s0 = _STEAL_START or (0, 0)
    return 100.0 * (stolen - s0) / max(1, total - t0)


def _median(records: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in records)


def _best(records: list[dict]) -> dict:
    """The repetition with the median whole-process time."""
    return sorted(records, key=lambda r: r["whole_s"])[len(records) // 2]


def _trajectory_difference(new: Path, ref: Path) -> tuple[float, float, float]:
    """max |beta - beta_ref|, max |gamma - gamma_ref| [rad], max |Omega / Omega_ref - 1| over the run."""
    with np.load(new / "results.npz") as a, np.load(ref / "results.npz") as b:
        x, y = a["data"], b["data"]
    beta = max(float(np.max(np.abs(x[f"Plant.beta[{i}]"] - y[f"Plant.beta[{i}]"]))) for i in range(4))
    units = [c for c in x.dtype.names if c.startswith("Plant.gamma[")]
    gamma = max(float(np.max(np.abs(x[c] - y[c]))) for c in units)
    omega = max(float(np.max(np.abs(x[c.replace("gamma", "Omega")] / y[c.replace("gamma", "Omega")] - 1.0)))
                for c in units)
    return beta, gamma, omega


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reference", default="c68bf3b", help="commit to compare with (default c68bf3b, the "
                        "main that issue 21 measured)")
    parser.add_argument("--repeat", type=int, default=3, help="default runs per tree (median reported)")
    parser.add_argument("--orbit-repeat", type=int, default=0, help="one-orbit runs per tree")
    parser.add_argument("--campaign-runs", type=int, default=32, help="runs of the campaign (0: none)")
    parser.add_argument("--out", type=Path, help="also write the table to this Markdown file")
    args = parser.parse_args()

    _STEAL_START[:] = _cpu_times()
    work = Path(tempfile.mkdtemp(prefix="vscmg_speed_"))
    reference = None
    try:
        reference = _checkout(args.reference, work / "reference")
        new = Tree("this tree", ROOT)
        trees = (reference, new)
        fmpy: dict[str, list[dict]] = {tree.label: [] for tree in trees}
        for tree in trees:  # unmeasured: Python writes the trees' bytecode caches
            tree.vscmg_run("warm-up", work / f"warm-up-{tree.label}", ["--stop", "1"])
        for i in range(args.repeat):  # each repetition: both trees' default runs and fmpy on both SSPs
            for tree in trees:
                print(f"default run {i + 1}/{args.repeat}: {tree.label} ...", file=sys.stderr)
                tree.vscmg_run("default", work / f"default-{tree.label}-{i}", [])
                tree.vscmg_run("no-plots", work / f"no-plots-{tree.label}-{i}", ["--no-plots"])
                tree.vscmg_run("start-up", work / f"start-up-{tree.label}-{i}", ["--stop", "0.1", "--no-plots"])
            for tree in trees:
                print(f"fmpy simulate_ssp {i + 1}/{args.repeat} on {tree.label}'s system.ssp ...", file=sys.stderr)
                fmpy[tree.label].append(tree.process(["-c", FMPY_CODE, str(tree.root / "system.ssp"),
                                                      "regulation-controller1", "1000"]))
        oms = _omsimulator()
        oms_runs: dict[str, list[dict]] = {tree.label: [] for tree in trees}
        for i in range(args.repeat if oms else 0):
            for tree in trees:
                print(f"OMSimulator {i + 1}/{args.repeat} on {tree.label}'s system.ssp ...", file=sys.stderr)
                oms_runs[tree.label].append(_omsimulator_run(tree, work, oms, i))
        campaigns: dict[tuple[str, int], dict] = {}
        for workers in (1, 2) if args.campaign_runs else ():
            for tree in trees:
                print(f"campaign of {args.campaign_runs} runs on {workers} worker(s): {tree.label} ...",
                      file=sys.stderr)
                campaigns[(tree.label, workers)] = _campaign(tree, work, args.campaign_runs, workers)
        for i in range(args.orbit_repeat):
            for tree in trees:
                print(f"one-orbit run {i + 1}/{args.orbit_repeat}: {tree.label} ...", file=sys.stderr)
                tree.vscmg_run("orbit", work / f"orbit-{tree.label}-{i}", ["-p", "tracking-controller1", "--stop",
                                                                           str(ORBIT_STOP)])
        default_ref, default_new = _best(reference.runs["default"]), _best(new.runs["default"])
        pairs = [("default", (default_ref, default_new))]
        if args.orbit_repeat:
            pairs.append(("orbit", (_best(reference.runs["orbit"]), _best(new.runs["orbit"]))))
        accuracy = {kind: _trajectory_difference(pair[1]["folder"], pair[0]["folder"]) for kind, pair in pairs}
        table = _table(args, reference, new, fmpy, oms_runs, campaigns, accuracy)
        print(table)
        if args.out:
            args.out.write_text(table + "\n")
    finally:
        if reference is not None:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(reference.root)],
                           capture_output=True)
        shutil.rmtree(work, ignore_errors=True)
    return 0


def _table(args, reference: Tree, new: Tree, fmpy: dict, oms: dict, campaigns: dict, accuracy: dict) -> str:
    ref, cur = reference.runs, new.runs
    steps = 10000
    lines = [f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, Python "
             f"{platform.python_version()}, {platform.system()} {platform.release()}; reference "
             f"{args.reference}; medians of {args.repeat} default, fmpy and OMSimulator runs per tree, "
             f"alternating; CPU time stolen by the hypervisor meanwhile: {_steal():.0f} %.", "",
             f"| measurement | reference ({reference.label}) | this tree | ratio |", "|---|---|---|---|"]

    def row(text, a, b, unit="s", fmt="{:.2f}"):
        lines.append(f"| {text} | {fmt.format(a)} {unit} | {fmt.format(b)} {unit} | {a / b:.2f}× |")

    row("default `vscmg run`, whole process, wall", _median(ref["default"], "whole_s"),
        _median(cur["default"], "whole_s"))
    row("default `vscmg run`, whole process, CPU (with its child processes)", _median(ref["default"], "cpu_s"),
        _median(cur["default"], "cpu_s"))
    row("`vscmg run --no-plots`, whole process, CPU (with its child processes)", _median(ref["no-plots"], "cpu_s"),
        _median(cur["no-plots"], "cpu_s"))
    row("default run, simulation (start-up included) per communication step",
        1e6 * _median(ref["default"], "sim_s") / steps, 1e6 * _median(cur["default"], "sim_s") / steps, unit="µs",
        fmt="{:.0f}")
    row("&nbsp;&nbsp;start-up: the FMUs instantiated and initialised (a 1-step run's simulation)",
        _median(ref["start-up"], "sim_s"), _median(cur["start-up"], "sim_s"))
    stepping = [1e6 * (_median(runs["default"], "sim_s") - _median(runs["start-up"], "sim_s")) / steps
                for runs in (ref, cur)]
    row("&nbsp;&nbsp;stepping: the simulation less its start-up, per communication step", *stepping, unit="µs",
        fmt="{:.0f}")
    fastest = [1e6 * (min(r["sim_s"] for r in runs["default"]) - _median(runs["start-up"], "sim_s")) / steps
               for runs in (ref, cur)]
    lines.append(f"| &nbsp;&nbsp;&nbsp;&nbsp;fastest of the {args.repeat} | {fastest[0]:.0f} µs | {fastest[1]:.0f} µs "
                 "| |")
    for name in _best(cur["default"])["fmu_s"]:
        a = statistics.median(r["fmu_s"].get(name, float("nan")) for r in ref["default"])
        b = statistics.median(r["fmu_s"][name] for r in cur["default"])
        row(f"&nbsp;&nbsp;{name}, per step", 1e6 * a / steps, 1e6 * b / steps, unit="µs", fmt="{:.1f}")
    if args.orbit_repeat:
        row("one-orbit tracking run, whole process", _median(ref["orbit"], "whole_s"), _median(cur["orbit"], "whole_s"))
        row("one-orbit run, simulation", _median(ref["orbit"], "sim_s"), _median(cur["orbit"], "sim_s"))
    for host, runs_by_tree in (("fmpy `simulate_ssp`", fmpy), ("OMSimulator", oms)):
        for tree, runs in ((reference, ref), (new, cur)):
            if not runs_by_tree.get(tree.label):
                continue
            theirs, ours = _median(runs_by_tree[tree.label], "cpu_s"), _median(runs["default"], "cpu_s")
            bare = _median(runs["no-plots"], "cpu_s")  # the host draws no figure either
            lines.append(f"| {host} on {tree.label}'s SSP (default set, 1000 s), whole process CPU | {theirs:.2f} s "
                         f"| | {theirs / ours:.2f}× the CPU of {tree.label}'s `vscmg run`, {theirs / bare:.2f}× "
                         "with `--no-plots` |")
    for workers in (1, 2):
        a, b = campaigns.get((reference.label, workers)), campaigns.get((new.label, workers))
        if a is None or b is None:
            continue
        lines.append(f"| campaign of {args.campaign_runs} × 1000 s, {workers} worker(s): runs per hour | "
                     f"{a['runs_per_h']:.0f} | {b['runs_per_h']:.0f} | {b['runs_per_h'] / a['runs_per_h']:.2f}× |")
        lines.append(f"| &nbsp;&nbsp;largest worker's peak memory / growth over the second half | "
                     f"{a['worker_peak_MB']:.0f} / {a['worker_growth_MB']:.0f} MB | "
                     f"{b['worker_peak_MB']:.0f} / {b['worker_growth_MB']:.0f} MB | |")
        lines.append(f"| &nbsp;&nbsp;bytes written per run | {a['bytes_per_run'] / 1e6:.2f} MB | "
                     f"{b['bytes_per_run'] / 1e3:.1f} kB | |")
    for workers in (1, 2):
        a, b = campaigns.get((reference.label, workers)), campaigns.get((new.label, workers))
        if a is None or b is None:
            continue
        lines.append(f"| &nbsp;&nbsp;{workers} worker(s), once every worker is under way: runs per hour / fixed "
                     f"cost of the whole process | {a['steady_runs_per_h']:.0f} / {a['fixed_s']:.1f} s | "
                     f"{b['steady_runs_per_h']:.0f} / {b['fixed_s']:.1f} s | "
                     f"{b['steady_runs_per_h'] / a['steady_runs_per_h']:.2f}× |")
    for tree in (reference, new):
        one, two = campaigns.get((tree.label, 1)), campaigns.get((tree.label, 2))
        if one and two:
            lines.append(f"| 2 workers against 1, {tree.label}: whole processes / once under way | | | "
                         f"{two['runs_per_h'] / one['runs_per_h']:.2f}× / "
                         f"{two['steady_runs_per_h'] / one['steady_runs_per_h']:.2f}× |")
    two = campaigns.get((new.label, 2))
    if two:
        minutes = (two["fixed_s"] + 1000 / two["steady_runs_per_h"] * 3600) / 60
        lines.append(f"| 1000 runs of 1000 s on 2 workers, extrapolated from the campaign (its fixed cost + 1000 "
                     f"runs at its rate once under way) | | {minutes:.1f} min | |")
    for kind, (beta, gamma, omega) in accuracy.items():
        lines.append(f"| {kind} run against the reference: max Δβ, Δγ [rad], max ΔΩ/Ω | | {beta:.1e}, {gamma:.1e}, "
                     f"{omega:.1e} | |")
    lines.append(f"| momentum drift (relative), default run | {_median(ref['default'], 'drift'):.2e} | "
                 f"{_median(cur['default'], 'drift'):.2e} | |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
