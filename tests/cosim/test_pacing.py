"""Real-time pacing (vscmg/cosim/pacing.py): a paced run takes its simulated time on the wall clock
(never less; a loaded machine may take more, counted as overruns), and says how late its points
were.  The jitter figures themselves are measured in benchmarks/realtime.py, not asserted here."""

import pytest

from vscmg.cosim.pacing import Pacer
from vscmg.cosim.service import run
from vscmg.errors import ConfigurationError


def test_a_paced_run_spans_its_simulated_time_on_the_wall_clock(system_ssp):
    result = run(system_ssp, stop=2.0, real_time=1.0, supervised=False)
    paced = result.meta["real_time"]
    assert paced["points"] == 21 and paced["factor"] == 1.0
    assert paced["wall_span_s"] >= 2.0 - 1e-9  # never ahead of the clock (to the clock's round-off)
    assert paced["wall_span_s"] < 2.0 + 1.0 + paced["worst_lateness_s"]  # behind only by what it reports
    assert 0.0 <= paced["jitter_p50_s"] <= paced["jitter_p99_s"] <= paced["worst_lateness_s"]


def test_a_faster_factor_and_a_run_that_falls_behind(system_ssp):
    fast = run(system_ssp, stop=2.0, real_time=10.0, supervised=False).meta["real_time"]
    assert 0.2 - 1e-9 <= fast["wall_span_s"] < 0.2 + 1.0 + fast["worst_lateness_s"]
    seen = []
    # 1e5 x real time: 2 s of simulation in 20 us, which no machine steps: every point after the first is late
    behind = run(system_ssp, stop=2.0, real_time=1e5, supervised=False)
    paced = behind.meta["real_time"]
    assert paced["overruns"] >= 1 and paced["first_overrun_time_s"] is not None
    pacer = Pacer(1e5, 3, on_overrun=lambda t, late: seen.append((t, late)))
    clock = iter([0.0, 0.0, 1.0, 1.0, 2.0, 2.0])
    pacer.clock = lambda: next(clock)
    for t in (0.0, 0.1, 0.2):
        pacer.wait(t)
    assert pacer.overruns == 2 and seen == [(0.1, pytest.approx(1.0 - 1e-6))]  # warned once, at the first


@pytest.mark.parametrize("factor", [0.0, -1.0, float("nan"), "fast"])
def test_a_bad_factor_is_refused(factor):
    with pytest.raises(ConfigurationError, match="--real-time must be a positive factor of real time"):
        Pacer(factor, 10)
