"""Running a study: every run on a Dask worker, results back to the client, resumable.

Each run executes in a worker process (one thread per worker: pythonfmu FMUs share their
process's interpreter) with the master in-process, exactly as ``vscmg run`` does.  Workers of
a local cluster write each run's files into its folder themselves; the workers of a remote
cluster send them back to the client through Dask, so they need no shared filesystem (a
Monte-Carlo run keeps only its summary: ~8 KB).  The SSP and any replacement FMU travel as
bytes (cached on each worker by their digest); each finished task is released, so neither
the workers nor the scheduler keep outcomes.  The client writes ``DIR/runs/<run>/`` (what ``vscmg run`` writes, plus
``run.json`` with the run's content hash and status), and rewrites ``DIR/summary.csv`` and
``DIR/summary.md`` as runs finish.  A rerun into the same DIR skips every run whose
``run.json`` has the same hash and status ``done``; failed and missing runs run again.

Local execution starts a ``distributed.LocalCluster`` with one worker per core;
``scheduler="tcp://HOST:PORT"`` sends the same tasks to an existing cluster.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from vscmg.campaigns.cluster import connect
from vscmg.campaigns.frames import number_or_text, parquet_available
from vscmg.campaigns.preflight import check_values
from vscmg.campaigns.study import RunSpec, Study, content_hash, expand, file_digest
from vscmg.campaigns.worker import execute_run
from vscmg.errors import CampaignError
from vscmg.results.metrics import SETTLING_THRESHOLD_DEG, fraction_interval
from vscmg.results.output import write_atomic

RUNS_DIR = "runs"
STAT_METRICS_SKIP = ("completed",)


@dataclass
class RunRecord:
    """What the client knows about one run."""

    spec: RunSpec
    hash: str
    status: str = "pending"  # pending | done | failed | skipped (done earlier)
    summary: dict = field(default_factory=dict)
    error: str | None = None
    wall_s: float | None = None


TABLES_EVERY_S = 2.0
"""summary.csv/.md (and statistics.csv) are rewritten at most this often while runs finish, and
once at the end: each rewrite reads every record, so writing them per run made a campaign's
client cost grow with the square of its runs."""


# -- client side ----------------------------------------------------------------------------
class Campaign:
    """A study's runs in an output folder; ``run()`` executes what is not done yet."""

    def __init__(self, study: Study, ssp: str | Path, out: str | Path, ssp_by_units: dict[int, Path] | None = None,
                 checked_system=None):
        """``checked_system``: the SSP's structures (vscmg.cosim.ssp.read_all_structures) the caller
        has already checked the study against (check_against_system); else read and checked here."""
        from vscmg.campaigns.study import check_against_system, load_study
        from vscmg.cosim.ssp import read_all_structures, read_parameter_set, string_parameters, system_parameter_values
        from vscmg.results.files import SUMMARY_METRICS

        if not isinstance(study, Study):
            study = load_study(study)  # a built-in study's name, a study file or a dict of its entries
        for label, value in (("ssp", ssp), ("out", out)):
            if not isinstance(value, (str, os.PathLike)):
                raise CampaignError(f"Campaign: {label} must be a path (str or pathlib.Path); got "
                                    f"{type(value).__name__} {value!r:.60}")
        self.study, self.out = study, Path(out)
        self.ssp = {4: Path(ssp)}
        self.ssp.update(ssp_by_units or {})
        system = checked_system
        if system is None:
            system = read_all_structures(self.ssp[4])
            check_against_system(study, system, SUMMARY_METRICS)
        self.file_parameters = string_parameters(system)
        base_values: dict[str, dict[str, str]] = {}
        for pset in {v.get("parameters", study.base.get("parameters")) for v in study.variants}:
            name = pset if pset is not None else system.default_parameter_set
            values = {} if name is None else {full: text for full, _, text in read_parameter_set(system, name)}
            base_values[pset] = {**system_parameter_values(system, values), **values}
        self.specs = expand(study, base_values)
        missing = sorted({s.units for s in self.specs} - set(self.ssp))
        if missing:
            raise ValueError(f"study '{study.name}' needs the {missing}-unit system (build it with vscmg build-fmus "
                             "--vscmgs N, or let 'vscmg study' build it)")
        self._digests: dict[Path, str] = {}
        self.records = [RunRecord(spec, self._hash(spec)) for spec in self.specs]

    def _digest(self, path: Path) -> str:
        path = Path(path).resolve()
        if path not in self._digests:
            self._digests[path] = file_digest(path)
        return self._digests[path]

    def _hash(self, spec: RunSpec) -> str:
        return content_hash(spec, self._digest(self.ssp[spec.units]),
                            {c: self._digest(Path(p)) for c, p in spec.replace.items()},
                            {param: self._digest(path) for param, path in self.data_files(spec).items()})

    def data_files(self, spec: RunSpec) -> dict[str, Path]:
        """The files the run's parameters name (String parameters: tables), where they exist here;
        a name that does not is left to the FMU (which also looks in its resources)."""
        return {param: Path(value) for param, value in spec.overrides.items()
                if param in self.file_parameters and value and Path(value).is_file()}

    def run_dir(self, record: RunRecord) -> Path:
        return self.out / RUNS_DIR / record.spec.name

    def _remove_stale_scratch(self) -> None:
        """The run folders' scratch (``.vscmg-run-*``, where a worker writes a run before it moves
        the files in) left by a campaign that was killed: this one owns the output folder (its
        lock), so none of them belongs to a run under way."""
        import shutil

        for scratch in (self.out / RUNS_DIR).glob(".vscmg-run-*"):
            if scratch.is_dir() and not scratch.is_symlink():
                shutil.rmtree(scratch, ignore_errors=True)

    def _load_previous(self) -> None:
        for rec in self.records:
            path = self.run_dir(rec) / "run.json"
            if not path.is_file():
                continue
            try:
                old = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            if old.get("hash") == rec.hash and old.get("status") == "done":
                rec.status, rec.summary, rec.wall_s = "skipped", old.get("summary", {}), old.get("wall_s")

    def pending(self) -> list[RunRecord]:
        return [r for r in self.records if r.status not in ("done", "skipped")]

    def run(self, workers: int | None = None, scheduler=None,
            progress: Callable[[int, int, float], None] | None = None,
            should_stop: Callable[[], bool] | None = None,
            on_start: Callable[..., None] | None = None,
            scheduler_file: str | os.PathLike | None = None,
            cluster_file: str | os.PathLike | None = None) -> list[RunRecord]:
        """Execute the pending runs, then draw the study's figures; returns every record (stops early,
        without figures, when ``should_stop()``).  ``scheduler``: an address (``tcp://host:8786``,
        ``tls://``, ``host:port``), a ``distributed.Client`` or a Dask cluster object (a
        dask-jobqueue or dask-kubernetes cluster: the caller scales and closes it); or
        ``scheduler_file``, or ``cluster_file`` (a deployer the campaign starts, scales and closes:
        vscmg.campaigns.deployers); none: ``workers`` local processes.  ``on_start(runs to do,
        dashboard address or None)`` once the workers are there."""
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
            raise CampaignError(f"Campaign.run: workers must be a whole number >= 1 or None; got {workers!r:.60}")
        self._load_previous()
        todo = self.pending()
        connection = client = cluster = None
        if todo:  # values tried and connected before anything is written: a bad value writes nothing
            check_values(self.study.source, [r.spec for r in todo], self.ssp, self.study.dispersions)
            connection = connect(workers, scheduler, scheduler_file, cluster_file)
            client, cluster = connection.client, connection.cluster
        if on_start is not None:
            on_start(len(todo), connection.dashboard if connection is not None else None)
        try:
            self.out.mkdir(parents=True, exist_ok=True)
            (self.out / RUNS_DIR).mkdir(exist_ok=True)
            self._remove_stale_scratch()
            self.write_tables()
            if not todo:
                self.write_tables(final=True)
                self.figures()
                return self.records
            shipped = {}
            for units in {r.spec.units for r in todo}:
                path = self.ssp[units]
                shipped[units] = client.scatter((self._digest(path), path.read_bytes()), broadcast=True)
            fmus = {}
            for rec in todo:
                for p in rec.spec.replace.values():
                    key = Path(p).resolve()
                    if key not in fmus:
                        fmus[key] = (self._digest(key), key.read_bytes())
            futures = {}
            for rec in todo:
                replace = {c: fmus[Path(p).resolve()] for c, p in rec.spec.replace.items()}
                files = {param: (path.name, self._digest(path), path.read_bytes())
                         for param, path in self.data_files(rec.spec).items()}
                place = str(self.run_dir(rec).resolve()) if cluster is not None else None
                fut = client.submit(execute_run, rec.spec, shipped[rec.spec.units], replace,
                                    self.study.outputs, files, place, key=f"vscmg-{rec.spec.name}-{rec.hash}",
                                    pure=False)
                futures[fut] = rec
            t0, done = time.perf_counter(), 0
            last_tables = t0
            pending = set(futures)
            lost: str | None = None  # why the scheduler went away, where it did
            while pending and not (should_stop is not None and should_stop()) and lost is None:
                ready = [f for f in pending if f.done()]
                if not ready:
                    time.sleep(0.1)
                    continue
                for fut in ready:
                    pending.discard(fut)
                    rec = futures.pop(fut)
                    try:
                        outcome = fut.result()
                    except Exception as exc:  # the worker died or the task could not run
                        if _scheduler_lost(exc, client):  # the run stays pending: a rerun runs it
                            lost = f"{type(exc).__name__}: {' '.join(str(exc).split())[:160]}"
                            break
                        outcome = {"files": {}, "summary": {}, "error": f"{type(exc).__name__}: {exc}",
                                   "wall_s": None}
                    fut.release()  # the worker forgets the outcome (its memory stays flat over a campaign)
                    self._store(rec, outcome)
                    del outcome
                    done += 1
                    if time.perf_counter() - last_tables >= TABLES_EVERY_S or not pending:
                        self.write_tables()
                        last_tables = time.perf_counter()
                    if progress is not None:
                        progress(done, len(todo), time.perf_counter() - t0)
            for fut in futures:
                if not fut.done():
                    fut.cancel()
            if lost is not None:
                self.write_tables()
                left = sum(r.status == "pending" for r in self.records)
                raise CampaignError(f"the scheduler went away after {done} of {len(todo)} runs ({lost}); the "
                                    f"finished runs are kept: with the cluster back, rerun the same command to run "
                                    f"the {left} others")
        finally:
            if connection is not None:
                connection.close()
        self.write_tables(final=True)
        if not (should_stop is not None and should_stop()):
            self.figures()
        return self.records

    def _store(self, rec: RunRecord, outcome: dict) -> None:
        folder = self.run_dir(rec)
        folder.mkdir(parents=True, exist_ok=True)
        for name, data in outcome.get("files", {}).items():
            write_atomic(folder / name, lambda tmp, data=data: Path(tmp).write_bytes(data))
        rec.summary, rec.error, rec.wall_s = outcome.get("summary", {}), outcome.get("error"), outcome.get("wall_s")
        rec.status = "failed" if rec.error or not rec.summary.get("completed", False) else "done"
        if rec.status == "failed" and not rec.error:
            rec.error = rec.summary.get("error") or "the run did not complete"
        info = {"name": rec.spec.name, "hash": rec.hash, "status": rec.status, "error": rec.error,
                "wall_s": rec.wall_s, "spec": asdict(rec.spec), "summary": rec.summary,
                "rerun": rerun_command(self, rec)}
        write_atomic(folder / "run.json",
                     lambda tmp: Path(tmp).write_text(json.dumps(info, indent=1, default=str, allow_nan=False)))

    # -- tables and figures -------------------------------------------------------------------
    def parameter_columns(self) -> list[str]:
        """The parameters the study sets, sweeps or disperses (``Component.variable`` names, in the
        order they first appear): one column each in the summary tables."""
        seen: dict[str, None] = {}
        for rec in self.records:
            for name in rec.spec.overrides:
                seen.setdefault(name, None)
        return list(seen)

    def rows(self) -> list[dict]:
        out = []
        parameters = self.parameter_columns()
        for rec in self.records:
            row = {"run": rec.spec.name, "variant": rec.spec.variant, "status": rec.status,
                   "overrides": rec.spec.describe()}
            for name in parameters:
                row[name] = number_or_text(rec.spec.overrides.get(name, ""))
            for m in self.study.metrics:
                value = rec.summary.get(m)
                row[m] = "" if value is None else value
            row["error"] = (rec.error or "").splitlines()[0] if rec.error else ""
            out.append(row)
        return out

    def to_pandas(self):
        """The summary table as a pandas DataFrame indexed by run: variant, status, one column per
        parameter the study sets, sweeps or disperses, each metric, the error."""
        from vscmg.campaigns.frames import summary_frame

        return summary_frame(self.rows(), self.table_columns(), (*self.parameter_columns(), *self.study.metrics))

    def _repr_html_(self) -> str:
        """Jupyter's view of a campaign: how many runs are done, and its summary table."""
        import html

        done = sum(r.status in ("done", "skipped") for r in self.records)
        failed = sum(r.status == "failed" for r in self.records)
        head = html.escape(f"study {self.study.name}: {done} of {len(self.records)} runs finished, {failed} failed "
                           f"({self.out})")
        try:
            table = self.to_pandas().to_html(max_rows=40)
        except ImportError:  # without pandas: the Markdown table as text
            table = f"<pre>{html.escape(self.markdown(self.rows()))}</pre>"
        return f"<div><b>{head}</b>{table}</div>"

    def table_columns(self) -> list[str]:
        return ["run", "variant", "status", "overrides", *self.parameter_columns(), *self.study.metrics, "error"]

    def write_tables(self, final: bool = False) -> None:
        """summary.csv, summary.md (and statistics.csv); with ``final``, also summary.parquet where
        pandas and pyarrow are installed (the ``analysis`` extra)."""
        rows = self.rows()
        columns = self.table_columns()
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
        write_atomic(self.out / "summary.csv", lambda tmp: Path(tmp).write_text(buf.getvalue(), encoding="utf-8"))
        write_atomic(self.out / "summary.md", lambda tmp: Path(tmp).write_text(self.markdown(rows), encoding="utf-8"))
        if self.study.runs is not None:
            self.write_statistics()
        if final and parquet_available():
            frame = self.to_pandas()
            try:
                write_atomic(self.out / "summary.parquet", lambda tmp: frame.to_parquet(tmp, engine="pyarrow"))
            except (ValueError, TypeError) as exc:  # pyarrow's type errors: the CSV holds the table
                import warnings

                warnings.warn(f"summary.parquet not written ({type(exc).__name__}: {exc}); summary.csv has the "
                              "table", stacklevel=2)

    def write_statistics(self) -> None:
        """statistics.csv: one row per numeric metric over the finished runs."""
        sbuf = io.StringIO()
        w = csv.writer(sbuf)
        w.writerow(["metric", "runs", "mean", "std", "p5", "p50", "p95", "min", "max"])
        for m, s in self.statistics().items():
            w.writerow([m, s["runs"], *(s[k] for k in ("mean", "std", "p5", "p50", "p95", "min", "max"))])
        write_atomic(self.out / "statistics.csv", lambda tmp: Path(tmp).write_text(sbuf.getvalue(), encoding="utf-8"))

    def statistics(self) -> dict[str, dict]:
        """mean, std and 5/50/95 % percentiles of each numeric metric over the finished runs."""
        finished = [r for r in self.records if r.status in ("done", "skipped")]
        out = {}
        for m in self.study.metrics:
            if m in STAT_METRICS_SKIP:
                continue
            values = np.array([r.summary[m] for r in finished if isinstance(r.summary.get(m), (int, float))
                               and not isinstance(r.summary.get(m), bool)], dtype=float)
            if len(values) == 0:
                continue
            p5, p50, p95 = np.percentile(values, [5, 50, 95])
            out[m] = {"runs": len(values), "mean": float(values.mean()), "std": float(values.std(ddof=1))
                      if len(values) > 1 else 0.0, "p5": float(p5), "p50": float(p50), "p95": float(p95),
                      "min": float(values.min()), "max": float(values.max())}
        return out

    def settled(self) -> tuple[int, int]:
        """(runs that settled, finished runs): settled = a settling time in the summary (the error
        stayed below the threshold from then to the end of the run)."""
        finished = [r for r in self.records if r.status in ("done", "skipped")]
        return sum(isinstance(r.summary.get("settling_time_s"), (int, float)) for r in finished), len(finished)

    def worst(self, metric: str = "attitude_error_final_deg", count: int = 5) -> list[RunRecord]:
        finished = [r for r in self.records if isinstance(r.summary.get(metric), (int, float))]
        failed = [r for r in self.records if r.status == "failed"]
        return failed + sorted(finished, key=lambda r: -r.summary[metric])[:count]

    def markdown(self, rows: list[dict]) -> str:
        s = self.study
        lines = [f"# Study `{s.name}`", "", s.description, "",
                 f"{sum(r['status'] in ('done', 'skipped') for r in rows)} of {len(rows)} runs finished "
                 f"({sum(r['status'] == 'failed' for r in rows)} failed).", ""]
        shown = [m for m in s.metrics if m != "completed"]
        lines.append("| run | " + " | ".join(shown) + " |")
        lines.append("|---|" + "---|" * len(shown))
        for r in rows:
            cells = [_fmt(r.get(m)) for m in shown]
            lines.append(f"| {r['run']} ({r['status']}) | " + " | ".join(cells) + " |")
        if s.runs is not None:
            stats = self.statistics()
            lines += ["", "## Statistics", "", "| metric | runs | mean | std | p5 | p50 | p95 |", "|---|---|---|---|"
                      "---|---|---|"]
            for m, st in stats.items():
                lines.append(f"| {m} | {st['runs']} | " + " | ".join(_fmt(st[k]) for k in ("mean", "std", "p5", "p50",
                                                                                           "p95")) + " |")
            settled, done = self.settled()
            if done:
                low, high = fraction_interval(settled, done)
                lines += ["", f"Settled to {SETTLING_THRESHOLD_DEG:g} deg within the run: {settled} of {done} finished "
                          f"runs ({100.0 * settled / done:.1f} %; 95 % confidence interval of the fraction over all "
                          f"such runs {100.0 * low:.1f}–{100.0 * high:.1f} %, Clopper–Pearson)."]
            lines += ["", "## Worst runs (rerun one alone)", ""]
            for rec in self.worst():
                value = rec.summary.get("attitude_error_final_deg")
                lines.append(f"- `{rec.spec.name}` ({rec.status}, final error {_fmt(value)} deg): "
                             f"`{rerun_command(self, rec)}`")
        failed = [r for r in rows if r["status"] == "failed"]
        if failed:
            lines += ["", "## Failed runs", ""] + [f"- `{r['run']}`: {r['error']}" for r in failed]
        return "\n".join(lines) + "\n"

    def figures(self) -> list[Path]:
        """The study's overlay figures (one colour per variant) and, for Monte Carlo, histograms."""
        from vscmg.cosim.ssp import connector_units, read_all_structures
        from vscmg.imports import import_frozen
        from vscmg.results.files import load_result

        plots = import_frozen("vscmg.results.overlays")  # matplotlib
        paths = []
        units = connector_units(read_all_structures(self.ssp[4]))  # the same names for any number of units
        finished = [r for r in self.records if r.status in ("done", "skipped")]
        if self.study.runs is None:
            for fig in self.study.figures:
                chosen = [r for r in finished if not fig.variants or r.spec.variant in fig.variants]
                if fig.kind == "overlay":  # drawn from the runs' tables
                    chosen = [r for r in chosen if (self.run_dir(r) / "results.npz").is_file()]
                if not chosen:
                    continue
                path = self.out / f"{fig.name}.png"
                labels = [r.spec.label for r in chosen]
                if fig.kind == "work-precision":
                    paths.append(plots.work_precision_figure(labels, [r.summary.get("wall_time_s") for r in chosen],
                                                             [r.summary.get("momentum_drift_rel") for r in chosen],
                                                             path, fig.title))
                    continue
                results = [load_result(self.run_dir(r) / "results.npz") for r in chosen]
                paths.append(plots.overlay_figure(results, labels, list(fig.signals), fig.title or fig.name, path,
                                                  units=units))
        else:
            stats = self.statistics()
            metrics = [m for m in stats if m != "wall_time_s"]
            values = {m: [r.summary[m] for r in finished if isinstance(r.summary.get(m), (int, float))]
                      for m in metrics}
            if metrics:
                paths.append(plots.histogram_figure(values, f"{self.study.name}: {len(finished)} runs",
                                                    self.out / "histograms.png"))
        return paths


def _scheduler_lost(exc: Exception, client) -> bool:
    """Whether a run's future failed because the client lost its scheduler (not the run's doing)."""
    if "scheduler-connection-lost" in str(exc):
        return True
    return getattr(client, "status", "running") not in ("running", "connecting", "newly-created")


def _fmt(value) -> str:
    if value is None or value == "":
        return "—"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        return "—" if not math.isfinite(value) else f"{value:.4g}"
    return str(value)


def rerun_command(campaign: Campaign, rec: RunRecord) -> str:
    """One ``vscmg run`` command line that repeats this run alone."""
    import shlex

    spec = rec.spec
    parts = ["vscmg", "run", str(campaign.ssp[spec.units])]
    if spec.parameters:
        parts += ["-p", spec.parameters]
    for k, v in spec.overrides.items():
        parts += ["--set", f"{k}={v}"]
    for comp, path in spec.replace.items():
        parts += ["--replace", f"{comp}={path}"]
    for flag, value in (("--stop", spec.stop), ("--step", spec.step), ("--output-interval", spec.output_interval)):
        if value is not None:
            parts += [flag, repr(float(value))]
    for comp, step in spec.rates.items():
        parts += ["--rate", f"{comp}={float(step)!r}"]
    if spec.mode:
        parts += ["--mode", spec.mode]
    parts += ["--out", str(campaign.out / "rerun" / spec.name)]
    return " ".join(shlex.quote(p) for p in parts)
