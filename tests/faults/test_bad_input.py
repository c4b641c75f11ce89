"""Every input problem is one line on stderr, exit status 2, nothing written, no temporary folder left."""

import pytest

from .conftest import rewrite_ssp

TABLE = ["-p", "tracking-controller2", "--set", "Reference.mode=table"]

BAD_VALUES = [
    (["--set", "Controller.k=nan"], "'Controller.k': 'nan' is not a finite Real value"),
    (["--set", "Controller.k=inf"], "'Controller.k': 'inf' is not a finite Real value"),
    (["--set", "Controller.law=3"], "Controller rejected its set-up (fmi2GetReal in Initialization Mode): "
                                    "parameter 'law'"),
    (["--set", "Controller.law=4294967298"], "'Controller.law': 4294967298 is outside the range of an FMI Integer"),
    (["--set", "Controller.law=1e30"], "'Controller.law': 1e30 is outside the range of an FMI Integer"),
    (["--set", "Controller.law=1.5"], "'Controller.law': '1.5' is not a valid Integer value"),
    (["--set", "Plant.I_sc[1,1]=-1"], "Plant rejected its set-up (fmi2GetReal in Initialization Mode): "
                                      "parameter 'I_sc': must be positive definite"),
    (["--set", "Plant.I_sc[1,2]=5"], "parameter 'I_sc': must be symmetric"),
    (["--set", "Plant.beta_init[0]=2"], "Plant rejected its set-up (fmi2GetReal in Initialization Mode): parameter "
                                        "'beta_init[0..3]': must be a unit quaternion"),
    (["--set", "Reference.beta_r_fixed[0]=0"], "Reference rejected its set-up (fmi2GetReal in Initialization Mode): "
                                               "parameter 'beta_r_fixed[0..3]': must be a unit quaternion"),
    (["--set", "Controller.K[1,1]=-700"], "Controller rejected its set-up (fmi2GetReal in Initialization Mode): "
                                          "parameter 'K': must be positive definite"),
    (["--set", "Plant.tolerance=1"], "Plant rejected its set-up (fmi2GetReal in Initialization Mode): parameter "
                                     "'tolerance': must be in (0, 1e-3)"),
    (["--set", "Plant.g_g[1,1]=2"], "parameter 'g_g[1,1..3]': must be a unit vector"),
    (["--set", "Reference.mode=foo"], "--set 'Reference.mode': 'foo' is not one of 1 = regulation, 2 = orbit, "
                                      "3 = table"),
    (["--set", "Reference.mode=4"], "Reference rejected its set-up (fmi2GetReal in Initialization Mode): parameter "
                                    "'mode': must be one of 1 = regulation, 2 = orbit, 3 = table; got 4"),
    (["--set", "Disturbance.model=foo"], "--set 'Disturbance.model': 'foo' is not one of 1 = none, 2 = constant, "
                                         "3 = sinusoidal"),
    # a '%' in what an FMU reports must not reach the host's printf logger as a format
    ([*TABLE, "--set", "Reference.table=%s%s%n.csv"], "parameter 'table': file '%s%s%n.csv' not found"),
    ([*TABLE, "--set", "Reference.table=nope.csv"], "parameter 'table': file 'nope.csv' not found"),
    ([*TABLE, "--set", "Reference.table=binary.csv"], "parameter 'table': reference table 'binary.csv' is not a "
                                                      "text CSV file"),
    (["--start", "nan"], "start time must be finite, got nan"),
    (["--output-interval", "nan"], "output interval must be finite, got nan"),
    (["--output-interval", "inf"], "output interval must be finite, got inf"),
    (["--output-interval", "0.15"], "output interval 0.15 must be a positive multiple of the step 0.1"),
    (["--step", "1e-300"], "is 1e+300 communication steps; at most 1e+09 are supported"),
    (["--step", "-0.1"], "step must be positive"),
    (["--start", "10", "--stop", "5"], "stop time 5 must be after the start time 10"),
    (["--stop", "1.05"], "stop time 1.05 is not a whole number of steps of 0.1"),
    (["-p", "nope"], "has no parameter set 'nope'"),
    (["--set", "Plant.nope=1"], "Plant has no variable 'nope'"),
    (["--set", "Plant.omega[1]=1"], "Plant.omega[1] is an output, not a parameter"),
    (["--set", "k=1"], "expected Component.variable=value"),
    (["--replace", "Plant=nope.fmu"], "--replace Plant=nope.fmu: file not found"),
    (["--replace", "Sensor=nope.fmu"], "the system has no component 'Sensor'"),
    (["--out", "a-file"], "'a-file' is a file, not a folder"),
    (["--out", "a-file/run"], "cannot create 'a-file/run': 'a-file' is a file, not a folder"),
    (["--out", "/proc/vscmg-cannot-be-here"], "cannot use '/proc/vscmg-cannot-be-here'"),
]


def _prepare(command):
    (command.cwd / "a-file").write_text("not a folder")
    (command.cwd / "binary.csv").write_bytes(bytes(range(256)) * 64)


def _assert_one_line_and_nothing_left(done, command, message, before):
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("vscmg: error: ") and message in lines[0], lines[0]
    assert sorted(p.name for p in command.cwd.iterdir()) == before, "the command wrote something"
    assert command.leftovers() == [], "a temporary folder survived"


@pytest.mark.slow
@pytest.mark.parametrize("args, message", BAD_VALUES, ids=[" ".join(a) for a, _ in BAD_VALUES])
def test_bad_run_input(system_ssp, command, args, message):
    _prepare(command)
    before = sorted(p.name for p in command.cwd.iterdir())
    done = command.run("run", system_ssp, "--stop", "1", *args)
    _assert_one_line_and_nothing_left(done, command, message, before)


def _ssv_with_nan(root_ssp, target):
    import zipfile

    with zipfile.ZipFile(root_ssp) as z:
        text = z.read("resources/regulation-controller1.ssv").decode()
    start = text.index('name="Controller.k"')
    value = text.index('value="', start)
    end = text.index('"', value + 7)
    text = text[:value] + 'value="NaN' + text[end:]
    return rewrite_ssp(root_ssp, target, extra={"resources/regulation-controller1.ssv": text},
                       drop=("resources/regulation-controller1.ssv",))


def test_nan_in_a_parameter_set(system_ssp, command):
    ssp = _ssv_with_nan(system_ssp, command.cwd / "nan.ssp")
    before = sorted(p.name for p in command.cwd.iterdir())
    done = command.run("run", ssp, "--stop", "1")
    _assert_one_line_and_nothing_left(done, command, "parameter set 'regulation-controller1' 'Controller.k': 'NaN' "
                                                     "is not a finite Real value", before)


def test_corrupt_fmu_inside_the_ssp(system_ssp, command):
    ssp = rewrite_ssp(system_ssp, command.cwd / "corrupt-fmu.ssp", extra={"resources/Plant.fmu": b"not a zip"},
                      drop=("resources/Plant.fmu",))
    before = sorted(p.name for p in command.cwd.iterdir())
    done = command.run("run", ssp, "--stop", "1")
    _assert_one_line_and_nothing_left(done, command, "component Plant ('resources/Plant.fmu' in", before)
    assert "not a readable FMU (BadZipFile" in done.stderr


def test_reference_table_output_problems_are_checked_first(system_ssp, command):
    (command.cwd / "a-folder").mkdir()
    (command.cwd / "a-file").write_text("x")
    before = sorted(p.name for p in command.cwd.iterdir())
    for out, message in (("a-folder", "--out 'a-folder' is a folder"),
                         ("a-file/table.csv", "cannot create 'a-file': 'a-file' is a file")):
        done = command.run("reference-table", system_ssp, "--stop", "10", "--out", out)
        _assert_one_line_and_nothing_left(done, command, message, before)
        assert list((command.cwd / "a-folder").iterdir()) == []


def test_reference_table_with_a_rejected_parameter_leaves_nothing(system_ssp, command):
    before = sorted(p.name for p in command.cwd.iterdir())
    done = command.run("reference-table", system_ssp, "--stop", "10", "--out", "table.csv",
                       "--set", "Reference.beta_r_fixed[0]=0")
    _assert_one_line_and_nothing_left(done, command, "Reference rejected its set-up (fmi2ExitInitializationMode): "
                                                     "parameter 'beta_r_fixed[0..3]'", before)


def test_compare_output_problems(system_ssp, command):
    assert command.run("run", system_ssp, "--stop", "1", "--no-plots", "--out", "one").returncode == 0
    (command.cwd / "a-file").write_text("x")
    done = command.run("compare", "one", "--out", "a-file")
    assert done.returncode == 2 and "'a-file' is a file, not a folder" in done.stderr
    assert (command.cwd / "a-file").read_text() == "x"


FMI1 = '''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="1.0" modelName="Disturbance" modelIdentifier="Disturbance" guid="{0}">
  <ModelVariables><ScalarVariable name="tau_d[1]" valueReference="1" causality="output"><Real/></ScalarVariable>
  </ModelVariables>
  <Implementation><CoSimulation_StandAlone><Capabilities/></CoSimulation_StandAlone></Implementation>
</fmiModelDescription>'''
FMI3 = '''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Disturbance" instantiationToken="{0}">
  <CoSimulation modelIdentifier="Disturbance"/>
  <ModelVariables><Float64 name="tau_d[1]" valueReference="1" causality="output" variability="continuous"/>
  </ModelVariables>
  <ModelStructure><Output valueReference="1"/></ModelStructure>
</fmiModelDescription>'''


@pytest.mark.parametrize("version, text", [("1.0", FMI1), ("3.0", FMI3)])
def test_an_fmu_of_another_fmi_version_is_named_as_such(system_ssp, command, version, text):
    import zipfile

    with zipfile.ZipFile(command.cwd / f"fmi{version}.fmu", "w") as z:
        z.writestr("modelDescription.xml", text)
    before = sorted(p.name for p in command.cwd.iterdir())
    done = command.run("run", system_ssp, "--stop", "1", "--replace", f"Disturbance=fmi{version}.fmu")
    _assert_one_line_and_nothing_left(done, command, f"--replace Disturbance=fmi{version}.fmu: an FMI {version} FMU; "
                                                     "the workbench runs FMI 2.0 co-simulation FMUs", before)
