#!/usr/bin/env python3
"""Benchmark: the 1000 s regulation scenario (Table 5.1, h = 0.1 s) through the FMUs.

Prints the wall time, the real-time factor and the share of time spent in each
FMU (its setReal/getReal/doStep calls) and in the master, for each repetition and
the best one; also times the same loop run directly on the core (no FMI) for
reference.  A measurement, not a test: nothing is asserted.

    python benchmarks/regulation_run.py [--ssp system.ssp] [--repeat 3] [--stop 1000]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def core_loop(stop: float, step: float) -> float:
    from vscmg.core.closed_loop import simulate_closed_loop
    from vscmg.core.control import ControlGains
    from vscmg.core.reference import ConstantAttitudeReference, PowerProfile
    from vscmg.core.scenarios import Table51
    from vscmg.core.steering import SteeringGains

    t51 = Table51()
    t0 = time.perf_counter()
    simulate_closed_loop(t51.spacecraft, ControlGains(t51.K, t51.k, 1), SteeringGains(), t51.initial.vector(),
                         ConstantAttitudeReference(t51.beta_r, np.zeros(3)), PowerProfile.default(), stop, step)
    return time.perf_counter() - t0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ssp", default=str(ROOT / "system.ssp"))
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--stop", type=float, default=1000.0)
    parser.add_argument("--step", type=float, default=0.1)
    args = parser.parse_args()

    from vscmg.cosim.service import run

    walls = []
    best = None
    for i in range(args.repeat):
        result = run(args.ssp, stop=args.stop, step=args.step)
        wall = result.meta["wall_time_s"]
        walls.append(wall)
        print(f"run {i + 1}: wall {wall:.3f} s, real-time factor {args.stop / wall:.0f}")
        if best is None or wall < best.meta["wall_time_s"]:
            best = result
    wall = best.meta["wall_time_s"]
    print(f"\n{args.stop:g} s at h = {args.step:g} s ({int(round(args.stop / args.step))} steps, 7 FMUs)")
    print(f"wall time: best {wall:.3f} s, median {statistics.median(walls):.3f} s")
    print(f"real-time factor (best): {args.stop / wall:.0f}")
    print("time share (best run):")
    shares = dict(best.meta["fmu_time_s"])
    shares["master"] = best.meta["master_time_s"]
    for name, seconds in sorted(shares.items(), key=lambda kv: -kv[1]):
        print(f"  {name:<13} {seconds:7.3f} s  {100 * seconds / wall:5.1f} %  "
              f"{1e6 * seconds / (args.stop / args.step):6.1f} us/step")
    core = core_loop(args.stop, args.step)
    print(f"same equations in one process without FMI: {core:.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
