"""Command line: ``vscmg study``, a campaign of runs with its one-line outcome."""

from __future__ import annotations

import sys
from pathlib import Path

from vscmg.cli.console import INTERRUPTED, Interrupts, print_progress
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
        study = load_study(args.study)
        out = Path(args.out or Path("results") / "studies" / study.name)
        ssp = Path(args.ssp)
        if not ssp.is_file():
            return _fail(f"'{ssp}': no such SSP file (build it with: vscmg build-fmus)")
        system = read_all_structures(ssp)
        check_against_system(study, system, SUMMARY_METRICS)  # before anything is built or written
        workers, note = worker_count(args.workers) if not args.scheduler else (None, None)
        if args.scheduler:
            check_scheduler_address(args.scheduler)
        # the folder is this command's while it runs (a second study into it stops here); it may hold
        # an earlier campaign's runs, which this one continues
        folder = OutputFolder.claim(out, out, files=(), marker=None)
        units = {int(v.get("units", study.base.get("units", 4))) for v in study.variants}
        others = {n: _system_for_units(ssp, n, out) for n in units if n != 4}
        campaign = Campaign(study, ssp, out, others, checked_system=system)
        if note:
            print(f"vscmg: warning: {note}", file=sys.stderr)
        where = args.scheduler or f"{workers} local workers"

        def started(todo: int) -> None:
            if not args.quiet:
                print(f"study {study.name}: {todo} runs into {out} on {where}", file=sys.stderr)

        records = campaign.run(workers=workers, scheduler=args.scheduler, on_start=started,
                               progress=None if args.quiet else print_progress, should_stop=interrupts.is_set)
    except (StudyError, SspError, ConfigurationError, CampaignError, OutputError, ValueError) as exc:
        if folder is not None:
            folder.abandon()  # the lock, and the folder itself if this command made it and it stayed empty
        return _fail(str(exc))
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
