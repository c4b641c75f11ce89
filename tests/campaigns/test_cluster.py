"""The local Dask cluster a campaign starts (vscmg.campaigns.cluster)."""

import pytest

from vscmg.campaigns.cluster import (
    LOCAL_CLUSTER_SETTINGS,
    WORKER_CACHE_VARIABLE,
    check_scheduler_address,
    connect,
)
from vscmg.errors import CampaignError


def _settings_here() -> dict:
    import dask

    return {key: dask.config.get(key) for key in LOCAL_CLUSTER_SETTINGS}


@pytest.mark.slow
def test_the_local_cluster_runs_with_its_housekeeping_settings():
    """Every part reads the settings as it starts: the worker processes (spawned, so they get them
    only if the cluster passes them on), the scheduler and the client in this process."""
    connection = connect(2, None)
    client, cluster = connection.client, connection.cluster
    try:
        workers = client.run(_settings_here)
        assert len(workers) == 2
        for seen in workers.values():
            assert seen == LOCAL_CLUSTER_SETTINGS
        # the scheduler (in this process) ticks and samples as the settings say, and keeps what they
        # say of its samples (its memory stays flat)
        scheduler = cluster.scheduler
        assert scheduler.periodic_callbacks["tick"].callback_time == 1000
        assert scheduler.periodic_callbacks["monitor"].callback_time == 5000
        assert scheduler.monitor.maxlen == LOCAL_CLUSTER_SETTINGS["distributed.admin.system-monitor.log-length"]
        # Dask's scratch space and the workers' file copies are in the campaign's own folder
        import os

        caches = set(client.run(lambda: os.environ.get(WORKER_CACHE_VARIABLE)).values())
        assert caches == {str(cluster.vscmg_scratch / "files")}
        assert all(str(w.local_directory).startswith(str(cluster.vscmg_scratch))
                   for w in cluster.workers.values() if getattr(w, "local_directory", None))
    finally:
        connection.close()
    assert not cluster.vscmg_scratch.exists()
    # outside the campaign, Dask's own defaults again
    key = "distributed.admin.tick.interval"
    assert _settings_here()[key] != LOCAL_CLUSTER_SETTINGS[key]


@pytest.mark.parametrize("address", ["localhost", "tcp://host:port", "tcp://:8786"])
def test_a_malformed_scheduler_address_is_one_clear_error(address):
    with pytest.raises(CampaignError, match="--scheduler"):
        check_scheduler_address(address)


@pytest.mark.parametrize("address, expected", [("tcp://10.0.0.2:8786", ("10.0.0.2", 8786)),
                                               ("127.0.0.1:18786", ("127.0.0.1", 18786)),  # Dask's default scheme
                                               ("tls://[::1]:8786", ("::1", 8786))])
def test_the_address_forms_dask_takes_are_taken(address, expected):
    assert check_scheduler_address(address) == expected


@pytest.mark.slow
def test_a_script_without_the_main_guard_is_told_what_to_write(system_ssp, tmp_path):
    """Each spawned worker imports the script again and starts a campaign of its own: 161 lines of
    tracebacks ending in 'Nanny failed to start'."""
    import subprocess
    import sys

    (tmp_path / "tiny.toml").write_text('name = "tiny"\n[base]\nstop = 0.5\n[[variant]]\nname = "a"\n')
    script = tmp_path / "sweep.py"
    script.write_text("from vscmg import Campaign, load_study\n"
                      f"Campaign(load_study({str(tmp_path / 'tiny.toml')!r}), {str(system_ssp)!r}, "
                      f"{str(tmp_path / 'out')!r}).run(workers=1)\n")
    proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("vscmg.errors.CampaignError:") and 'if __name__ == "__main__":' in last
    assert str(script) in last and len(proc.stderr.splitlines()) < 20, proc.stderr
