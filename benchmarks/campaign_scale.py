#!/usr/bin/env python3
"""Benchmark: a large Monte-Carlo campaign on local workers, the way issue 21 sizes it.

Runs ``vscmg study`` of ``--runs`` runs of ``--stop`` s regulation (controller I, k dispersed:
the campaign of benchmarks/study_throughput.py) on ``--workers`` local workers and samples,
every second, the resident memory of the client (the ``vscmg study`` process) and of every
process below it, and how many runs have finished.  Prints the wall time, runs per hour, bytes
on disk per run, the client's and the largest worker's memory after the first 100 runs and at
the end (growth = end less after-100), and the bytes a run moves between client and worker
(the pickled task and the pickled outcome of one run, measured in-process), with the model for
a cluster of 100 workers.  A measurement: nothing is asserted.

    python benchmarks/campaign_scale.py [--runs 1000] [--stop 1000] [--workers 2]
"""

from __future__ import annotations

import argparse
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from speed import _descendants, _rss_MB, steady_rate  # noqa: E402
from study_throughput import STUDY  # noqa: E402


def _sample(proc: subprocess.Popen, runs_dir: Path, samples: list, t0: float) -> None:
    while proc.poll() is None:
        done = sum(1 for _ in runs_dir.glob("*/summary.json")) if runs_dir.is_dir() else 0
        row = {pid: rss for pid in _descendants(proc.pid) if (rss := _rss_MB(pid)) is not None}
        samples.append((time.perf_counter() - t0, done, _rss_MB(proc.pid), row))
        time.sleep(1.0)


def _per_run_bytes(study_file: Path, work: Path) -> tuple[int, int, int]:
    """(pickled task, pickled outcome, SSP) bytes of one run of the study, executed here as a
    worker of a remote cluster would (its files come back with the outcome)."""
    from vscmg.campaigns.campaign import Campaign, execute_run
    from vscmg.campaigns.study import load_study

    ssp = ROOT / "system.ssp"
    campaign = Campaign(load_study(study_file), ssp, work / "bytes")
    spec = campaign.specs[0]
    shipped = ("digest", ssp.read_bytes())
    outputs = campaign.study.outputs
    task = pickle.dumps((spec, outputs, {}, None))  # what a task carries besides the SSP (scattered once)
    outcome = execute_run(spec, shipped, {}, outputs, {}, None)
    return len(task), len(pickle.dumps(outcome)), len(shipped[1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--stop", type=float, default=1000.0)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="vscmg_campaign_"))
    try:
        study = work / "campaign.toml"
        study.write_text(STUDY.format(runs=args.runs, stop=args.stop))
        out = work / "out"
        samples: list = []
        t0, started = time.perf_counter(), time.time()
        proc = subprocess.Popen([sys.executable, "-m", "vscmg", "study", str(study), "--out", str(out), "--workers",
                                 str(args.workers), "--quiet"], cwd=ROOT, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        watcher = threading.Thread(target=_sample, args=(proc, out / "runs", samples, t0), daemon=True)
        watcher.start()
        _, err = proc.communicate()
        wall = time.perf_counter() - t0
        watcher.join()
        if proc.returncode != 0:
            print(f"the campaign failed ({proc.returncode}): {err.strip()[-2000:]}", file=sys.stderr)
            return 1
        disk = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
        done = sum(1 for _ in (out / "runs").glob("*/summary.json"))
        after = next((s for s in samples if s[1] >= min(100, args.runs)), samples[-1])
        # the last sample while runs went on: once every run is done the client draws the study's
        # figures (matplotlib's import: ~20 MB once), which is not growth over the runs
        finished = next((s for s in reversed(samples) if s[1] < samples[-1][1]), samples[-1])
        peaks: dict[int, float] = {}
        for sample in samples:
            for pid, rss in sample[3].items():
                peaks[pid] = max(peaks.get(pid, 0.0), rss)
        workers = sorted(peaks, key=peaks.get, reverse=True)[:args.workers]
        task_bytes, outcome_bytes, ssp_bytes = _per_run_bytes(study, work)
        rate = done / wall * 3600.0
        steady = steady_rate(out / "runs", args.workers, started, wall)
        print(f"{done} runs of {args.stop:g} s on {args.workers} local worker(s): {wall / 60:.1f} min, "
              f"{rate:.0f} runs/h; {disk / 1e6:.1f} MB on disk ({disk / max(done, 1) / 1e3:.1f} kB a run)")
        print(f"once every worker is under way: {steady['steady_runs_per_h']:.0f} runs/h; the whole process adds "
              f"{steady['fixed_s']:.1f} s to that (the first run done at {steady['first_done_s']:.1f} s)")
        print(f"client: {after[2]:.0f} MB after {after[1]} runs, {finished[2]:.0f} MB at {finished[1]} runs "
              f"(growth {finished[2] - after[2]:+.0f} MB), peak {max(s[2] or 0 for s in samples):.0f} MB "
              f"(with the study's figures at the end)")
        marks = [next(s for s in samples if s[1] >= k) for k in sorted({int(f * done) for f in (0.25, 0.5, 0.75)})
                 if k and any(s[1] >= k for s in samples)]
        print("client along the campaign: " + ", ".join(f"{s[2]:.0f} MB at {s[1]} runs ({s[0]:.0f} s)" for s in marks))
        for pid in workers:
            series = [s[3][pid] for s in samples if pid in s[3]]
            a = after[3].get(pid, series[0])
            e = finished[3].get(pid, series[-1])
            print(f"worker {pid}: {a:.0f} MB after {after[1]} runs, {e:.0f} MB at {finished[1]} runs "
                  f"(growth {e - a:+.0f} MB), peak {peaks[pid]:.0f} MB")
        per_worker = rate / args.workers / 3600.0
        print(f"per run through Dask: task {task_bytes} B to the worker, outcome {outcome_bytes} B back "
              f"(summary only; the {ssp_bytes / 1e6:.1f} MB SSP is scattered once per worker)")
        print(f"100 workers: {100 * per_worker:.0f} runs/s, {100 * per_worker * (task_bytes + outcome_bytes) / 1e6:.2f}"
              f" MB/s through the scheduler and client, {100 * per_worker:.0f} tasks/s for the scheduler")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
