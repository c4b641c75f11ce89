"""Where a campaign's runs go: local worker processes or an existing Dask cluster, reached
with clear errors (a wrong address, a peer that is not a scheduler, a worker count beyond the
cores)."""

from __future__ import annotations

import logging
import os
import signal
import sys
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from vscmg.errors import CampaignError
from vscmg.user_cache import temporary_folder

SCHEDULER_TIMEOUT = 5.0
"""Seconds a scheduler gets to answer (a TCP connection first, then Dask's handshake)."""


def worker_count(requested: int | None) -> tuple[int, str | None]:
    """Local workers to start, and a note when the request was reduced to the machine's cores."""
    cores = os.cpu_count() or 1
    if requested is None:
        return cores, None
    if requested < 1:
        raise CampaignError(f"--workers must be at least 1, got {requested}")
    if requested > cores:
        return cores, f"--workers {requested} reduced to {cores}, the cores of this machine (one run each)"
    return requested, None


def check_scheduler_address(address: str) -> tuple[str, int]:
    """(host, port) of a scheduler address as Dask takes it: ``tcp://HOST:PORT``, ``tls://HOST:PORT``
    or ``HOST:PORT`` (TCP); CampaignError otherwise."""
    import re

    m = re.fullmatch(r"(?:(tcp|tls)://)?(\[[^\]]+\]|[^:/\s]+):(\d{1,5})", address)
    if not m or not 0 < int(m.group(3)) < 65536:
        raise CampaignError(f"--scheduler '{address}': not a Dask scheduler address (expected tcp://HOST:PORT or "
                            "HOST:PORT, e.g. tcp://127.0.0.1:8786)")
    return m.group(2).strip("[]"), int(m.group(3))


LOCAL_CLUSTER_SETTINGS = {
    # the workers' statistical profiler samples the running task's stack every 10 ms: not needed here
    "distributed.worker.profile.enabled": False,
    # Dask's housekeeping wakes every process up to 50 times a second (event-loop ticks every 20 ms,
    # system monitors every 0.5 s, the nannies' memory check every 0.1 s, the cluster's repr and the
    # client's scheduler info): ~20 % of a core on an idle 2-worker cluster, taken from the runs when
    # both cores compute.  Runs last seconds: a tick a second, a sample every 5 s and a memory check
    # a second are plenty (~3 % of a core idle)
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.deploy.cluster-repr-interval": "10s",
    "distributed.client.scheduler-info-interval": "10s",
    # each process's system monitor keeps 2 minutes of samples (the dashboard's plots), not an hour's:
    # the client's memory then stays flat over a long campaign (an hour's samples grew it steadily)
    "distributed.admin.system-monitor.log-length": 24,
}
"""Dask settings of the local cluster ``vscmg study`` starts (an existing cluster keeps its own)."""


@dataclass
class Connection:
    """A campaign's link to its workers: the client, and the local cluster this campaign started
    (None for an existing cluster).  ``close`` ends what the campaign made, never a client or a
    cluster the caller gave it."""

    client: Any
    cluster: Any = None
    owns_client: bool = True
    started: Any = None
    """A cluster the campaign started from a cluster file (closed with the campaign)."""

    @property
    def dashboard(self) -> str | None:
        """The Dask dashboard's address, where the scheduler serves one (it needs bokeh)."""
        import importlib.util

        if (self.cluster is not None or self.started is not None) and importlib.util.find_spec("bokeh") is None:
            return None
        try:
            if "dashboard" not in self.client.scheduler_info().get("services", {}):
                return None  # a scheduler started with --no-dashboard
            return self.client.dashboard_link or None
        except Exception:  # noqa: BLE001 - no dashboard (the scheduler runs without one)
            return None

    def close(self) -> None:
        if self.owns_client:
            # a client whose scheduler went away logs its cancelled reconnection as a traceback
            quiet = logging.getLogger("distributed.client")
            level = quiet.level
            quiet.setLevel(logging.CRITICAL)
            try:
                self.client.close()
            finally:
                quiet.setLevel(level)
        if self.cluster is not None:
            close_local(self.cluster)
        if self.started is not None:
            self.started.close()


def connect(workers: int | None, scheduler=None, scheduler_file: str | os.PathLike | None = None,
            cluster_file: str | os.PathLike | None = None) -> Connection:
    """The campaign's workers: an existing cluster (``scheduler``: an address, a
    ``distributed.Client`` or a cluster object with ``scheduler_address``; or ``scheduler_file``,
    the JSON file a Dask scheduler writes), or ``workers`` local processes.  CampaignError with one
    line when the scheduler cannot be reached, does not speak Dask, or speaks TLS to a plain client
    (or the reverse)."""
    from distributed import Client, LocalCluster

    if scheduler is not None and not isinstance(scheduler, str):
        if isinstance(scheduler, Client):
            return Connection(scheduler, owns_client=False)
        address = getattr(scheduler, "scheduler_address", None)
        if not isinstance(address, str):
            raise CampaignError(f"scheduler: takes an address ('tcp://host:8786'), a distributed.Client or a Dask "
                                f"cluster object; got {type(scheduler).__name__}")
        return Connection(Client(scheduler), owns_client=True)
    if cluster_file is not None:
        from vscmg.campaigns.deployers import start_cluster

        spec, cluster = start_cluster(cluster_file)
        try:
            client = Client(cluster)
            client.wait_for_workers(1, timeout=spec.wait)
        except Exception as exc:  # noqa: BLE001 - the deployer's own errors, or no worker in time
            cluster.close()
            raise CampaignError(f"--cluster {cluster_file}: {spec.deployer} gave no worker within {spec.wait:g} s "
                                f"({type(exc).__name__}: {' '.join(str(exc).split())[:200]})") from None
        return Connection(client, started=cluster)
    if scheduler_file is not None:
        scheduler = _address_in(scheduler_file)
    if scheduler:
        return Connection(_remote_client(scheduler, Client))
    import dask

    if _importing_the_main_script_again():
        # a worker process re-running a script that starts a campaign without the __main__ guard:
        # end it quietly; the parent says what to do (below) instead of 281 lines of tracebacks
        raise SystemExit(1)
    n, _ = worker_count(workers)
    # Dask's scratch space and the workers' copies of the SSP in one folder of this process's,
    # removed when the campaign closes the cluster (close_local) or by a later command
    scratch = temporary_folder("campaign")
    here = {**LOCAL_CLUSTER_SETTINGS, "temporary-directory": str(scratch)}
    with dask.config.set(here), _workers_ignore_sigint():  # read as each part starts
        # the local processes log nothing below CRITICAL: a failing run reaches the campaign as its
        # outcome (execute_run never raises) or as a lost worker (the run's error), while Dask's
        # ERROR lines come from its own shutdown races (a worker's heartbeat in flight as the cluster
        # closes, at the end of a campaign or after a Ctrl-C: a traceback on the user's terminal)
        try:
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                                   silence_logs=logging.CRITICAL, local_directory=str(scratch),
                                   env={WORKER_CACHE_VARIABLE: str(scratch / "files")})
            cluster.vscmg_scratch = scratch
        except Exception as exc:  # noqa: BLE001 - Dask raises RuntimeError or AssertionError here
            import shutil

            shutil.rmtree(scratch, ignore_errors=True)
            script = getattr(sys.modules.get("__main__"), "__file__", None)
            if script and not script.endswith(("vscmg/__main__.py", "bin/vscmg")):
                raise CampaignError(
                    f"the local cluster's worker processes did not start ({type(exc).__name__}: {exc}); a script that "
                    f"runs a campaign must do so under `if __name__ == \"__main__\":` (each worker process imports "
                    f"'{script}' again)") from None
            raise CampaignError(f"the local cluster's worker processes did not start ({type(exc).__name__}: "
                                f"{exc})") from None
        return Connection(Client(cluster), cluster)


def _address_in(scheduler_file) -> str:
    """The scheduler address of a Dask scheduler file (``dask scheduler --scheduler-file F``)."""
    import json

    try:
        with open(scheduler_file, encoding="utf-8") as f:
            address = json.load(f).get("address")
    except OSError as exc:
        raise CampaignError(f"--scheduler-file '{scheduler_file}': {exc.strerror}") from None
    except (ValueError, AttributeError):
        raise CampaignError(f"--scheduler-file '{scheduler_file}': not a Dask scheduler file (JSON with an "
                            "'address')") from None
    if not isinstance(address, str):
        raise CampaignError(f"--scheduler-file '{scheduler_file}': no scheduler 'address' in it")
    return address


def _speaks_tls(host: str, port: int) -> bool:
    """Whether the peer at host:port answers a TLS handshake (whatever its certificate)."""
    import socket
    import ssl

    context = ssl.create_default_context()
    context.check_hostname = False
    context.verify_mode = ssl.CERT_NONE
    try:
        with socket.create_connection((host, port), timeout=SCHEDULER_TIMEOUT) as raw, \
                context.wrap_socket(raw, server_hostname=host):
            return True
    except ssl.SSLError as exc:
        # a TLS peer that wants our certificate (mutual TLS) still speaks TLS
        return "CERTIFICATE" in str(exc).upper() or "ALERT" in str(exc).upper()
    except OSError:
        return False


def _remote_client(scheduler: str, client_class):
    """A client of the scheduler at ``scheduler`` (TLS settings from Dask's configuration:
    ``distributed.comm.tls.*``, docs/studies.md), or CampaignError with one line."""
    import socket
    import threading

    host, port = check_scheduler_address(scheduler)
    try:
        socket.create_connection((host, port), timeout=SCHEDULER_TIMEOUT).close()
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise CampaignError(f"--scheduler {scheduler}: cannot connect to {host}:{port} ({reason}); is a Dask "
                            "scheduler running there?") from None
    tls = scheduler.startswith("tls://")
    if tls and not _tls_configured():
        raise CampaignError(f"--scheduler {scheduler}: a TLS address, and Dask has no TLS settings for this client: "
                            "set DASK_DISTRIBUTED__COMM__TLS__CA_FILE, DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT and "
                            "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY (docs/studies.md, 'TLS')")
    outcome: dict = {}

    def attempt():  # in a thread of its own: a peer that never answers the handshake blocks it
        try:
            outcome["client"] = client_class(scheduler, timeout=f"{SCHEDULER_TIMEOUT:g}s")
        except BaseException as exc:  # noqa: BLE001 - whatever a non-Dask peer makes the client raise
            outcome["error"] = exc

    thread = threading.Thread(target=attempt, daemon=True, name="vscmg-connect")
    thread.start()
    thread.join(SCHEDULER_TIMEOUT)
    if "client" in outcome:
        return outcome["client"]
    if not tls and _speaks_tls(host, port):
        raise CampaignError(f"--scheduler {scheduler}: the scheduler at {host}:{port} speaks TLS: give "
                            f"tls://{host}:{port} and Dask's TLS settings (docs/studies.md, 'TLS')")
    exc = outcome.get("error")
    detail = "no answer" if exc is None else f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}"
    if tls:
        raise CampaignError(f"--scheduler {scheduler}: no TLS handshake with {host}:{port} within "
                            f"{SCHEDULER_TIMEOUT:g} s ({detail}): is it a plain tcp:// scheduler, or are the CA and "
                            "certificates not the cluster's?")
    raise CampaignError(f"--scheduler {scheduler}: {host}:{port} answered, but not as a Dask scheduler "
                        f"within {SCHEDULER_TIMEOUT:g} s ({detail})")


def _tls_configured() -> bool:
    import dask

    return bool(dask.config.get("distributed.comm.tls.client.cert", None)
                or dask.config.get("distributed.comm.tls.ca-file", None))


WORKER_CACHE_VARIABLE = "VSCMG_WORKER_CACHE"
"""Environment variable naming the folder where a worker keeps its copies of the shipped files
(default: ``vscmg-worker-<uid>`` in its temporary folder, kept for later campaigns)."""


def close_local(cluster) -> None:
    """Close a local cluster ``connect`` started, and remove its scratch folder."""
    import shutil

    cluster.close()
    scratch = getattr(cluster, "vscmg_scratch", None)
    if scratch is not None:
        shutil.rmtree(scratch, ignore_errors=True)


def _importing_the_main_script_again() -> bool:
    """True in a worker process that is still importing the parent's main script (multiprocessing's
    spawn start: the script's top level runs again there)."""
    import multiprocessing

    return bool(getattr(multiprocessing.current_process(), "_inheriting", False))


@contextmanager
def _workers_ignore_sigint():
    """Start worker processes with SIGINT ignored (it is inherited and Python then keeps it): a
    Ctrl-C in a terminal reaches the whole process group, and only the client should act on it
    (it stops the campaign and closes the cluster)."""
    try:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: nothing to do
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
