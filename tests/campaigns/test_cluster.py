"""The local Dask cluster a campaign starts (vscmg.campaigns.cluster)."""

import pytest

from vscmg.campaigns.cluster import LOCAL_CLUSTER_SETTINGS, check_scheduler_address, connect
from vscmg.errors import CampaignError


def _settings_here() -> dict:
    import dask

    return {key: dask.config.get(key) for key in LOCAL_CLUSTER_SETTINGS}


@pytest.mark.slow
def test_the_local_cluster_runs_with_its_housekeeping_settings():
    """Every part reads the settings as it starts: the worker processes (spawned, so they get them
    only if the cluster passes them on), the scheduler and the client in this process."""
    client, cluster = connect(2, None)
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
    finally:
        client.close()
        cluster.close()
    # outside the campaign, Dask's own defaults again
    key = "distributed.admin.tick.interval"
    assert _settings_here()[key] != LOCAL_CLUSTER_SETTINGS[key]


@pytest.mark.parametrize("address", ["localhost", "tcp://host:port", "tcp://:8786"])
def test_a_malformed_scheduler_address_is_one_clear_error(address):
    with pytest.raises(CampaignError, match="--scheduler"):
        check_scheduler_address(address)
