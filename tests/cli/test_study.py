"""``vscmg study``'s options over the study file and its dry run (vscmg.cli.study)."""

import argparse
import subprocess
import sys

import pytest

from vscmg.campaigns.study import load_study
from vscmg.cli.study import with_command_line
from vscmg.errors import StudyError


def _args(**given):
    return argparse.Namespace(**{"stop": None, "runs": None, "set": None, **given})


def test_stop_runs_and_set_reach_every_variant():
    study = with_command_line(load_study("monte-carlo-regulation"),
                              _args(stop=20.0, runs=3, set=["Controller.k=300", "Sensors.model=2"]))
    assert study.runs == 3
    for table in (study.base, *study.variants):
        assert table["stop"] == 20.0 and table["set"]["Controller.k"] == "300"


@pytest.mark.parametrize("study, given, words", [
    ("controller-comparison", dict(runs=5), "--runs: study 'controller-comparison' has no [montecarlo] table"),
    ("monte-carlo-regulation", dict(runs=0), "--runs must be from 1 to"),
    ("controller-comparison", dict(stop=-1.0), "--stop must be a positive number of seconds"),
])
def test_an_option_the_study_cannot_take_is_refused(study, given, words):
    with pytest.raises(StudyError) as info:
        with_command_line(load_study(study), _args(**given))
    assert words in str(info.value)


@pytest.mark.slow
def test_a_dry_run_says_what_would_run_and_writes_nothing(system_ssp, tmp_path):
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "vscmg", "study", "monte-carlo-regulation", "--ssp", str(system_ssp),
                           "--runs", "12", "--stop", "20", "--out", str(out), "--dry-run"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("study monte-carlo-regulation: 12 runs (1 variant(s) x 12 Monte-Carlo draws) into ")
    assert lines[0].endswith("0 done earlier there, 12 to run")
    assert len([line for line in lines if line.startswith("  run-")]) == 10 and "  ... and 2 more" in lines
    estimate = next(line for line in lines if line.startswith("estimated CPU time: "))
    assert "from two short probe runs" in estimate
    assert any(line.startswith(f"writes: {out}/runs/<run>/") for line in lines)
    assert not out.exists()
