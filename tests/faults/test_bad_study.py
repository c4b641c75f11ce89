"""Every mistake in a study file is one line on stderr, exit status 2, and nothing written: the file
is checked against the schema (vscmg/campaigns/study.py) and its names against the system before any run."""

import pytest

from tests.campaigns.test_study import BAD_STUDY_FILES

AGAINST_THE_SYSTEM = [
    ('metrics = ["attitude_error_final_deg", "wall_time"]\n', "metrics: 'wall_time' is not a metric of a run "
     "(did you mean 'wall_time_s'?)"),
    ('[[figure]]\nname = "f"\nsignals = ["Plant.omegax[1]"]\n', "figure 'f' signals: 'Plant.omegax[1]' is not an "
     "output of the system"),
    ('[base]\nparameters = "nope"\n', "[base] parameters: 'nope' is not a parameter set"),
    ('[base]\nset = { "Controller.kk" = 1.0 }\n', "[base] set: 'Controller.kk' is not a parameter of the system"),
    ('[[variant]]\nname = "a"\nscale = { "Plant.I_scx" = 2.0 }\n', "variant 'a' scale: 'Plant.I_scx' is not a "
     "parameter"),
    ('[base]\nreplace = { "Sensor" = "x.fmu" }\n', "[base] replace: the system has no component 'Sensor'"),
    ('[base]\nreplace = { "Controller" = "nothere.fmu" }\n', "[base] replace: Controller = 'nothere.fmu': file not "
     "found"),  # it was "cannot write the study's files"
    ('[montecarlo]\nruns = 2\n[[montecarlo.disperse]]\nparameter = "Plant.nope"\ndistribution = "seed"\n',
     "[[montecarlo.disperse]] parameter: 'Plant.nope' is not a parameter of the system"),
    ('[montecarlo]\nruns = 2\n[[montecarlo.disperse]]\nparameter = "Sensors.seed"\ndistribution = "normal"\n'
     'std = 3\n', "parameter 'Sensors.seed' is an Integer parameter: a normal draw would be cut"),
    # values the FMUs refuse: found by setting the runs up before the first one (vscmg.campaigns.preflight)
    ('[base]\nparameters = "ipacs-battery"\nstop = 1.0\n[[variant]]\nname = "ok"\n[[variant]]\nname = "neg"\n'
     'set = { "Battery.capacity" = -5 }\n', "run 'neg' (variant 'neg'): Battery rejected its set-up"),
    ('[base]\nparameters = "ipacs-battery"\nstop = 1.0\nset = { "Battery.capacity" = 1500 }\n[montecarlo]\n'
     'runs = 30\n[[montecarlo.disperse]]\nparameter = "Battery.capacity"\ndistribution = "normal"\n'
     'relative = 0.6\n', "parameter 'capacity': must be positive and finite; got -"),  # the lowest draw
]


@pytest.mark.slow
@pytest.mark.parametrize("text, words", BAD_STUDY_FILES[:-1] + AGAINST_THE_SYSTEM)
def test_a_bad_study_file_is_one_line_and_writes_nothing(command, system_ssp, text, words):
    study = command.cwd / "study.toml"
    study.write_text(text)
    done = command.run("study", study, "--ssp", system_ssp, "--out", command.cwd / "out", timeout=120)
    assert done.returncode == 2, (done.returncode, done.stderr[-2000:])
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vscmg: error: study file "), done.stderr
    assert words in lines[0]
    assert not (command.cwd / "out").exists() and not (command.cwd / "results").exists()
    assert command.leftovers() == []
