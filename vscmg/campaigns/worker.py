"""A campaign's worker side: one run of a study in a worker process (vscmg.campaigns.campaign
sends it), with the shipped SSP and FMUs copied once per worker machine (or per local cluster)."""

from __future__ import annotations

import errno
import os
import re
import tempfile
import time
import traceback
from pathlib import Path

from vscmg.campaigns.cluster import WORKER_CACHE_VARIABLE
from vscmg.campaigns.study import RunSpec


def _materialise(name: str, digest: str, data: bytes) -> Path:
    """A local copy of a shipped file (by digest, written once per worker machine, or per local
    cluster: WORKER_CACHE_VARIABLE)."""
    default = Path(tempfile.gettempdir()) / f"vscmg-worker-{os.getuid() if hasattr(os, 'getuid') else 'user'}"
    folder = Path(os.environ.get(WORKER_CACHE_VARIABLE) or default) / digest[:24]
    path = folder / name
    if not path.is_file():
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f".{name}.{os.getpid()}.tmp"
        tmp.write_bytes(data)
        os.replace(tmp, path)
    return path


def execute_run(spec: RunSpec, ssp: tuple[str, bytes], replace: dict[str, tuple[str, bytes]],
                outputs: tuple[str, ...] = ("npz", "mat", "csv", "figures"),
                files: dict[str, tuple[str, str, bytes]] | None = None, place: str | None = None) -> dict:
    """Run one spec in this process (on a worker) and return its summary and files.

    ``outputs``: what its folder holds besides summary.json (a study's ``outputs``).
    ``files``: parameter -> (file name, digest, bytes) of the files its overrides name (tables),
    written here and named instead (no shared filesystem needed).  ``place``: the run's folder
    where this worker can write it (a local cluster): the files go there, each complete or not
    at all, and nothing comes back but the summary; otherwise their bytes come back too.  Never raises for
    a failing run: the error is returned, with the files written up to it."""
    from dataclasses import replace as replaced

    if files:
        local = {param: str(_materialise(name, digest, data)) for param, (name, digest, data) in files.items()}
        spec = replaced(spec, overrides={**spec.overrides, **local})
    from vscmg.cosim.master import Master
    from vscmg.cosim.service import simulate
    from vscmg.errors import ConfigurationError
    from vscmg.results.recording import SpoolRecorder
    from vscmg.results.writer import write_run

    t0 = time.perf_counter()
    ssp_path = _materialise("system.ssp", ssp[0], ssp[1])
    replacements = {comp: str(_materialise(f"{comp}.fmu", digest, data)) for comp, (digest, data) in replace.items()}
    out: dict = {"files": {}, "error": None, "summary": {}}
    master = None
    # beside the run's folder where it is written in place (one filesystem: the files move in
    # atomically), else anywhere
    scratch = None if place is None else Path(place).parent
    try:
        if scratch is not None:
            scratch.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix=".vscmg-run-", dir=scratch) as tmp:
            recorder = SpoolRecorder(Path(tmp) / ".results.spool")
            settings = {"stop_time": spec.stop, "step": spec.step, "output_interval": spec.output_interval,
                        "mode": spec.mode, "rates": spec.rates}
            try:
                # the SSP's FMUs extracted once beside this worker's copy of it (named by its digest)
                master = Master(ssp_path, spec.parameters, dict(spec.overrides), replacements,
                                extract_to=ssp_path.parent / "members")
                # the FMUs in a child process where it can fork: a crash or hang fails this run only
                timeout = DEFAULT_STEP_TIMEOUT if spec.step_timeout is None else spec.step_timeout
                result, failed = simulate(master, recorder, step_timeout=timeout, **settings)
                if failed is not None:
                    out["error"] = str(failed)
            except (ConfigurationError, ValueError) as exc:
                out["error"] = str(exc)
                return out
            finally:
                if master is not None:
                    master.close()
            out["summary"] = write_run(result, Path(tmp), spec.label, "figures" in outputs,
                                       tables=[o for o in outputs if o != "figures"])
            del result
            recorder.discard()
            made = [p for p in Path(tmp).iterdir() if p.is_file()]
            if place is not None:  # same filesystem: moved into the run's folder, nothing shipped
                folder = Path(place)
                folder.mkdir(parents=True, exist_ok=True)
                for p in made:
                    os.replace(p, folder / p.name)
            else:
                out["files"] = {p.name: p.read_bytes() for p in made}
    except Exception as exc:  # anything else: record it, the campaign goes on
        if isinstance(exc, OSError) and exc.errno == errno.ENOSPC:
            where = scratch or tempfile.gettempdir()
            out["error"] = f"no space left on the disk of '{where}' while writing the run's files"
        else:
            out["error"] = f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}"
    if out["error"] and scratch is not None:  # the scratch folder's name is the run's own: say where it was
        out["error"] = re.sub(re.escape(str(scratch)) + r"/\.vscmg-run-[^/'\s]*", str(scratch), out["error"])
    out["wall_s"] = time.perf_counter() - t0
    return out


DEFAULT_STEP_TIMEOUT = 300.0
"""Seconds one FMI call of a campaign's run may take unless the study sets ``step_timeout``: a hung
FMU fails its run instead of holding a worker for ever (the workbench's calls take milliseconds)."""
