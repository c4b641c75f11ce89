#!/usr/bin/env python3
"""Benchmark: this tree against a reference commit, side by side, as whole processes (issue 11).

It checks the reference commit out into a temporary git worktree, builds its FMUs there, and then
runs, alternating between the two trees so that both meet the same machine:

* the default ``vscmg run`` (1000 s regulation, h = 0.1 s): whole process, simulation (the
  master's wall time), time per FMU, peak memory;
* the one-orbit tracking run (``-p tracking-controller1 --stop 5927``): the same;
* fmpy's ``simulate_ssp`` on each tree's ``system.ssp`` (default set, 1000 s, h = 0.1 s), whole
  process, against that tree's default run (in the same repetitions);
* accuracy: this tree's trajectories against the reference's (beta and gamma [rad], Omega relative)
  and the inertial momentum drift of each;
* derivative evaluations per communication step: the Plant's inputs recorded in the default run
  replayed through each tree's integrator (the reference's Python one; this tree's compiled one).

Prints a Markdown table (and writes it to ``--out`` if given).  A measurement: nothing is asserted.

    python benchmarks/speed.py [--reference 011d60a] [--repeat 3] [--orbit-repeat 1] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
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
# Replays the Plant inputs of a recorded run through the tree's integrator; prints JSON.
REPLAY_CODE = """
import json, sys
import numpy as np
from vscmg.core.dynamics import StateLayout, state_derivative
from vscmg.core.integrator import DEFAULT_TOLERANCE, dormand_prince
from vscmg.core.scenarios import Table51
compiled = sys.argv[2] == "compiled"
with np.load(sys.argv[1]) as z:
    d = z["data"]
sc = Table51().spacecraft
n = sc.n
col = lambda name, idx: np.column_stack([d[f"{name}[{i}]"] for i in idx])
states = np.hstack([col("Plant.beta", range(4)), col("Plant.omega", range(1, 4)), col("Plant.gamma", range(1, n + 1)),
                    col("Plant.gamma_dot", range(1, n + 1)), col("Plant.Omega", range(1, n + 1))])
held = np.hstack([col("GimbalMotors.gamma_ddot", range(1, n + 1)), col("WheelMotors.Omega_dot", range(1, n + 1)),
                  col("Disturbance.tau_d", range(1, 4))])
h = float(d["time"][1] - d["time"][0])
x = states[0].copy()
worst = 0.0
if compiled:
    import tempfile
    from vscmg.core import native
    lib = native.library(native.build(tempfile.mkdtemp()))
    u = held[0].copy()
    kernel = native.PlantKernel(lib, sc, x, u, np.zeros(30 + 5 * n))
    for k in range(len(d) - 1):
        u[:] = held[k]
        kernel.step(h, DEFAULT_TOLERANCE)
        worst = max(worst, float(np.max(np.abs(x - states[k + 1]) / (1.0 + np.abs(states[k + 1])))))
    evaluations = kernel.evaluations
else:
    calls = [0]
    hint = None
    for k in range(len(d) - 1):
        u = held[k]
        def f(z, u=u):
            calls[0] += 1
            return state_derivative(sc, z, u[:n], u[n:2 * n], u[2 * n:])
        x, hint, _ = dormand_prince(f, x, h, DEFAULT_TOLERANCE, hint)
        x[0:4] /= np.linalg.norm(x[0:4])
        worst = max(worst, float(np.max(np.abs(x - states[k + 1]) / (1.0 + np.abs(states[k + 1])))))
    evaluations = calls[0]
print(json.dumps({"evaluations": evaluations, "steps": len(d) - 1, "replay_error": worst}))
"""


@dataclass
class Tree:
    """A source tree whose ``vscmg`` runs with this interpreter (PYTHONPATH = the tree)."""

    label: str
    root: Path
    runs: dict[str, list[dict]] = field(default_factory=dict)

    def env(self) -> dict:
        return {**os.environ, "PYTHONPATH": str(self.root), "PYTHONDONTWRITEBYTECODE": "1"}

    def process(self, args: list[str]) -> dict:
        """Run ``python args`` in the tree; wall time [s] and peak memory [MB] of the process."""
        t0 = time.perf_counter()
        proc = subprocess.Popen([sys.executable, *args], cwd=self.root, env=self.env(), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        out, err = proc.stdout.read(), proc.stderr.read()
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode != 0:
            raise RuntimeError(f"{self.label}: {' '.join(args)} failed ({proc.returncode}): {err.strip()[-2000:]}")
        return {"whole_s": wall, "peak_MB": usage.ru_maxrss / 1024.0, "stdout": out}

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


def _replay(tree: Tree, results: Path, how: str) -> dict:
    return json.loads(tree.process(["-c", REPLAY_CODE, str(results), how])["stdout"])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reference", default="011d60a", help="commit to compare with (default 011d60a, the "
                        "main that issue 11 measured)")
    parser.add_argument("--repeat", type=int, default=3, help="default runs per tree (median reported)")
    parser.add_argument("--orbit-repeat", type=int, default=1, help="one-orbit runs per tree")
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
        for i in range(args.repeat):  # each repetition: both trees' default runs and fmpy on both SSPs
            for tree in trees:
                print(f"default run {i + 1}/{args.repeat}: {tree.label} ...", file=sys.stderr)
                tree.vscmg_run("default", work / f"default-{tree.label}-{i}", [])
            for tree in trees:
                print(f"fmpy simulate_ssp {i + 1}/{args.repeat} on {tree.label}'s system.ssp ...", file=sys.stderr)
                fmpy[tree.label].append(tree.process(["-c", FMPY_CODE, str(tree.root / "system.ssp"),
                                                      "regulation-controller1", "1000"]))
        for i in range(args.orbit_repeat):
            for tree in trees:
                print(f"one-orbit run {i + 1}/{args.orbit_repeat}: {tree.label} ...", file=sys.stderr)
                tree.vscmg_run("orbit", work / f"orbit-{tree.label}-{i}", ["-p", "tracking-controller1", "--stop",
                                                                           str(ORBIT_STOP)])
        default_ref, default_new = _best(reference.runs["default"]), _best(new.runs["default"])
        orbit_ref, orbit_new = _best(reference.runs["orbit"]), _best(new.runs["orbit"])
        print("replaying the Plant inputs through each integrator ...", file=sys.stderr)
        recorded = default_new["folder"] / "results.npz"
        replay_ref = _replay(reference, recorded, "python")
        replay_new = _replay(new, recorded, "compiled")
        accuracy = {kind: _trajectory_difference(pair[1]["folder"], pair[0]["folder"])
                    for kind, pair in (("default", (default_ref, default_new)), ("orbit", (orbit_ref, orbit_new)))}
        table = _table(args, reference, new, fmpy, replay_ref, replay_new, accuracy)
        print(table)
        if args.out:
            args.out.write_text(table + "\n")
    finally:
        if reference is not None:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(reference.root)],
                           capture_output=True)
        shutil.rmtree(work, ignore_errors=True)
    return 0


def _table(args, reference: Tree, new: Tree, fmpy: dict, replay_ref: dict, replay_new: dict, accuracy: dict) -> str:
    ref, cur = reference.runs, new.runs
    lines = [f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, Python "
             f"{platform.python_version()}, {platform.system()} {platform.release()}; reference "
             f"{args.reference}; medians of {args.repeat} default runs and fmpy runs / {args.orbit_repeat} one-orbit "
             f"runs per tree, alternating; CPU time stolen by the hypervisor meanwhile: {_steal():.0f} %.", "",
             f"| measurement | reference ({reference.label}) | this tree | speed-up |", "|---|---|---|---|"]

    def row(text, a, b, unit="s", fmt="{:.2f}"):
        lines.append(f"| {text} | {fmt.format(a)} {unit} | {fmt.format(b)} {unit} | {a / b:.2f}× |")

    row("default `vscmg run`, whole process", _median(ref["default"], "whole_s"), _median(cur["default"], "whole_s"))
    row("default run, simulation", _median(ref["default"], "sim_s"), _median(cur["default"], "sim_s"))
    for name in _best(cur["default"])["fmu_s"]:
        a = statistics.median(r["fmu_s"].get(name, float("nan")) for r in ref["default"])
        b = statistics.median(r["fmu_s"][name] for r in cur["default"])
        row(f"&nbsp;&nbsp;{name}", a, b)
    row("one-orbit tracking run, whole process", _median(ref["orbit"], "whole_s"), _median(cur["orbit"], "whole_s"))
    row("one-orbit run, simulation", _median(ref["orbit"], "sim_s"), _median(cur["orbit"], "sim_s"))
    lines.append(f"| one-orbit run, peak memory | {_median(ref['orbit'], 'peak_MB'):.0f} MB | "
                 f"{_median(cur['orbit'], 'peak_MB'):.0f} MB | |")
    for tree, runs in ((reference, ref), (new, cur)):
        theirs, ours = _median(fmpy[tree.label], "whole_s"), _median(runs["default"], "whole_s")
        lines.append(f"| fmpy `simulate_ssp` on {tree.label}'s SSP (default set, 1000 s), whole process | "
                     f"{theirs:.2f} s | | {theirs / ours:.2f}× the time of {tree.label}'s `vscmg run` |")
    lines.append(f"| derivative evaluations per step (replayed default run) | "
                 f"{replay_ref['evaluations'] / replay_ref['steps']:.3f} (Python) | "
                 f"{replay_new['evaluations'] / replay_new['steps']:.3f} (compiled) | replay error "
                 f"{replay_ref['replay_error']:.1e} / {replay_new['replay_error']:.1e} |")
    for kind, (beta, gamma, omega) in accuracy.items():
        lines.append(f"| {kind} run against the reference: max Δβ, Δγ [rad], max ΔΩ/Ω | | {beta:.1e}, {gamma:.1e}, "
                     f"{omega:.1e} | |")
    lines.append(f"| momentum drift (relative), default / one orbit | {_median(ref['default'], 'drift'):.2e} / "
                 f"{_median(ref['orbit'], 'drift'):.2e} | {_median(cur['default'], 'drift'):.2e} / "
                 f"{_median(cur['orbit'], 'drift'):.2e} | |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
