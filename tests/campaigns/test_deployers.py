"""Cluster files (vscmg.campaigns.deployers): a Dask deployer the campaign starts, scales and closes."""

import subprocess
import sys

import pytest

from vscmg.campaigns.deployers import load_cluster_file
from vscmg.errors import CampaignError

STUDY = 'name = "jq"\nper_run_figures = false\n[base]\nstop = 1.0\n[[variant]]\nname = "a"\n[[variant]]\nname = "b"\n'


@pytest.mark.parametrize("text, words", [
    ('deployer = "dask_jobqueue.SLURMCluster"\nworker = 3\n', "unknown entry 'worker' (a cluster file has deployer, "
                                                             "workers, wait, options)"),
    ('workers = 3\n', 'deployer: give the class as module.Class, e.g. "dask_jobqueue.SLURMCluster"'),
    ('deployer = "dask_jobqueue.SLURMCluster"\nworkers = 0\n', "workers: must be a whole number >= 1; got 0"),
    ('deployer = "dask_jobqueue.SLURMCluster"\nwait = -1\n', "wait: must be a positive number of seconds"),
    ('deployer = "dask_jobqueue.SLURMCluster"\noptions = 3\n', "[options] must be a table"),
    ('deployer = [', "not a TOML file"),
])
def test_a_bad_cluster_file_is_one_line_naming_the_entry(tmp_path, text, words):
    path = tmp_path / "cluster.toml"
    path.write_text(text)
    with pytest.raises(CampaignError, match=f"--cluster {path}: ") as info:
        load_cluster_file(path)
    assert words in str(info.value)


def _vscmg(tmp_path, system_ssp, *args):
    (tmp_path / "jq.toml").write_text(STUDY)
    return subprocess.run([sys.executable, "-m", "vscmg", "study", "jq.toml", "--ssp", str(system_ssp), "--out", "out",
                           *args], cwd=tmp_path, capture_output=True, text=True, timeout=300)


@pytest.mark.slow
def test_a_campaign_runs_on_the_job_queue_cluster_its_file_names(system_ssp, tmp_path):
    pytest.importorskip("dask_jobqueue", reason="the cluster extra (pip install -e '.[cluster]')")
    (tmp_path / "cluster.toml").write_text('deployer = "dask_jobqueue.local.LocalCluster"\nworkers = 2\nwait = 120\n'
                                           '[options]\ncores = 1\nprocesses = 1\nmemory = "2GB"\n')
    done = _vscmg(tmp_path, system_ssp, "--cluster", "cluster.toml", "-q")
    assert done.returncode == 0, done.stderr
    assert "study jq: 2 of 2 runs finished" in done.stderr
    assert sorted(p.name for p in (tmp_path / "out" / "runs").iterdir()) == ["a", "b"]


@pytest.mark.slow
def test_the_dry_run_shows_the_slurm_job_script_where_no_slurm_exists(system_ssp, tmp_path):
    pytest.importorskip("dask_jobqueue", reason="the cluster extra (pip install -e '.[cluster]')")
    (tmp_path / "cluster.toml").write_text('deployer = "dask_jobqueue.SLURMCluster"\nworkers = 4\n[options]\n'
                                           'cores = 1\nprocesses = 1\nmemory = "4GB"\nwalltime = "02:00:00"\n'
                                           'job_extra_directives = ["--partition=short"]\n')
    done = _vscmg(tmp_path, system_ssp, "--cluster", "cluster.toml", "--dry-run")
    assert done.returncode == 0, done.stderr
    script = done.stdout.split("the job script each worker is submitted with:\n", 1)[1]
    assert script.startswith("#!/usr/bin/env bash") and "#SBATCH --partition=short" in script
    assert "#SBATCH -t 02:00:00" in script and "--nthreads 1" in script  # one thread a worker
    assert not (tmp_path / "out").exists()
    missing = tmp_path / "nope.toml"
    missing.write_text('deployer = "nope.Cluster"\n')
    refused = _vscmg(tmp_path, system_ssp, "--cluster", str(missing))
    assert refused.returncode == 2 and "module 'nope' is not installed here" in refused.stderr
