"""A run's files written with the machine's second core: a helper process forked before the run.

``vscmg run`` simulates in one thread, so while it runs a second core is idle.  The helper,
forked before the FMUs are loaded (the safest moment to fork), imports matplotlib meanwhile,
follows the results spooled to disk and formats ``results.csv`` as the rows arrive; when the
run ends it formats the last rows, writes ``results.mat`` and draws the figures, while this
process writes ``results.npz``.  This process then moves the CSV and MAT files into place and
writes ``summary.json`` last, as :func:`write_run` does.  The files are the same as
written one after another.

Nothing computed is lost to the helper: if it fails or dies, this process writes what it
did not (and draws the figures); an error of the figures is raised after every result file is
written.  POSIX only (``fork``); elsewhere ``vscmg run`` writes sequentially.
"""

from __future__ import annotations

import os
import select
import signal
from collections.abc import Callable
from pathlib import Path

import numpy as np

from vscmg.imports import import_frozen
from vscmg.pipes import receive, send
from vscmg.results.files import TABLE_FILES, run_folder, summarize, write_result

POLL_SECONDS = 0.05
"""How often the helper looks for new rows in the spool file while the run goes on."""
ROWS_PER_WRITE = 512


class BackgroundWriter:
    """The helper process of one run folder (see the module docstring)."""

    def __init__(self, folder: Path, figures: bool = True):
        self.folder = Path(folder)
        self.part = self.folder / f".results.csv.{os.getpid()}.background"
        self.mat_part = self.folder / f".results.mat.{os.getpid()}.background"
        from_parent, to_child = os.pipe()
        from_child, to_parent = os.pipe()
        pid = os.fork()
        if pid == 0:  # the helper
            os.close(to_child)
            os.close(from_child)
            signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides what an interrupt stops
            report: dict = {"kind": "report"}
            try:
                _helper(from_parent, to_parent, self.part, self.mat_part, report, figures)
            except BaseException as exc:  # noqa: BLE001 - reported to the parent, which carries on
                report["error"] = f"{type(exc).__name__}: {exc}"[:60000]
            finally:
                try:
                    send(to_parent, report)
                finally:
                    os._exit(0)
        os.close(from_parent)
        os.close(to_parent)
        self._pid, self._to_child, self._from_child = pid, to_child, from_child
        self._done = False

    @staticmethod
    def available() -> bool:
        """Whether this platform can fork and has a second CPU to give the helper."""
        return hasattr(os, "fork") and (os.cpu_count() or 1) > 1

    def started(self, columns: list[str], spool: Path) -> None:
        """The run records ``columns`` into ``spool`` (raw float64 rows): the helper may begin."""
        self._tell({"columns": list(columns), "spool": str(spool)})

    def _tell(self, message: dict) -> None:
        try:
            send(self._to_child, message)
        except OSError:  # the helper is gone: finish() does its work here
            pass

    def finish(self, result, label: str, figures: bool, summary: dict, stage: Callable[[str], None]) -> None:
        """Write the run's folder with the helper (``result.data`` is the spooled table)."""
        from vscmg.results.files import write_csv, write_csv_rows, write_mat, write_npz, write_summary
        from vscmg.results.output import current_umask, write_atomic

        data = result.data
        self._tell({"rows": len(data), "meta": result.meta, "label": label, "figures": figures})
        stage("results.npz")
        write_atomic(self.folder / "results.npz", lambda tmp: write_npz(tmp, data, result.meta))
        stage("results.csv")
        # the helper stops the CSV where it is and goes on to the MAT file and the figures;
        # the rows it had not reached are appended here
        csv_done = False
        message = self._next()
        if message is not None and message.get("kind") == "csv" and self.part.is_file():
            with open(self.part, "ab") as f:
                write_csv_rows(f, data, int(message["rows"]), len(data))
            csv_done = True
            message = None
        stage("drawing figures" if figures else "results.mat")
        report = self._wait()
        if not report and message is not None and message.get("kind") == "report":
            report = message  # it failed before the CSV was handed over

        # what the helper did not get to is written here
        for name, part, done, writer in (("results.csv", self.part, csv_done, lambda tmp: write_csv(tmp, data)),
                                         ("results.mat", self.mat_part, report.get("mat"),
                                          lambda tmp: write_mat(tmp, data))):
            if done and part.is_file():
                os.chmod(part, 0o666 & ~current_umask())
                os.replace(part, self.folder / name)
            else:
                write_atomic(self.folder / name, writer)
        figure_error = report.get("figures_error")
        if figures and not report.get("figures") and figure_error is None:
            plots = import_frozen("vscmg.results.plots")  # matplotlib: only when there are figures to draw
            plots.draw_run_figures(result, self.folder, label, stage)  # the helper died before drawing
        stage("summary.json")
        write_atomic(self.folder / "summary.json", lambda tmp: write_summary(tmp, summary))
        if figure_error is not None:
            raise RuntimeError(f"drawing the figures failed: {figure_error}")

    def _next(self) -> dict | None:
        """The helper's next message, or None if it is gone."""
        if self._done:
            return None
        try:
            return receive(self._from_child)
        except (OSError, ValueError):
            return None

    def _wait(self) -> dict:
        """The helper's final report ({} if it died), once it has exited."""
        if self._done:
            return {}
        os.close(self._to_child)
        report = None
        while (message := self._next()) is not None:  # up to its last message, then end of file
            report = message
        os.close(self._from_child)
        os.waitpid(self._pid, 0)
        self._done = True
        return report if report is not None and report.get("kind") == "report" else {}

    def abandon(self) -> None:
        """Stop the helper (end of file on its pipe) and remove what it wrote (safe to call again)."""
        self._wait()
        for part in (self.part, self.mat_part):
            part.unlink(missing_ok=True)


def _helper(inbox: int, outbox: int, part: Path, mat_part: Path, report: dict, figures: bool = True) -> None:
    """The helper's work: CSV rows as they are spooled; at the end of the run it says how far
    it got (the parent writes the rest), then results.mat and the figures (matplotlib is imported
    during the run only when there will be figures)."""
    from vscmg.core.csvfile import header_line
    from vscmg.results.files import write_csv_rows, write_mat
    from vscmg.results.recording import Result

    start = receive(inbox)
    if start is None:
        return  # the run never began
    columns, spool = start["columns"], Path(start["spool"])
    if figures:
        import_frozen("vscmg.results.plots")  # matplotlib imported while the run goes on
    dtype = np.dtype([(c, np.float64) for c in columns])
    done = available = 0
    finish = None
    with open(part, "wb") as f:
        f.write(header_line(columns).encode("utf-8"))
        while finish is None:
            if select.select([inbox], [], [], 0.0 if done < available else POLL_SECONDS)[0]:
                finish = receive(inbox)
                if finish is None:  # the parent gave up or is gone: leave nothing behind
                    f.close()
                    part.unlink(missing_ok=True)
                    return
                break
            available = os.path.getsize(spool) // dtype.itemsize
            if done < available:  # one block at a time, so that the end of the run is seen soon
                stop = min(available, done + ROWS_PER_WRITE)
                rows = np.memmap(spool, dtype=dtype, mode="r", offset=done * dtype.itemsize, shape=(stop - done,))
                write_csv_rows(f, rows, 0, len(rows))
                del rows
                done = stop
    send(outbox, {"kind": "csv", "rows": done})
    data = np.memmap(spool, dtype=dtype, mode="r", shape=(finish["rows"],)) if finish["rows"] else \
        np.zeros(0, dtype=dtype)
    write_mat(mat_part, data)
    report["mat"] = True
    if finish["figures"]:
        try:
            plots = import_frozen("vscmg.results.plots")
            plots.draw_run_figures(Result(data, finish["meta"]), part.parent, finish["label"], lambda name: None,
                                   parallel=True)
        except Exception as exc:  # noqa: BLE001 - reported as the figures' error
            report["figures_error"] = f"{type(exc).__name__}: {exc}"
            return
        report["figures"] = True


def write_run(result, out, label: str, figures: bool = True, stage: Callable[[str], None] | None = None,
              helper: BackgroundWriter | None = None, tables=tuple(TABLE_FILES)) -> dict:
    """A run's folder as ``vscmg run`` writes it: the summary (into ``result.meta``), the result
    files, then response.png and power.png titled with ``label`` (unless ``figures`` is false).
    Returns the summary.

    ``helper``: a :class:`vscmg.results.writer.BackgroundWriter` started before the run, which has been
    formatting the CSV meanwhile and draws the figures while this process writes the binary
    files (the same files)."""
    stage = stage or (lambda name: None)
    summary = result.meta["summary"] = summarize(result)
    draw = figures and len(result.data) > 1
    if helper is not None:
        helper.finish(result, label, draw, summary, stage)
        return summary
    write_result(result, out, summary, stage=stage, tables=tables)
    if draw:
        plots = import_frozen("vscmg.results.plots")  # matplotlib: only when there are figures to draw
        plots.draw_run_figures(result, run_folder(out), label, stage)
    return summary
