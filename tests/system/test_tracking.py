"""The tracking scenario (Table 5.2): Iridium 25578 pointing at Cape Canaveral for one orbit."""

import numpy as np
import pytest

from vscmg.results.files import attitude_error_deg, summarize
from vscmg.system.workbench import TRACKING_STOP_TIME


@pytest.mark.parametrize("law", [1, 2])
def test_attitude_error_converges_over_one_orbit(tracking_runs, law):
    result = tracking_runs[law]
    t, err = result["time"], attitude_error_deg(result.data)
    assert t[-1] == TRACKING_STOP_TIME
    assert err[0] == pytest.approx(98.6, abs=0.1)  # beta(0) = [.5,.5,.5,.5] against beta_r(0)
    assert err[t >= 500].max() < 15.0  # the fast pass over the target near t = 600 s
    assert err[t >= 1500].max() < 0.1 and err[-1] < 0.05
    summary = summarize(result)
    assert summary["momentum_drift_rel"] <= 1e-10
    assert summary["power_tracking_error_max_W"] < 1.0
    assert summary["min_singularity_measure_Nms"] > 100.0  # far from a singular gimbal state


def test_reference_quaternion_keeps_a_continuous_sign(tracking_runs):
    beta_r = tracking_runs[2].vector("Reference", "beta_r", range(4))
    assert np.min(np.sum(beta_r[1:] * beta_r[:-1], axis=1)) > 0.99


def test_both_laws_track_equally_well_at_the_end(tracking_runs):
    final = [attitude_error_deg(tracking_runs[law].data)[-1] for law in (1, 2)]
    assert max(final) < 2 * min(final)
    # the laws differ during the transients: they use different errors (beta - beta_r vs delta_beta)
    a, b = (tracking_runs[law].vector("Controller", "tau_r", (1, 2, 3)) for law in (1, 2))
    assert np.max(np.abs(a - b)) > 1.0
