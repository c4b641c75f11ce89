"""vscmg/cosim/configuration.py: the system's own parameters (the spacecraft, set once), as the SSP
declares them and the master expands them; a component's own parameter still wins."""

import zipfile

import numpy as np
import pytest

from vscmg.cosim.configuration import SystemSetup
from vscmg.cosim.service import run
from vscmg.cosim.ssp import read_all_structures, read_system
from vscmg.errors import ConfigurationError
from vscmg.system import workbench


def parameters(ssp, overrides, parameter_set=None):
    setup = SystemSetup(ssp, parameter_set, overrides)
    try:
        return setup.parameters
    finally:
        setup.close()


def test_the_ssp_declares_which_blocks_each_system_parameter_sets(system_ssp):
    default = read_system(system_ssp)
    assert default.system_parameters["spacecraft.I_Ws[2]"] == [("Plant", "I_Ws[2]"), ("Controller", "I_Ws[2]"),
                                                               ("WheelMotors", "I_Ws[2]")]
    assert default.system_parameters["spacecraft.g_g[4,3]"][-1] == ("Disturbance", "g_g[4,3]")
    assert default.derived_parameters[("GimbalMotors", "J_g[1]")] == ["spacecraft.I_Wg[1]", "spacecraft.I_Gg[1]"]
    # a variant's blocks: the power bus models the flywheels, the torque-input system its own plant
    assert ("PowerSystem", "I_Ws[2]") in read_system(system_ssp, "ipacs-orbit").system_parameters["spacecraft.I_Ws[2]"]
    torque = read_system(system_ssp, "tracking-torque").system_parameters["spacecraft.I_sc[1,1]"]
    assert torque == [("TorquePlant", "I_sc[1,1]"), ("Controller", "I_sc[1,1]")]
    assert len(read_all_structures(system_ssp).system_parameters) == len(workbench.system_parameters())


def test_one_value_reaches_every_block_and_what_derives_from_it(system_ssp):
    p = parameters(system_ssp, {"spacecraft.I_Ws[1]": "1.4", "spacecraft.I_Gg[2]": "0.3"})
    assert p["Plant"]["I_Ws[1]"] == p["Controller"]["I_Ws[1]"] == p["WheelMotors"]["I_Ws[1]"] == 1.4
    assert p["Plant"]["I_Gg[2]"] == p["Controller"]["I_Gg[2]"] == 0.3
    assert p["GimbalMotors"]["J_g[2]"] == pytest.approx(0.2 + 0.3, rel=1e-15)  # I_Wg[2] of Table 5.1 + the new I_Gg
    assert p["GimbalMotors"]["J_g[1]"] == pytest.approx(0.3, rel=1e-15)  # its sources were not given


def test_a_components_own_parameter_still_wins(system_ssp):
    """Model mismatch: the spacecraft has one wheel inertia, the controller believes another."""
    p = parameters(system_ssp, {"spacecraft.I_Ws[1]": "1.4", "Controller.I_Ws[1]": "0.7"})
    assert (p["Plant"]["I_Ws[1]"], p["WheelMotors"]["I_Ws[1]"], p["Controller"]["I_Ws[1]"]) == (1.4, 1.4, 0.7)


def test_a_name_the_system_does_not_have_is_refused_with_what_it_has(system_ssp):
    with pytest.raises(ConfigurationError, match=r"--set 'spacecraft.I_Wx\[1\]': not a parameter of the system "
                                                 r"\(spacecraft.\* are .*spacecraft.I_Ws"):
        parameters(system_ssp, {"spacecraft.I_Wx[1]": "1"})
    with pytest.raises(ConfigurationError, match="not a valid Real value"):
        parameters(system_ssp, {"spacecraft.I_Ws[1]": "heavy"})


def test_a_run_with_the_system_parameter_is_the_run_with_every_block_told(system_ssp):
    told = {f"{block}.I_Ws[{j}]": "1.4" for block in ("Plant", "Controller", "WheelMotors") for j in (1, 2, 3, 4)}
    once = {f"spacecraft.I_Ws[{j}]": "1.4" for j in (1, 2, 3, 4)}
    a, b = run(system_ssp, set=told, stop=5.0), run(system_ssp, set=once, stop=5.0)
    for column in a.columns:
        np.testing.assert_array_equal(a[column], b[column], err_msg=column)
    assert b.meta["overrides"] == once


def test_the_descriptions_of_an_unchanged_ssp_are_read_once_per_process(system_ssp, tmp_path):
    import shutil
    import zipfile

    first, second = SystemSetup(system_ssp), SystemSetup(system_ssp)
    try:
        assert all(second.descriptions[n] is first.descriptions[n] for n in first.descriptions)
    finally:
        first.close()
        second.close()
    # another SSP whose Disturbance member differs (a changed description) is read afresh
    copy = tmp_path / "system.ssp"
    shutil.copy(system_ssp, copy)
    member = read_system(copy).components["Disturbance"].source
    with zipfile.ZipFile(system_ssp) as src, zipfile.ZipFile(copy, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == member:
                with zipfile.ZipFile(tmp_path / "d.fmu", "w") as fmu, zipfile.ZipFile(src.open(info)) as old:
                    for item in old.infolist():
                        text = old.read(item)
                        if item.filename == "modelDescription.xml":
                            text = text.replace(b'description="', b'description="changed: ', 1)
                        fmu.writestr(item, text)
                data = (tmp_path / "d.fmu").read_bytes()
            dst.writestr(info, data)
    third = SystemSetup(copy)
    try:
        assert third.descriptions["Disturbance"] is not first.descriptions["Disturbance"]
        assert third.descriptions["Disturbance"].description.startswith("changed: ")
        assert third.descriptions["Plant"] is not first.descriptions["Plant"]  # another file: its own entry
    finally:
        third.close()


def test_fmus_extracted_to_a_kept_folder_are_extracted_once_and_outlive_the_set_up(system_ssp, tmp_path):
    """``extract_to`` (a campaign worker's folder beside its copy of the SSP): the FMUs are
    extracted there by the first set-up and used as they are by the next; closing a set-up
    removes its own scratch folder, never them; a member found cut short is extracted again."""
    kept = tmp_path / "members"
    first = SystemSetup(system_ssp, extract_to=kept)
    paths = dict(first.fmu_paths)
    stamps = {name: (p.stat().st_ino, p.stat().st_mtime_ns) for name, p in paths.items()}
    scratch = first.scratch
    assert all(p.is_relative_to(kept) for p in paths.values()) and scratch.is_dir()
    first.close()
    assert not scratch.exists(), "the set-up's own folder survived close"
    assert all(p.is_file() for p in paths.values()), "close removed the kept FMUs"
    plant = paths["Plant"]
    size = plant.stat().st_size
    with open(plant, "r+b") as f:  # a copy cut short (the disk filled up, say)
        f.truncate(size // 2)
    second = SystemSetup(system_ssp, extract_to=kept)
    try:
        assert second.fmu_paths == paths
        assert {n: (p.stat().st_ino, p.stat().st_mtime_ns) for n, p in paths.items() if n != "Plant"} == \
            {n: s for n, s in stamps.items() if n != "Plant"}, "an intact FMU was extracted again"
        assert plant.stat().st_size == size
        with zipfile.ZipFile(system_ssp) as z:
            assert plant.read_bytes() == z.read(second.system.components["Plant"].source)
        assert sorted(p.name for p in plant.parent.iterdir() if p.name.startswith(".")) == []
    finally:
        second.close()
    # the default: a temporary folder of the set-up's own, removed by close
    third = SystemSetup(system_ssp)
    workdir = third.workdir
    assert third.fmu_paths["Plant"].is_relative_to(workdir)
    third.close()
    assert not workdir.exists()


@pytest.mark.parametrize("parameter_set, assignment, missing", [
    ("ipacs-orbit", "PowerSystem.storage=2", "SOC_storage"),  # nothing feeds an external storage's SOC
    ("ipacs-battery", "PowerSystem.storage=1", "T_W"),  # the SOC from flywheels while the battery stores
    ("ipacs-battery", "PowerSystem.taken_from=2", "P_elec"),
    ("regulation-controller1", "WheelMotors.drive=2", "u_s_load"),  # a servo drive without its TorquePlant
])
def test_a_mode_whose_inputs_the_system_does_not_connect_is_refused(system_ssp, parameter_set, assignment, missing):
    name, _, value = assignment.partition("=")
    with pytest.raises(ConfigurationError, match=rf"--set '{name}': {name} = {value} \(\w+\) reads the input "
                                                 rf"{missing}, which nothing in this system"):
        SystemSetup(system_ssp, parameter_set, {name: value}).close()


def test_the_fmus_declare_the_inputs_their_modes_read(system_ssp, tmp_path):
    from vscmg.cosim.configuration import mode_inputs

    setup = SystemSetup(system_ssp, "ipacs-orbit")
    try:
        declared = mode_inputs(setup.fmu_paths["PowerSystem"])
        assert ("storage", 2, "external", ("SOC_storage",)) in declared
        assert ("taken_from", 1, "storage", ("P_W",)) in declared
        assert mode_inputs(setup.fmu_paths["Controller"]) == []  # no mode of its reads an input conditionally
    finally:
        setup.close()
