"""fmpy's own SSP master (``simulate_ssp``) runs every shipped parameter set, and its result is our
Jacobi mode's, up to the three differences of how it runs a system (tests/test_master.py):

1. it labels each row with the time at the *start* of the step but records the outputs read after
   it, so its row k holds t_(k+1) values (the Reference's outputs, functions of time only, show it
   exactly);
2. it starts every connection at 0, so the Controller sees no attitude (inputs_valid = 0) for two
   steps and its commands reach the plant two steps later than ours;
3. it accumulates time (t += h) where we use t0 + k h.

With a fixed reference (regulation) the spacecraft rests meanwhile and its trajectory is ours
shifted by two rows.  With a moving reference (tracking) the same late start meets a reference
that has moved on by 2 h |omega_r|: the transients differ by that much and then converge again.
"""

import numpy as np
import pytest

from vscmg.master import run

SETS = ("regulation-controller1", "regulation-controller2", "tracking-controller1", "tracking-controller2")
STOP = 60.0
# largest differences of the 2-row-shifted trajectories: regulation as in tests/test_master.py;
# tracking from the 0.2 s late start against a reference turning at up to 1.5e-3 rad/s here
TOLERANCE = {"regulation": {"omega": 1e-5, "beta": 1e-5, "gamma": 1e-3},
             "tracking": {"omega": 2e-4, "beta": 3e-3, "gamma": 1e-2}}


@pytest.mark.parametrize("name", SETS)
def test_fmpy_simulate_ssp_runs_every_set(system_ssp, name):
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssv

    ps = read_ssv(str(system_ssp), resource=f"resources/{name}.ssv")
    theirs = simulate_ssp(str(system_ssp), stop_time=STOP, step_size=0.1, parameter_set=ps)
    ours = run(system_ssp, parameters=name, stop=STOP, step=0.1, mode="jacobi")
    n = len(ours["time"])
    k = min(len(theirs), n - 1)  # 3. its accumulated time may end one step early
    assert k >= n - 2
    for i in range(4):  # 1. row k of fmpy = t_(k+1)
        np.testing.assert_allclose(theirs[f"Reference.beta_r[{i}]"][:k], ours[f"Reference.beta_r[{i}]"][1:k + 1],
                                   atol=1e-12)
    np.testing.assert_array_equal(theirs["Controller.inputs_valid"][:3], [0, 0, 1])  # 2.
    assert np.all(ours["Controller.inputs_valid"] == 1)
    tolerance = TOLERANCE[name.split("-")[0]]
    m = n - 3
    for signal, tol in (("omega[1]", tolerance["omega"]), ("omega[3]", tolerance["omega"]),
                        ("beta[0]", tolerance["beta"]), ("gamma[2]", tolerance["gamma"])):
        column = f"Plant.{signal}"
        np.testing.assert_allclose(theirs[column][2:2 + m], ours[column][:m], atol=tol, err_msg=column)
