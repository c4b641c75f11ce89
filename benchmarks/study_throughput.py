#!/usr/bin/env python3
"""Benchmark: throughput of a study campaign (a measurement, not a test: nothing is asserted).

A 16-run campaign of 200 s regulation runs (controller I, k dispersed so that every run is a
different run) is executed

* with 1 and with 2 local workers (runs per hour, and the speed-up of 2 workers over 1),
* through a separately started local Dask cluster (``dask scheduler`` + 2 ``dask worker``),

and the per-run overhead of the study machinery is the campaign's wall time per run with one
worker minus the whole-process time of a plain ``vscmg run`` of the same variant (median of 3).
The machine's own parallel scaling (two plain runs one after the other and at once) and the
share of CPU time the hypervisor stole (Linux ``/proc/stat``) are printed beside, because a
virtual machine's two vCPUs may not deliver twice the work of one.

    python benchmarks/study_throughput.py [--runs 16] [--stop 200] [--ssp system.ssp]
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

STUDY = """
name = "throughput"
description = "benchmark campaign"
[base]
parameters = "regulation-controller1"
stop = {stop}
[montecarlo]
runs = {runs}
seed = 1
[[montecarlo.disperse]]
parameter = "Controller.k"
distribution = "uniform"
relative = 0.2
"""


def cpu_counters() -> tuple[float, float]:
    """(busy + idle, stolen) CPU time in jiffies from /proc/stat (Linux; zeros elsewhere)."""
    try:
        fields = [float(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except OSError:
        return 0.0, 0.0
    return sum(fields), fields[7] if len(fields) > 7 else 0.0


class Stolen:
    """Share of the machine's CPU time the hypervisor took during a block (a VM's 'steal')."""

    def __enter__(self):
        self.start = cpu_counters()
        return self

    def __exit__(self, *exc):
        total, steal = (b - a for a, b in zip(self.start, cpu_counters(), strict=True))
        self.share = steal / total if total else 0.0


def machine_scaling(ssp: Path, stop: float, out: Path) -> tuple[float, float]:
    """Wall time of two plain runs one after the other and at the same time (the hardware's own scaling)."""
    cmd = [sys.executable, "-m", "vscmg", "run", str(ssp), "--stop", str(stop), "--overwrite", "--quiet"]
    t0 = time.perf_counter()
    for k in range(2):
        subprocess.run(cmd + ["--out", str(out / f"seq{k}")], check=True)
    sequential = time.perf_counter() - t0
    t0 = time.perf_counter()
    procs = [subprocess.Popen(cmd + ["--out", str(out / f"par{k}")]) for k in range(2)]
    for p in procs:
        p.wait()
    return sequential, time.perf_counter() - t0


def campaign_time(study_path: Path, ssp: Path, out: Path, workers: int | None = None,
                  scheduler: str | None = None) -> float:
    from vscmg.campaigns.campaign import Campaign
    from vscmg.campaigns.study import load_study

    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    records = Campaign(load_study(study_path), ssp, out).run(workers=workers, scheduler=scheduler)
    wall = time.perf_counter() - t0
    bad = [r.spec.name for r in records if r.status != "done"]
    if bad:
        raise SystemExit(f"benchmark: runs failed: {bad}")
    return wall


def plain_run_time(ssp: Path, stop: float, out: Path) -> float:
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "vscmg", "run", str(ssp), "--stop", str(stop), "--out", str(out),
                        "--overwrite", "--quiet"], check=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def external_cluster(tmp: Path):
    dask = shutil.which("dask", path=os.path.dirname(sys.executable))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    for k in range(2):
        procs.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--no-dashboard",
                                       "--local-directory", str(tmp / f"w{k}")],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    from distributed import Client

    with Client(address, timeout="30s") as client:
        while len(client.scheduler_info()["workers"]) < 2:
            time.sleep(0.2)
    return address, procs


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument("--stop", type=float, default=200.0)
    parser.add_argument("--ssp", type=Path, default=ROOT / "system.ssp")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="vscmg-bench-") as tmp_:
        tmp = Path(tmp_)
        study = tmp / "throughput.toml"
        study.write_text(STUDY.format(stop=args.stop, runs=args.runs))
        plain = plain_run_time(args.ssp, args.stop, tmp / "plain")
        with Stolen() as steal_machine:
            sequential, concurrent = machine_scaling(args.ssp, args.stop, tmp / "machine")
        with Stolen() as steal_one:
            one = campaign_time(study, args.ssp, tmp / "one", workers=1)
        with Stolen() as steal_two:
            two = campaign_time(study, args.ssp, tmp / "two", workers=2)
        address, procs = external_cluster(tmp)
        try:
            with Stolen() as steal_dask:
                dask = campaign_time(study, args.ssp, tmp / "dask", scheduler=address)
        finally:
            for p in procs:
                p.send_signal(signal.SIGTERM)
            for p in procs:
                p.wait(timeout=30)
    per_hour = lambda wall: args.runs / wall * 3600.0  # noqa: E731
    print(f"{args.runs} runs of {args.stop:g} s regulation on {os.cpu_count()} cores")
    print("| execution | wall [s] | runs per hour | CPU stolen by the hypervisor |")
    print("|---|---|---|---|")
    print(f"| 1 local worker | {one:.1f} | {per_hour(one):.0f} | {100 * steal_one.share:.0f} % |")
    print(f"| 2 local workers | {two:.1f} | {per_hour(two):.0f} | {100 * steal_two.share:.0f} % |")
    print(f"| Dask cluster (scheduler + 2 workers) | {dask:.1f} | {per_hour(dask):.0f} | "
          f"{100 * steal_dask.share:.0f} % |")
    print(f"speed-up of 2 local workers over 1: {one / two:.2f}x; the machine itself: two plain runs take "
          f"{sequential:.1f} s one after the other and {concurrent:.1f} s at once ({sequential / concurrent:.2f}x, "
          f"{100 * steal_machine.share:.0f} % stolen)")
    print(f"plain 'vscmg run' of one run (whole process, median of 3): {plain:.2f} s; campaign with 1 worker: "
          f"{one / args.runs:.2f} s per run; overhead per run: {one / args.runs - plain:+.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
