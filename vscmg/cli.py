"""Command line: ``vscmg run``, ``vscmg compare`` and ``vscmg info``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import __version__


class _Progress:
    """A one-line progress bar on stderr (only when stderr is a terminal)."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.last = -1

    def __call__(self, done: float, total: float) -> None:
        if not self.enabled:
            return
        pct = int(100 * done / total)
        if pct != self.last:
            self.last = pct
            bar = "#" * (pct // 4)
            sys.stderr.write(f"\r[{bar:<25}] {pct:3d}%  t = {done:.1f} / {total:.1f} s")
            if pct >= 100:
                sys.stderr.write("\n")
            sys.stderr.flush()


def _fail(message: str, code: int = 2) -> int:
    print(f"vscmg: error: {message}", file=sys.stderr)
    return code


def _replacements(items: list[str]) -> dict[str, str]:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"--replace '{item}': expected Component=path/to/file.fmu")
        name, path = item.split("=", 1)
        out[name.strip()] = path.strip()
    return out


def _output_dir(requested: str | None, parameter_set: str | None, overwrite: bool) -> Path:
    if requested:
        out = Path(requested)
        if (out / "summary.json").exists() and not overwrite:
            raise ValueError(f"'{out}' already holds results; choose another --out or pass --overwrite")
        return out
    base = Path("results") / (parameter_set or "run")
    out, k = base, 2
    while out.exists():
        out = base.with_name(f"{base.name}-{k}")
        k += 1
    return out


def cmd_run(args) -> int:
    from .master import ConfigurationError, Master, SimulationError, parse_assignments
    from .results import summarize, write_result

    try:
        overrides = parse_assignments(args.set)
        replace = _replacements(args.replace)
        if args.step is not None and args.step <= 0:
            raise ValueError(f"--step must be positive, got {args.step:g}")
        if args.stop is not None and args.stop <= args.start:
            raise ValueError(f"--stop {args.stop:g} must be after the start time {args.start:g}")
        master = Master(args.ssp, args.parameters, overrides, replace)
        out = _output_dir(args.out, master.parameter_set_name, args.overwrite)
    except (ConfigurationError, ValueError) as exc:
        return _fail(str(exc))
    progress = _Progress(sys.stderr.isatty() and not args.quiet)
    failed = None
    try:
        result = master.run(stop_time=args.stop, step=args.step, start_time=args.start,
                            output_interval=args.output_interval, mode=args.mode, progress=progress)
    except ConfigurationError as exc:
        return _fail(str(exc))
    except SimulationError as exc:
        failed, result = exc, exc.result
    summary = summarize(result)
    write_result(result, out, summary)
    if not args.no_plots and len(result.data) > 1:
        from .plots import power_figure, response_figure

        label = f"{master.parameter_set_name or 'run'}" + (" (incomplete)" if failed else "")
        response_figure(result, out / "response.png", f"VSCMG Workbench: {label}")
        if "Plant.P_W" in result.data.dtype.names and "Reference.P_ref" in result.data.dtype.names:
            power_figure(result, out / "power.png", f"Power tracking: {label}")
    if failed is not None:
        print(f"vscmg: error: {failed} (results up to t = {result.data['time'][-1] if len(result.data) else '-'}"
              f" s written to {out}, marked incomplete)", file=sys.stderr)
        return 1
    if not args.quiet:
        keys = ("attitude_error_final_deg", "settling_time_s", "peak_gimbal_rate_deg_s",
                "power_tracking_error_max_W", "momentum_drift_rel", "wall_time_s")
        shown = ", ".join(f"{k} = {summary[k]:.4g}" if isinstance(summary.get(k), float) else f"{k} = {summary.get(k)}"
                          for k in keys if k in summary)
        print(f"wrote {out}: {shown}")
    return 0


def cmd_compare(args) -> int:
    from .plots import compare_figures
    from .results import load_result

    try:
        results = [load_result(p) for p in args.runs]
    except (FileNotFoundError, ValueError, OSError) as exc:
        return _fail(str(exc))
    labels = args.labels or [Path(p).name for p in args.runs]
    if len(labels) != len(results):
        return _fail(f"--labels needs {len(results)} names, got {len(labels)}")
    out = Path(args.out)
    paths = compare_figures(results, labels, out)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def cmd_reference_table(args) -> int:
    from .fmi import FmuError
    from .master import ConfigurationError, parse_assignments
    from .reference_table import export_reference

    try:
        path = export_reference(args.ssp, args.out, args.stop, args.step, args.parameters,
                                parse_assignments(args.set), args.start)
    except (ConfigurationError, FmuError, ValueError) as exc:
        return _fail(str(exc))
    print(f"wrote {path}")
    return 0


def cmd_info(args) -> int:
    from .ssp import SspError, read_system

    try:
        system = read_system(args.ssp)
    except SspError as exc:
        return _fail(str(exc))
    info = {
        "components": {name: {"source": c.source, "connectors": len(c.connectors)}
                       for name, c in system.components.items()},
        "connections": len(system.connections),
        "parameter_sets": list(system.parameter_sets),
        "default_parameter_set": system.default_parameter_set,
        "stop_time": system.stop_time,
        "step": system.step,
    }
    print(json.dumps(info, indent=2))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vscmg", description="VSCMG Workbench: co-simulate the SSP system.")
    parser.add_argument("--version", action="version", version=f"vscmg {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a scenario and write results and figures")
    run.add_argument("ssp", nargs="?", default="system.ssp", help="SSP archive (default: system.ssp)")
    run.add_argument("--parameters", "-p", metavar="NAME", help="parameter set in the SSP (default: its default)")
    run.add_argument("--set", "-s", action="append", metavar="COMP.VAR=VALUE", help="override a parameter")
    run.add_argument("--start", type=float, default=0.0, metavar="T0", help="start time [s] (default 0)")
    run.add_argument("--stop", type=float, metavar="T", help="stop time [s] (default: the SSP's)")
    run.add_argument("--step", type=float, metavar="H", help="communication step [s] (default: the SSP's)")
    run.add_argument("--output-interval", type=float, metavar="DT", help="record every DT seconds (multiple of H)")
    run.add_argument("--mode", choices=("propagate", "jacobi"), default="propagate",
                     help="propagate feedthrough at each point (default) or Jacobi exchange")
    run.add_argument("--replace", "-r", action="append", metavar="COMP=FMU", help="swap a component's FMU")
    run.add_argument("--out", "-o", metavar="DIR", help="output folder (default: results/<parameter set>[-N])")
    run.add_argument("--overwrite", action="store_true", help="allow writing into a folder that holds results")
    run.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    run.add_argument("--quiet", "-q", action="store_true", help="no progress bar or summary line")
    run.set_defaults(func=cmd_run)

    compare = sub.add_parser("compare", help="overlay runs channel by channel (thesis Figs. 6.3/6.4)")
    compare.add_argument("runs", nargs="+", metavar="RUN", help="run folders written by 'vscmg run'")
    compare.add_argument("--labels", nargs="+", help="legend names (default: folder names)")
    compare.add_argument("--out", "-o", default="results/compare", help="output folder (default results/compare)")
    compare.set_defaults(func=cmd_compare)

    table = sub.add_parser("reference-table", help="write a Reference's output as a table that mode 'table' reads")
    table.add_argument("ssp", nargs="?", default="system.ssp")
    table.add_argument("--parameters", "-p", metavar="NAME", help="parameter set (default: the SSP's default)")
    table.add_argument("--set", "-s", action="append", metavar="COMP.VAR=VALUE", help="override a parameter")
    table.add_argument("--start", type=float, default=0.0)
    table.add_argument("--stop", type=float, required=True, metavar="T")
    table.add_argument("--step", type=float, default=1.0, metavar="H", help="table spacing [s] (default 1)")
    table.add_argument("--out", "-o", required=True, metavar="CSV")
    table.set_defaults(func=cmd_reference_table)

    info = sub.add_parser("info", help="describe an SSP: components, connections, parameter sets")
    info.add_argument("ssp", nargs="?", default="system.ssp")
    info.set_defaults(func=cmd_info)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


def console_main() -> None:
    """Entry point of the ``vscmg`` command.

    The FMUs run inside this interpreter (pythonfmu), and an instance that failed cannot be
    freed (pythonfmu crashes when it is), so the command ends without interpreter teardown
    once its files are closed and its output flushed: a late crash cannot replace the status.
    """
    import os

    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    console_main()
