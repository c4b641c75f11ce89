"""Command line: ``vscmg build-fmus``, ``run``, ``study``, ``compare``, ``reference-table``, ``export-ssp``
and ``info``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from vscmg import __version__
from vscmg.cli.console import INTERRUPTED, Interrupts, Progress
from vscmg.cli.console import fail as _fail
from vscmg.cli.study import cmd_study
from vscmg.cli.tables import component_table, system_info, system_table

COMPARE_FOLDER = "results/compare"
COMPARE_FILES = ("compare_response.png", "compare_inputs.png")


def _rates(items: list[str] | None) -> dict[str, float]:
    """``--rate COMP=STEP`` items; ValueError naming the item that is not one (or repeats a component)."""
    out: dict[str, float] = {}
    for item in items or []:
        name, sep, text = item.partition("=")
        name = name.strip()
        try:
            value = float(text.strip()) if sep and name else None
        except ValueError:
            value = None
        if value is None:
            raise ValueError(f"--rate '{item}': expected Component=seconds, e.g. Controller=0.1")
        if name in out:
            raise ValueError(f"--rate '{item}': {name}'s rate is given twice")
        out[name] = value
    return out


def _overrun(t: float, late: float) -> None:
    print(f"vscmg: warning: --real-time: the run fell behind the wall clock at t = {t:g} s (by {late * 1e3:.3g} ms); "
          "it goes on, the overruns are counted in summary.json", file=sys.stderr)


def cmd_run(args, interrupts: Interrupts) -> int:
    from vscmg.cosim.configuration import parse_assignments, parse_replacements
    from vscmg.cosim.master import Master
    from vscmg.cosim.service import simulate
    from vscmg.errors import ConfigurationError, OutputError
    from vscmg.results.output import OutputFolder
    from vscmg.results.recording import SpoolRecorder
    from vscmg.results.writer import BackgroundWriter

    master = folder = recorder = helper = None
    try:
        try:
            overrides = parse_assignments(args.set)
            replace = parse_replacements(args.replace)
            master = Master(args.ssp, args.parameters, overrides, replace)
            master.grid(args.stop, args.step, args.start, args.output_interval)  # checked before the folder
            folder = OutputFolder.claim(args.out, Path("results") / (master.setup.parameter_set_name or "run"),
                                        args.overwrite)
            # the second core formats the CSV while the run goes on (forked before the FMUs load)
            helper = BackgroundWriter(folder.path, figures=not args.no_plots) if BackgroundWriter.available() else None
            recorder = SpoolRecorder(folder.path / ".results.spool")
            progress = Progress(sys.stderr.isatty() and not args.quiet)
            settings = {"stop_time": args.stop, "step": args.step, "start_time": args.start,
                        "output_interval": args.output_interval, "mode": args.mode, "rates": _rates(args.rate),
                        "real_time": args.real_time, "on_overrun": _overrun if args.real_time else None,
                        "progress": progress if progress.enabled else None,
                        "should_stop": interrupts.is_set}
            started = (lambda columns: helper.started(columns, recorder.path)) if helper else None
            result, failed = simulate(master, recorder, step_timeout=args.step_timeout, on_columns=started, **settings)
        except (ConfigurationError, OutputError, ValueError) as exc:
            if helper is not None:
                helper.abandon()
            if recorder is not None:
                recorder.discard()
            if folder is not None:
                folder.abandon()
            return _fail(str(exc))
        try:
            _write_run(result, folder, args, progress, interrupts, helper)
        except OSError as exc:  # a full disk, a folder made read-only meanwhile
            progress.done()
            return _fail(_write_failure(folder, result, exc, figures=not args.no_plots), code=1)
    finally:
        if helper is not None:
            helper.abandon()
        if master is not None:
            master.close()
        if recorder is not None:
            recorder.discard()
        if folder is not None:
            folder.release()
    meta = result.meta
    for warning in meta.get("warnings", []):
        print(f"vscmg: warning: {warning}", file=sys.stderr)
    end = f"{float(result.data['time'][-1]):.10g}" if len(result.data) else "-"
    if failed is not None:
        print(f"vscmg: error: {failed} (results up to t = {end} s written to {folder.path}, marked incomplete)",
              file=sys.stderr)
        return 1
    if interrupts.is_set():
        if meta.get("interrupted"):  # (a component that did not return was named among the warnings)
            print(f"vscmg: interrupted ({interrupts.received}) at t = {end} s; results up to then written to "
                  f"{folder.path}", file=sys.stderr)
        else:  # the signal came after the last communication point: the run itself is complete
            print(f"vscmg: interrupted ({interrupts.received}) while writing; the run was complete (t = {end} s) "
                  f"and its results were written to {folder.path}", file=sys.stderr)
        return INTERRUPTED
    if not args.quiet:
        summary = meta["summary"]
        keys = ("attitude_error_final_deg", "settling_time_s", "peak_gimbal_rate_deg_s",
                "power_tracking_error_max_W", "momentum_drift_rel", "wall_time_s")
        shown = ", ".join(_shown(k, summary.get(k)) for k in keys if k in summary)
        print(f"wrote {folder.path}: {shown}")
    return 0


def _shown(key: str, value) -> str:
    """One figure of the final line: numbers to 4 digits, a run that did not settle in words."""
    if key == "settling_time_s" and value is None:
        return "not settled"
    return f"{key} = {value:.4g}" if isinstance(value, float) else f"{key} = {value}"


def _write_failure(folder, result, exc: OSError, figures: bool) -> str:
    """One line on what a failed write left: the complete files, the missing ones, the space
    they need; the temporaries are removed, and summary.json lists both where it still fits."""
    import shutil

    from vscmg.results.files import expected_sizes, finite_or_none
    from vscmg.results.output import human_size, write_atomic

    folder.remove_leftovers()
    sizes = expected_sizes(result.data, figures)
    written = folder.holds()
    missing = [name for name in sizes if name not in written]
    try:  # summary.json says what the folder holds, if it still fits
        summary = dict(result.meta.get("summary") or {})
        summary.update({"files_written": written, "files_not_written": [m for m in missing if m != "summary.json"],
                        "write_error": exc.strerror or str(exc)})
        write_atomic(folder.path / "summary.json", lambda tmp: Path(tmp).write_text(
            json.dumps(finite_or_none(summary), indent=2, default=str, allow_nan=False) + "\n"))
        written.append("summary.json")
        missing.remove("summary.json")
    except (OSError, ValueError):
        folder.remove_leftovers()
    need = sum(sizes[name] for name in missing)
    free = shutil.disk_usage(folder.path).free
    return (f"cannot write the results into '{folder.path}': {exc.strerror or exc}; written: "
            f"{', '.join(written) or 'nothing'}; not written: {', '.join(missing)} (they need about "
            f"{human_size(need)}; {human_size(free)} free)")


def _write_run(result, folder, args, progress: Progress, interrupts: Interrupts, helper=None) -> None:
    """Every result file of a run (binary first, summary.json last), then the figures.  A signal
    now does not stop the writing (``interrupts`` only sets a flag): what was computed is kept."""
    from vscmg.results.files import run_label
    from vscmg.results.writer import write_run

    write_run(result, folder, run_label(result.meta), figures=not args.no_plots, helper=helper,
              stage=lambda name: progress.stage(name if name.startswith("drawing") else f"writing {name}"))
    progress.done()


def cmd_build_fmus(args, interrupts: Interrupts) -> int:
    from vscmg.system.build import run

    return run(args, Path())


def cmd_compare(args, interrupts: Interrupts) -> int:
    from vscmg.errors import OutputError
    from vscmg.results.files import load_result
    from vscmg.results.output import OutputFolder

    labels = args.labels or [Path(p).name for p in args.runs]
    if len(labels) != len(args.runs):
        return _fail(f"--labels needs {len(args.runs)} names, got {len(labels)}")
    try:
        results = [load_result(p) for p in args.runs]
        # the default folder is the command's own; a folder the user names keeps earlier figures
        # unless --overwrite
        own = args.overwrite or args.out == COMPARE_FOLDER
        folder = OutputFolder.claim(args.out, args.out, overwrite=own, files=COMPARE_FILES,
                                    marker="" if own else COMPARE_FILES[0])
    except (FileNotFoundError, OutputError, ValueError, OSError) as exc:
        return _fail(str(exc))
    for label, result in zip(labels, results, strict=True):  # a channel one run lacks is drawn without it
        roles = result.roles
        wanted = [roles.column("controller", f"{base}[1]") for base in ("omega_err", "Omega_dot_c", "gamma_dot_d")]
        missing = [c for c in wanted if c not in result.columns]
        if missing:
            print(f"vscmg: warning: {label} has no {', '.join(missing)}: the comparison draws it without them",
                  file=sys.stderr)
    try:
        from vscmg.imports import import_frozen

        paths = import_frozen("vscmg.results.overlays").compare_figures(results, labels, folder.path)
    finally:
        folder.release()
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def cmd_reference_table(args, interrupts: Interrupts) -> int:
    from vscmg.cosim.configuration import parse_assignments
    from vscmg.errors import ConfigurationError, Interrupted, OutputError
    from vscmg.results.output import check_file_target
    from vscmg.system.reference_table import export_reference

    try:
        out = check_file_target(args.out, overwrite=args.overwrite)
        path = export_reference(args.ssp, out, args.stop, args.step, args.parameters,
                                parse_assignments(args.set), args.start, should_stop=interrupts.is_set)
    except Interrupted:
        print(f"vscmg: interrupted ({interrupts.received}); no table written", file=sys.stderr)
        return INTERRUPTED
    except (ConfigurationError, OutputError, ValueError) as exc:
        return _fail(str(exc))
    print(f"wrote {path}")
    return 0


def cmd_export_ssp(args, interrupts: Interrupts) -> int:
    from vscmg.errors import OutputError, SspError
    from vscmg.results.output import check_file_target
    from vscmg.system.ssp_write import export_ssp

    try:
        if args.stop is not None and not (args.stop > 0 and args.stop < float("inf")):
            raise SspError(f"--stop must be a positive number of seconds, got {args.stop:g}")
        out = check_file_target(args.out, overwrite=args.overwrite)
        if out.resolve() == Path(args.ssp).resolve():
            raise SspError(f"--out '{out}' is the source archive; choose another file")
        path = export_ssp(args.ssp, out, args.parameters, args.stop)
    except (SspError, OutputError) as exc:
        return _fail(str(exc))
    print(f"wrote {path} (binds {args.parameters})")
    return 0


def cmd_info(args, interrupts: Interrupts) -> int:
    from vscmg.cosim.ssp import read_all_structures
    from vscmg.errors import SspError

    ssps = [t for t in args.targets if t.endswith(".ssp")]
    components = [t for t in args.targets if not t.endswith(".ssp")]
    if len(ssps) > 1 or len(components) > 1:
        return _fail("info takes at most one SSP archive (*.ssp) and one component name")
    try:
        system = read_all_structures(ssps[0] if ssps else "system.ssp")
    except SspError as exc:
        return _fail(str(exc))
    if components:
        from vscmg.errors import ConfigurationError

        try:
            print(component_table(system, components[0]))
        except (ConfigurationError, SspError) as exc:
            return _fail(str(exc))
        return 0
    if args.json:
        print(json.dumps(system_info(system), indent=2))
    else:
        print(system_table(system))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vscmg", description="VSCMG Workbench: co-simulate the SSP system.")
    parser.add_argument("--version", action="version", version=f"vscmg {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    build = sub.add_parser("build-fmus", help="build the FMUs and system.ssp (from this install or checkout)",
                           description="Build the FMUs (pythonfmu) into --out and write system.ssp; an FMU is "
                           "rebuilt only when its sources, n or pythonfmu changed.")
    from vscmg.system.build_options import add_arguments

    add_arguments(build, Path())
    build.set_defaults(func=cmd_build_fmus)

    run = sub.add_parser("run", help="run a scenario and write results and figures")
    run.add_argument("ssp", nargs="?", default="system.ssp", help="SSP archive (default: system.ssp)")
    run.add_argument("--parameters", "-p", metavar="NAME", help="parameter set in the SSP (default: its default)")
    run.add_argument("--set", "-s", action="append", metavar="COMP.VAR=VALUE", help="override a parameter")
    run.add_argument("--start", type=float, default=0.0, metavar="T0", help="start time [s] (default 0)")
    run.add_argument("--stop", type=float, metavar="T", help="stop time [s] (default: the SSP's)")
    run.add_argument("--step", type=float, metavar="H", help="communication step [s] (default: the SSP's)")
    run.add_argument("--output-interval", type=float, metavar="DT", help="record every DT seconds (multiple of H)")
    from vscmg.cosim import algorithms

    modes = "; ".join(f"{name}: {cls.summary}" for name, cls in algorithms.REGISTRY.items())
    run.add_argument("--mode", choices=algorithms.names(), default=None,
                     help=f"the master's algorithm (default: multirate where a block steps slower than the step, "
                     f"else propagate): {modes}")
    run.add_argument("--real-time", nargs="?", type=float, const=1.0, metavar="FACTOR",
                     help="pace the communication points to the wall clock at FACTOR x real time (default 1; for "
                     "hardware in the loop): overruns and jitter go into summary.json")
    run.add_argument("--rate", action="append", metavar="COMP=STEP", help="a component's communication step [s], a "
                     "multiple of --step (over the parameter set's rates; repeatable)")
    run.add_argument("--replace", "-r", action="append", metavar="COMP=FMU", help="swap a component's FMU")
    run.add_argument("--out", "-o", metavar="DIR", help="output folder (default: results/<parameter set>[-N])")
    run.add_argument("--overwrite", action="store_true", help="allow writing into a folder that holds results")
    run.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    run.add_argument("--quiet", "-q", action="store_true", help="no progress bar or summary line")
    run.add_argument("--step-timeout", type=float, metavar="SECONDS",
                     help="fail the run when one FMI call takes longer (a hung FMU); default: wait")
    run.set_defaults(func=cmd_run)

    compare = sub.add_parser("compare", help="overlay runs channel by channel (thesis Figs. 6.3/6.4)")
    compare.add_argument("runs", nargs="+", metavar="RUN", help="run folders written by 'vscmg run'")
    compare.add_argument("--labels", nargs="+", help="legend names (default: folder names)")
    compare.add_argument("--out", "-o", default=COMPARE_FOLDER, help=f"output folder (default {COMPARE_FOLDER}, "
                         "whose figures each comparison replaces)")
    compare.add_argument("--overwrite", action="store_true", help="replace the figures of an earlier comparison in "
                         "the --out folder")
    compare.set_defaults(func=cmd_compare)

    table = sub.add_parser("reference-table", help="write a Reference's output as a table that mode 'table' reads")
    table.add_argument("ssp", nargs="?", default="system.ssp")
    table.add_argument("--parameters", "-p", metavar="NAME", help="parameter set (default: the SSP's default)")
    table.add_argument("--set", "-s", action="append", metavar="COMP.VAR=VALUE", help="override a parameter")
    table.add_argument("--start", type=float, default=0.0)
    table.add_argument("--stop", type=float, required=True, metavar="T")
    table.add_argument("--step", type=float, default=1.0, metavar="H", help="table spacing [s] (default 1)")
    table.add_argument("--out", "-o", required=True, metavar="CSV")
    table.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    table.set_defaults(func=cmd_reference_table)

    export = sub.add_parser("export-ssp", help="write a copy of the SSP that binds one parameter set (for other "
                                                "FMI tools, which apply the bound set)")
    export.add_argument("ssp", nargs="?", default="system.ssp", help="SSP archive (default: system.ssp)")
    export.add_argument("--parameters", "-p", required=True, metavar="NAME", help="the parameter set to bind")
    export.add_argument("--out", "-o", required=True, metavar="FILE.ssp")
    export.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    export.add_argument("--stop", type=float, metavar="T", help="DefaultExperiment stop time [s] (default: kept)")
    export.set_defaults(func=cmd_export_ssp)

    study = sub.add_parser("study", help="run a study (thesis ch. 6 batteries, Monte-Carlo campaigns) on local or "
                                          "Dask workers")
    from vscmg.campaigns.studies import builtin_studies

    study.add_argument("study", metavar="NAME_OR_FILE", help=f"a built-in study ({', '.join(builtin_studies())}) "
                       "or a study TOML file")
    study.add_argument("--ssp", default="system.ssp", help="SSP archive of the 4-unit system (default: system.ssp)")
    study.add_argument("--out", "-o", metavar="DIR", help="output folder (default results/studies/<name>); a rerun "
                       "into the same folder skips the finished runs")
    study.add_argument("--workers", "-j", type=int, metavar="N", help="local worker processes (default: one per "
                       "core)")
    study.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask cluster: tcp://host:8786, "
                       "host:8786 or tls://host:8786 (TLS settings from Dask's configuration, docs/studies.md)")
    study.add_argument("--scheduler-file", metavar="FILE", help="run on the Dask cluster whose scheduler wrote FILE "
                       "(dask scheduler --scheduler-file FILE; what SLURM deployments share)")
    study.add_argument("--cluster", metavar="FILE", help="start, scale and close the Dask cluster a cluster file "
                       "names (a deployer such as dask_jobqueue.SLURMCluster and its options; docs/deployment.md)")
    study.add_argument("--stop", type=float, metavar="T", help="every run's stop time [s], over the study's")
    study.add_argument("--runs", type=int, metavar="N", help="Monte-Carlo runs per variant, over the study's")
    study.add_argument("--set", "-s", action="append", metavar="COMP.VAR=VALUE", help="a parameter of every run, "
                       "over the study's (repeatable)")
    study.add_argument("--dry-run", action="store_true", help="print the runs, the CPU time they take (from a "
                       "short probe run of each kind) and what would be written; run nothing")
    study.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    study.set_defaults(func=cmd_study)

    info = sub.add_parser("info", help="describe an SSP (components, parameter sets) or one component's variables")
    info.add_argument("targets", nargs="*", metavar="[SSP] [COMPONENT]",
                      help="an SSP archive (*.ssp, default system.ssp) and/or a component whose parameters, "
                           "inputs and outputs to list")
    info.add_argument("--json", action="store_true", help="the system as JSON (for scripts)")
    info.set_defaults(func=cmd_info)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; SIGINT/SIGTERM are handled as described in :class:`Interrupts`."""
    with Interrupts() as interrupts:
        args = build_parser().parse_args(argv)
        return args.func(args, interrupts)


def console_main() -> None:
    """Entry point of the ``vscmg`` command.

    The FMUs run inside this interpreter (pythonfmu): the command ends without interpreter
    teardown once its files are closed (``pythonfmu_fixes.exit_without_teardown``: a late crash in
    someone else's FMU cannot replace the status).  A reader that closes the pipe early
    (``vscmg info | head``) ends the command quietly.
    """
    from vscmg.cli.console import StdoutError, guard_standard_streams
    from vscmg.cosim.pythonfmu_fixes import exit_without_teardown
    from vscmg.user_cache import prepare_matplotlib, remove_temporary_folders

    guard_standard_streams()
    prepare_matplotlib()  # here: a figure drawn in a child process then leaves no folder of its own
    try:
        code = main()
        sys.stdout.flush()
    except BrokenPipeError:
        code = 141  # 128 + SIGPIPE, as a program killed by the closed pipe would report
    except StdoutError as exc:
        print(f"vscmg: error: cannot write to standard output ({exc.strerror}); the files the command wrote "
              "are kept", file=sys.stderr)
        code = 1
    remove_temporary_folders()  # (the exit below skips atexit)
    exit_without_teardown(code)


if __name__ == "__main__":
    console_main()
