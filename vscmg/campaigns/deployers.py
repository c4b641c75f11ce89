"""Cluster files: a Dask deployer and its options, which a campaign starts, scales and closes.

    # slurm.toml: vscmg study monte-carlo-realistic --cluster slurm.toml
    deployer = "dask_jobqueue.SLURMCluster"   # any class that makes a Dask cluster
    workers = 16                              # cluster.scale(workers)
    wait = 300                                # seconds for the first worker to join (default 120)
    [options]                                 # the deployer's keyword arguments
    cores = 1                                 # one thread per worker: pythonfmu FMUs share their process
    processes = 1
    memory = "4GB"
    walltime = "02:00:00"

Deployers: ``distributed.LocalCluster``, dask-jobqueue's ``SLURMCluster``, ``PBSCluster``, ...
(and its ``dask_jobqueue.local.LocalCluster``, which runs the same jobs as local processes),
dask-kubernetes' ``dask_kubernetes.operator.KubeCluster`` (docs/deployment.md).
"""

from __future__ import annotations

import importlib
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from vscmg.errors import CampaignError

KEYS = ("deployer", "workers", "wait", "options")


@dataclass(frozen=True)
class ClusterSpec:
    """What a cluster file says."""

    deployer: str
    workers: int
    wait: float = 120.0
    options: dict = field(default_factory=dict)


def load_cluster_file(path: str | os.PathLike) -> ClusterSpec:
    """The cluster file at ``path``, checked; CampaignError naming the file and the entry."""
    where = f"--cluster {path}"
    try:
        doc = tomllib.loads(Path(path).read_text(encoding="utf-8-sig"))
    except OSError as exc:
        raise CampaignError(f"{where}: {exc.strerror}") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise CampaignError(f"{where}: not a TOML file ({exc})") from None
    unknown = sorted(set(doc) - set(KEYS))
    if unknown:
        raise CampaignError(f"{where}: unknown entry '{unknown[0]}' (a cluster file has {', '.join(KEYS)})")
    deployer = doc.get("deployer")
    if not isinstance(deployer, str) or "." not in deployer:
        raise CampaignError(f"{where}: deployer: give the class as module.Class, e.g. \"dask_jobqueue.SLURMCluster\"")
    workers = doc.get("workers", 1)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise CampaignError(f"{where}: workers: must be a whole number >= 1; got {workers!r}")
    wait = doc.get("wait", 120.0)
    if isinstance(wait, bool) or not isinstance(wait, (int, float)) or not (math.isfinite(wait) and wait > 0):
        raise CampaignError(f"{where}: wait: must be a positive number of seconds; got {wait!r}")
    options = doc.get("options", {})
    if not isinstance(options, dict):
        raise CampaignError(f"{where}: [options] must be a table of the deployer's keyword arguments")
    return ClusterSpec(deployer, workers, float(wait), options)


def deployer_class(spec: ClusterSpec, where: str):
    """The deployer's class, imported; CampaignError saying what to install where it is missing."""
    module, _, name = spec.deployer.rpartition(".")
    try:
        cls = getattr(importlib.import_module(module), name)
    except ModuleNotFoundError as exc:
        raise CampaignError(f"{where}: deployer {spec.deployer}: module '{exc.name}' is not installed here (pip "
                            "install dask-jobqueue, or dask-kubernetes)") from None
    except AttributeError:
        raise CampaignError(f"{where}: deployer {spec.deployer}: '{module}' has no '{name}'") from None
    return cls


def make_cluster(path: str | os.PathLike):
    """(spec, the deployer's cluster, not yet scaled): the cluster file's deployer made with its
    options; CampaignError with the deployer's words where it refuses them."""
    where = f"--cluster {path}"
    spec = load_cluster_file(path)
    cls = deployer_class(spec, where)
    try:
        return spec, cls(**spec.options)
    except Exception as exc:  # noqa: BLE001 - whatever the deployer raises for its options
        raise CampaignError(f"{where}: {spec.deployer}({', '.join(spec.options)}) refused its options "
                            f"({type(exc).__name__}: {' '.join(str(exc).split())[:200]})") from None


def start_cluster(path: str | os.PathLike):
    """(spec, cluster) with the cluster scaled to the file's workers."""
    spec, cluster = make_cluster(path)
    try:
        cluster.scale(spec.workers)
    except Exception as exc:  # noqa: BLE001
        cluster.close()
        raise CampaignError(f"--cluster {path}: {spec.deployer} could not scale to {spec.workers} workers "
                            f"({type(exc).__name__}: {exc})") from None
    return spec, cluster


def job_script(path: str | os.PathLike) -> str | None:
    """The job script a job-queue deployer would submit (dask-jobqueue), or None for others."""
    _, cluster = make_cluster(path)
    try:
        render = getattr(cluster, "job_script", None)
        return render() if callable(render) else None
    finally:
        cluster.close()
