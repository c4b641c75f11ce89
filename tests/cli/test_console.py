"""The terminal lines of a command (vscmg.cli.console)."""

from vscmg.cli.console import Progress
from vscmg.cli.main import _shown


def test_the_bar_gives_wall_time_and_eta_and_every_line_is_cleared_before_the_next(capsys):
    progress = Progress(enabled=True)
    progress(0.0, 10.0)
    progress(5.0, 10.0)
    bar = capsys.readouterr().err
    assert "t = 5.0 / 10.0 s" in bar and "ETA" in bar and " s, ETA " in bar
    progress.done()
    progress.stage("writing summary.json")  # a stage without a bar before it (a short run) ...
    progress.done()  # ... is cleared too: the final line on stdout no longer follows it
    err = capsys.readouterr().err
    assert err.endswith("writing summary.json ...\r\033[K")


def test_a_run_that_did_not_settle_says_so_in_words():
    assert _shown("settling_time_s", None) == "not settled"
    assert _shown("settling_time_s", 301.25) == "settling_time_s = 301.2"
    assert _shown("attitude_error_final_deg", 0.000914) == "attitude_error_final_deg = 0.000914"
