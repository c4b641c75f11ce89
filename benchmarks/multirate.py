#!/usr/bin/env python3
"""Benchmark: the multi-rate ``hardware-realistic`` against a reference commit that ran every block
at 1 ms, and the real-time mode's pacing (issue 34).  A measurement: nothing is asserted.

* ``vscmg run -p hardware-realistic --stop STOP --no-plots`` in this tree (its multi-rate set) and
  in the reference (checked out into a temporary git worktree, its FMUs built there), alternating,
  ``--repeat`` times: whole-process wall and CPU time (the supervised child included), the final
  attitude error, settling, the drives' electrical power against P_ref;
* the Monte-Carlo campaign's cost from it: 100 runs of STOP s on 2 workers;
* ``vscmg run --stop REALTIME --real-time`` of the default set in this tree: the wall span, the
  overruns and the jitter (p50, p99, worst) as summary.json reports them.

    python benchmarks/multirate.py [--reference cf182d7 | --reference-checkout DIR] [--stop 600] [--repeat 1]
                                   [--realtime 60]

``--reference-checkout``: a clone of the reference with its own ``.venv`` (``pip install -e .`` and
its FMUs built): an editable install of this tree maps ``vscmg.components`` onto this tree's
``components/`` whatever PYTHONPATH says, so a reference whose slaves differ must run in its own
environment.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from speed import ROOT, Tree, _checkout  # noqa: E402


class OwnEnvironment(Tree):
    """A checkout that runs with its own virtual environment's Python."""

    def env(self) -> dict:
        env = super().env()
        env.pop("PYTHONPATH", None)
        return env

    def process(self, args, program=None, env=None, sample=False):
        return super().process(args, program or str(self.root / ".venv" / "bin" / "python"), env, sample)


def _hardware(tree: Tree, out: Path, stop: float) -> dict:
    record = tree.process(["-m", "vscmg", "run", "-p", "hardware-realistic", "--stop", f"{stop:g}", "--no-plots",
                           "--quiet", "--out", str(out)])
    summary = json.loads((out / "summary.json").read_text())
    keys = ("mode", "attitude_error_final_deg", "settling_time_s", "wheel_electrical_power_error_rel",
            "wheel_electrical_power_error_max_W", "rates", "time_share")
    record.update({k: summary.get(k) for k in keys})
    return record


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reference", default="cf182d7", help="commit whose hardware-realistic ran all at 1 ms")
    parser.add_argument("--reference-checkout", type=Path, help="a clone of the reference with its own .venv")
    parser.add_argument("--stop", type=float, default=600.0)
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--realtime", type=float, default=60.0, help="length [s] of the real-time run (0: none)")
    args = parser.parse_args()
    new = Tree("this tree", ROOT)
    with tempfile.TemporaryDirectory(prefix="vscmg_bench_") as tmp:
        work = Path(tmp)
        reference = (OwnEnvironment(args.reference_checkout.name, args.reference_checkout.resolve())
                     if args.reference_checkout else _checkout(args.reference, work / "reference"))
        try:
            for tree in (new, reference):  # warm-up: bytecode, the FMU cache, the compiled exchange
                _hardware(tree, work / f"warm-{tree.label}", 1.0)
            runs: dict[str, list[dict]] = {"new": [], "ref": []}
            for i in range(args.repeat):
                for key, tree in (("new", new), ("ref", reference)):
                    runs[key].append(_hardware(tree, work / f"{key}{i}", args.stop))
                    r = runs[key][-1]
                    print(f"{key}: {r['cpu_s']:.1f} s CPU, {r['whole_s']:.1f} s wall, {r['mode']}", file=sys.stderr)
            paced = None
            if args.realtime > 0:
                out = work / "realtime"
                record = new.process(["-m", "vscmg", "run", "--stop", f"{args.realtime:g}", "--real-time",
                                      "--no-plots", "--quiet", "--out", str(out)])
                paced = {**json.loads((out / "summary.json").read_text())["real_time"],
                         "whole_s": record["whole_s"]}
        finally:
            if not args.reference_checkout:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(reference.root)],
                               capture_output=True)
    cpu_new = statistics.median(r["cpu_s"] for r in runs["new"])
    cpu_ref = statistics.median(r["cpu_s"] for r in runs["ref"])
    last_new, last_ref = runs["new"][-1], runs["ref"][-1]
    lines = [f"hardware-realistic, {args.stop:g} s, median of {args.repeat}", "",
             "| | reference (all 1 ms) | this tree (multi-rate) |", "|---|---|---|",
             f"| whole process, CPU | {cpu_ref:.1f} s | {cpu_new:.1f} s ({cpu_ref / cpu_new:.2f}x less) |",
             f"| whole process, wall | {statistics.median(r['whole_s'] for r in runs['ref']):.1f} s | "
             f"{statistics.median(r['whole_s'] for r in runs['new']):.1f} s |"]
    for key, text in (("attitude_error_final_deg", "final attitude error [deg]"), ("settling_time_s", "settled at [s]"),
                      ("wheel_electrical_power_error_rel", "drives' P_elec - P_ref, worst / 1 kW")):
        lines.append(f"| {text} | {last_ref.get(key)} | {last_new.get(key)} |")
    lines.append(f"| rates | all 1 ms | {last_new.get('rates')} |")
    share = last_new.get("time_share") or {}
    lines.append("| time share (this tree) | | " + ", ".join(f"{k} {v:.0%}" for k, v in share.items()) + " |")
    per_run = cpu_new
    lines += ["", f"monte-carlo-realistic, 100 runs of {args.stop:g} s on 2 workers: ~{100 * per_run / 2 / 60:.0f} min "
              f"(from {per_run:.1f} s CPU a run; the reference: ~{100 * cpu_ref / 2 / 60:.0f} min)"]
    if paced:
        lines += ["", f"--real-time, default set, {args.realtime:g} s: span {paced['wall_span_s']:.4f} s "
                  f"(whole process {paced['whole_s']:.2f} s), {paced['points']} points, {paced['overruns']} overruns, "
                  f"jitter p50 {paced['jitter_p50_s'] * 1e6:.1f} us, p99 {paced['jitter_p99_s'] * 1e6:.1f} us, worst "
                  f"{paced['worst_lateness_s'] * 1e6:.1f} us"]
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
