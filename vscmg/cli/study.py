"""Command line: ``vscmg study``, a campaign of runs with its one-line outcome."""

from __future__ import annotations

import sys
from pathlib import Path

from vscmg.cli.console import INTERRUPTED, Interrupts, StdoutError, print_progress
from vscmg.cli.console import fail as _fail


def _system_for_units(ssp: Path, units: int, out: Path) -> Path:
    """The SSP for n units: the given one for 4, else built (once) into DIR/.fmus<n>/system.ssp."""
    if units == 4:
        return ssp
    from vscmg.system.build import build_all, build_ssp

    target = out / f".fmus{units}"
    fmus = build_all(target, n=units, quiet=True)
    return build_ssp(fmus, target / "system.ssp", n=units, quiet=True)



def cmd_study(args, interrupts: Interrupts) -> int:
    from vscmg.campaigns.campaign import Campaign
    from vscmg.campaigns.cluster import check_scheduler_address, worker_count
    from vscmg.campaigns.study import check_against_system, load_study
    from vscmg.cosim.ssp import read_all_structures
    from vscmg.errors import CampaignError, ConfigurationError, OutputError, SspError, StudyError
    from vscmg.results.files import SUMMARY_METRICS
    from vscmg.results.output import OutputFolder

    folder = campaign = None
    try:
        study = with_command_line(load_study(args.study), args)
        out = Path(args.out or Path("results") / "studies" / study.name)
        ssp = Path(args.ssp)
        if not ssp.is_file():
            return _fail(f"'{ssp}': no such SSP file (build it with: vscmg build-fmus)")
        system = read_all_structures(ssp)
        check_against_system(study, system, SUMMARY_METRICS)  # before anything is built or written
        remote = args.scheduler or args.scheduler_file or args.cluster
        if sum(bool(x) for x in (args.scheduler, args.scheduler_file, args.cluster)) > 1:
            raise CampaignError("--scheduler, --scheduler-file and --cluster each name the cluster; give one")
        if args.cluster:
            from vscmg.campaigns.deployers import load_cluster_file

            load_cluster_file(args.cluster)  # checked before anything is built or written
        workers, note = worker_count(args.workers) if not remote else (None, None)
        if args.scheduler:
            check_scheduler_address(args.scheduler)
        if args.dry_run:
            code = dry_run(study, ssp, out, system, workers, remote)
            if args.cluster:
                from vscmg.campaigns.deployers import job_script

                script = job_script(args.cluster)
                print(f"the job script each worker is submitted with:\n{script}" if script else
                      f"{args.cluster}: its deployer has no job script to show")
            return code
        # the folder is this command's while it runs (a second study into it stops here); it may hold
        # an earlier campaign's runs, which this one continues
        folder = OutputFolder.claim(out, out, files=(), marker=None)
        units = {int(v.get("units", study.base.get("units", 4))) for v in study.variants}
        others = {n: _system_for_units(ssp, n, out) for n in units if n != 4}
        campaign = Campaign(study, ssp, out, others, checked_system=system)
        if note:
            print(f"vscmg: warning: {note}", file=sys.stderr)
        where = args.scheduler or (f"the scheduler of {args.scheduler_file}" if args.scheduler_file else
                                   f"the cluster of {args.cluster}" if args.cluster else f"{workers} local workers")

        def started(todo: int, dashboard: str | None = None) -> None:
            if not args.quiet:
                print(f"study {study.name}: {todo} runs into {out} on {where}"
                      + (f"; dashboard: {dashboard}" if dashboard else ""), file=sys.stderr)

        records = campaign.run(workers=workers, scheduler=args.scheduler, on_start=started,
                               progress=None if args.quiet else print_progress, should_stop=interrupts.is_set,
                               scheduler_file=args.scheduler_file, cluster_file=args.cluster)
    except (StudyError, SspError, ConfigurationError, CampaignError, OutputError, ValueError) as exc:
        if folder is not None:
            folder.abandon()  # the lock, and the folder itself if this command made it and it stayed empty
        return _fail(str(exc))
    except (BrokenPipeError, StdoutError):
        raise  # standard output, not the study's files: console_main says so
    except OSError as exc:  # writing the campaign's files (a full disk, a folder made read-only)
        if folder is not None:
            folder.release()
        records = campaign.records if campaign is not None else []
        finished = sum(r.status in ("done", "skipped") for r in records)
        kept = (f" after {finished} of {len(records)} runs; the finished runs are kept: free some space and rerun the "
                "same command to run the rest" if records else "")
        return _fail(f"cannot write the study's files in '{out}': {exc.strerror or exc}"
                     + (f" ('{exc.filename}')" if getattr(exc, "filename", None) else "") + kept)
    folder.release()
    done = sum(r.status in ("done", "skipped") for r in records)
    failed = sum(r.status == "failed" for r in records)
    skipped = sum(r.status == "skipped" for r in records)
    print(f"study {study.name}: {done} of {len(records)} runs finished ({skipped} from an earlier run), {failed} "
          f"failed; {out / 'summary.csv'}, {out / 'summary.md'}", file=sys.stderr)
    for reason, names in _failure_reasons(records).items():
        shown = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        print(f"vscmg: {len(names)} run(s) failed: {reason} ({shown})", file=sys.stderr)
    if interrupts.is_set():
        print(f"vscmg: interrupted ({interrupts.received}); rerun the same command to continue", file=sys.stderr)
        return INTERRUPTED
    return 1 if failed else 0


def _failure_reasons(records) -> dict[str, list[str]]:
    """The failed runs grouped by the first line of their error, most frequent first."""
    groups: dict[str, list[str]] = {}
    for rec in records:
        if rec.status == "failed":
            reason = (rec.error or "no reason recorded").strip().splitlines()[0][:300]
            groups.setdefault(reason, []).append(rec.spec.name)
    return dict(sorted(groups.items(), key=lambda item: -len(item[1])))


def with_command_line(study, args):
    """The study with ``--stop``, ``--runs`` and ``--set`` over its own values (every variant)."""
    import math

    from vscmg.campaigns.study import MAX_RUNS
    from vscmg.cosim.configuration import parse_assignments
    from vscmg.errors import StudyError

    if args.stop is not None:
        if not (math.isfinite(args.stop) and args.stop > 0):
            raise StudyError(f"--stop must be a positive number of seconds, got {args.stop:g}")
        for table in (study.base, *study.variants):
            table["stop"] = float(args.stop)
    if args.runs is not None:
        if study.runs is None:
            raise StudyError(f"--runs: study '{study.name}' has no [montecarlo] table (its runs are its "
                             f"{len(study.variants)} variants)")
        if not 1 <= args.runs * len(study.variants) <= MAX_RUNS:
            raise StudyError(f"--runs must be from 1 to {MAX_RUNS // len(study.variants)} for "
                             f"{len(study.variants)} variant(s), got {args.runs}")
        study.runs = args.runs
    if args.set:
        values = parse_assignments(args.set)
        for table in (study.base, *study.variants):
            table["set"] = {**table.get("set", {}), **values}
    return study


def dry_run(study, ssp: Path, out: Path, system, workers: int | None, scheduler: str | None) -> int:
    """Print the runs, their CPU time from a short probe run of each kind, and what would be
    written; nothing is run or written (the probes run in a temporary folder)."""
    from vscmg.campaigns.campaign import Campaign
    from vscmg.campaigns.preflight import check_values

    if any(int(v.get("units", study.base.get("units", 4))) != 4 for v in study.variants):
        print("vscmg: warning: the dry run probes the 4-unit system only; runs of other sizes are estimated "
              "alike", file=sys.stderr)
    from vscmg.system.build import MAX_UNITS

    every_size = {n: ssp for n in range(3, MAX_UNITS + 1)}  # probed on the 4-unit system (warned above)
    campaign = Campaign(study, ssp, out, every_size, checked_system=system)
    campaign._load_previous()
    todo = campaign.pending()
    check_values(str(study.source), [r.spec for r in todo], every_size, study.dispersions)
    kind = (f"{len(study.variants)} variant(s) x {study.runs} Monte-Carlo draws" if study.runs is not None
            else f"{len(study.variants)} variant(s)")
    where = scheduler or f"{workers} local workers"
    print(f"study {study.name}: {len(campaign.records)} runs ({kind}) into {out} on {where}; "
          f"{len(campaign.records) - len(todo)} done earlier there, {len(todo)} to run")
    for rec in todo[:10]:
        what = ", ".join(x for x in (rec.spec.parameters or system.default_parameter_set, rec.spec.describe()) if x)
        print(f"  {rec.spec.name:<24} {what[:110]}")
    if len(todo) > 10:
        print(f"  ... and {len(todo) - 10} more")
    seconds = estimate_cpu(ssp, [r.spec for r in todo])
    parallel = workers or 1
    print(f"estimated CPU time: {_duration(seconds)} (from two short probe runs of each kind); on {parallel} "
          f"worker(s) about {_duration(seconds / parallel)}" + (" (on a cluster: divided by its workers)"
                                                                 if scheduler else ""))
    outputs = ", ".join(study.outputs) or "the summary only"
    tables = "summary.csv, summary.md, summary.parquet (with pandas and pyarrow)"
    if study.runs is not None:
        tables += ", statistics.csv, histograms.png"
    figures = ", ".join(f"{f.name}.png" for f in study.figures)
    print(f"writes: {out}/runs/<run>/ (summary.json, run.json; {outputs}), {out}/{{{tables}}}"
          + (f", the figures {figures}" if figures else ""))
    return 0


PROBE_SECONDS = (2.0, 10.0)
"""Simulated seconds of the two probe runs of each kind of run in a dry run: their difference
gives the cost per simulated second, the shorter one the fixed cost."""


def estimate_cpu(ssp: Path, specs) -> float:
    """Seconds of CPU the runs take: per kind of run (parameter set, step, rates, replacements),
    two probes (PROBE_SECONDS) give the fixed cost (set-up, start) and the cost per simulated
    second, extrapolated to each run's stop time."""
    import time

    from vscmg.cosim.service import run
    from vscmg.cosim.ssp import read_system

    def probe(spec, stop: float) -> float:
        started = time.perf_counter()
        run(ssp, spec.parameters, dict(spec.overrides), stop=stop, step=spec.step, replace=spec.replace,
            mode=spec.mode, rates=spec.rates)
        return time.perf_counter() - started

    costs: dict[tuple, tuple[float, float]] = {}
    total = 0.0
    for spec in specs:
        system = read_system(ssp, spec.parameters)
        stop = spec.stop if spec.stop is not None else (system.stop_time or 1000.0)
        key = (spec.parameters, spec.step, tuple(sorted(spec.rates.items())), tuple(sorted(spec.replace.items())),
               spec.mode)
        if key not in costs:
            step = spec.step or system.step or 0.1
            short, long = (max(step, round(min(t, stop) / step) * step) for t in PROBE_SECONDS)
            first = probe(spec, short)
            if long > short:
                second = probe(spec, long)
                per_second = max(second - first, 0.0) / (long - short)
                costs[key] = (max(first - per_second * short, 0.0), per_second)
            else:
                costs[key] = (0.0, first / short)
        fixed, per_second = costs[key]
        total += fixed + per_second * stop
    return total


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
