"""system.ssp as other SSP tools see it."""

import zipfile
from pathlib import Path

import pytest
import xmlschema
from fmpy import read_model_description
from fmpy.ssp.ssd import read_ssd, read_ssv
from lxml import etree

from vscmg.cosim.ssp import NS, read_parameter_set, read_system
from vscmg.errors import SspError
from vscmg.results.output import current_umask
from vscmg.system import workbench

SCHEMA_DIR = __import__("fmpy.ssp", fromlist=["x"]).__path__[0] + "/schema"


def test_validates_against_both_ssp_schemas(system_ssp, tmp_path):
    with zipfile.ZipFile(system_ssp) as z:
        z.extractall(tmp_path)
    ssd = tmp_path / "SystemStructure.ssd"
    schema10 = etree.XMLSchema(file=f"{SCHEMA_DIR}/SystemStructureDescription.xsd")
    assert schema10.validate(etree.parse(str(ssd))), schema10.error_log
    xmlschema.XMLSchema11(f"{SCHEMA_DIR}/SystemStructureDescription11.xsd").validate(str(ssd))
    schema_ssv = etree.XMLSchema(file=f"{SCHEMA_DIR}/SystemStructureParameterValues.xsd")
    files = list((tmp_path / "resources").glob("**/*.ssv"))
    assert len(files) > len(workbench.PARAMETER_SETS)  # the whole sets and their per-component shares
    for ssv in files:
        assert schema_ssv.validate(etree.parse(str(ssv))), (ssv, schema_ssv.error_log)


def test_fmpy_reads_it_and_it_mirrors_the_schematic(system_ssp):
    ssd = read_ssd(str(system_ssp))
    system = ssd.system
    assert [e.name for e in system.elements] == list(workbench.COMPONENTS)
    links = {(c.startElement, c.endElement) for c in system.connections}
    assert links == {(src, dst) for src, dst, _ in workbench.CONNECTIONS}
    pairs = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in system.connections}
    assert ("Plant", "beta[0]", "Sensors", "beta[0]") in pairs
    assert ("Controller", "gamma_ddot_c[4]", "GimbalMotors", "gamma_ddot_c[4]") in pairs
    assert ("Reference", "P_ref", "Controller", "P_ref") in pairs
    # every input of every component is driven by exactly one connection, but the servo drives'
    # load and desired-rate inputs, which the acceleration-input system leaves at 0 (unused there)
    ends = [(c.endElement, c.endConnector) for c in system.connections]
    assert len(ends) == len(set(ends))
    for element in system.elements:
        servo_only = workbench.SERVO_INPUTS.get(element.name, ())
        for connector in element.connectors:
            if connector.kind == "input":
                connected = (element.name, connector.name) in ends
                assert connected != (connector.name.split("[")[0] in servo_only), (element.name, connector.name)


def test_every_connector_is_declared_with_type_and_unit(system_ssp, fmus):
    root = etree.fromstring(zipfile.ZipFile(system_ssp).read("SystemStructure.ssd"))
    for comp in workbench.COMPONENTS:
        md = read_model_description(str(fmus[comp]))
        element = root.find(f"ssd:System/ssd:Elements/ssd:Component[@name='{comp}']", namespaces=NS)
        declared = {c.get("name"): c for c in element.findall("ssd:Connectors/ssd:Connector", namespaces=NS)}
        expected = {v.name: v for v in md.modelVariables if v.causality in ("input", "output", "parameter")
                    and v.type != "String"}  # file paths of the optional table modes stay FMU-internal
        assert set(declared) == set(expected), comp
        for name, v in expected.items():
            c = declared[name]
            assert c.get("kind") == v.causality
            typed = c[0] if c[0].tag.startswith("{" + NS["ssc"]) else c[1]
            assert typed.tag.endswith(v.type if v.type != "Enumeration" else "Integer")
            if v.type == "Real":
                assert typed.get("unit") == v.unit
    units = {u.get("name") for u in root.findall("ssd:Units/ssc:Unit", namespaces=NS)}
    assert {"rad/s", "N.m", "kg.m2", "W"} <= units


def bindings(ssp) -> dict[str, list[str]]:
    """Binding sources of the system (key '') and of each component."""
    root = etree.fromstring(zipfile.ZipFile(ssp).read("SystemStructure.ssd"))
    system = root.find("ssd:System", namespaces=NS)
    out = {"": [b.get("source") for b in system.findall("ssd:ParameterBindings/ssd:ParameterBinding", namespaces=NS)]}
    for element in system.findall("ssd:Elements/ssd:Component", namespaces=NS):
        out[element.get("name")] = [b.get("source") for b in element.findall(
            "ssd:ParameterBindings/ssd:ParameterBinding", namespaces=NS)]
    return out


def assert_bound_to(ssp, name: str) -> None:
    """Every component that the set gives values is bound to its share of the set, nothing else is
    bound, and each share holds exactly the set's values of that component, by its own names."""
    info = read_system(ssp)
    values = {full: value for full, _, value in read_parameter_set(info, name)}
    found = bindings(ssp)
    assert found.pop("") == []
    with zipfile.ZipFile(ssp) as z:
        for comp, sources in found.items():
            own = {full.split(".", 1)[1]: v for full, v in values.items() if full.startswith(comp + ".")}
            assert sources == ([f"resources/{name}/{comp}.ssv"] if own else []), comp
            if own:
                share = read_ssv(str(ssp), resource=sources[0])
                assert share.name == name
                assert {p.name: p.value for p in share.parameters} == own, comp
                assert z.getinfo(sources[0]).external_attr >> 16 == 0o644


def test_exactly_the_default_set_is_bound_and_every_set_is_shipped(system_ssp, fmus):
    assert_bound_to(system_ssp, "regulation-controller1")
    info = read_system(system_ssp)
    assert info.default_parameter_set == "regulation-controller1"
    assert sorted(info.parameter_sets) == sorted(workbench.PARAMETER_SETS)
    variables = {c: {v.name: v for v in read_model_description(str(fmus[c])).modelVariables} for c in fmus}
    for name in info.parameter_sets:
        entries = read_parameter_set(info, name)
        assert len(entries) > 100
        for full, kind, _value in entries:
            comp, var = full.split(".", 1)
            assert variables[comp][var].causality == "parameter", full
            assert kind == variables[comp][var].type
            assert kind != "String", full  # other tools reject String parameters
    laws = {name: dict((n, v) for n, _, v in read_parameter_set(info, name))["Controller.law"]
            for name in info.parameter_sets}
    # each set carries the law the workbench defines for it (controller II only where the name says so)
    assert laws == {name: str(workbench.parameter_set(name)["Controller.law"]) for name in workbench.PARAMETER_SETS}
    assert {name for name, law in laws.items() if law == "2"} == {"regulation-controller2", "tracking-controller2"}
    models = {name: {k: v for k, _, v in read_parameter_set(info, name) if k.endswith(".model")}
              for name in info.parameter_sets}
    assert models["actuators-gain"] == {"WheelMotors.model": "2", "GimbalMotors.model": "2"}
    assert models["actuators-dc"] == {"WheelMotors.model": "3", "GimbalMotors.model": "3"}
    assert models["sensors-realistic"] == {"Sensors.model": "2"}
    modes = {name: dict((n, v) for n, _, v in read_parameter_set(info, name)).get("Reference.mode")
             for name in info.parameter_sets}
    assert modes["tracking-controller2"] == "2" and modes["regulation-controller1"] is None  # 2 = orbit
    # fmpy's own reader gives the same values
    ps = read_ssv(str(system_ssp), resource="resources/regulation-controller1.ssv")
    assert {p.name: p.value for p in ps.parameters}["Controller.k"] == "35.0"


def test_no_string_connector_and_selectors_list_their_choices(system_ssp, fmus):
    from vscmg.cosim.fmi import choices

    root = etree.fromstring(zipfile.ZipFile(system_ssp).read("SystemStructure.ssd"))
    assert root.findall(".//ssd:Connector/ssc:String", namespaces=NS) == []
    for comp, var, expected in (("Reference", "mode", {"regulation": 1, "orbit": 2, "table": 3}),
                                ("Reference", "power_mode", {"profile": 1, "orbit": 2, "table": 3}),
                                ("WheelMotors", "model", {"ideal": 1, "gain": 2, "dc_motor": 3}),
                                ("GimbalMotors", "model", {"ideal": 1, "gain": 2, "geared_dc_motor": 3}),
                                ("Disturbance", "model", {"none": 1, "constant": 2, "sinusoidal": 3, "table": 4,
                                                          "gravity_gradient": 5, "wheel_imbalance": 6}),
                                ("Sensors", "model", {"ideal": 1, "realistic": 2})):
        v = {v.name: v for v in read_model_description(str(fmus[comp])).modelVariables}[var]
        assert v.type == "Integer" and choices(v) == expected, (comp, var)


def test_export_binds_the_chosen_set(system_ssp, tmp_path):
    from vscmg.system.ssp_write import export_ssp

    out = export_ssp(system_ssp, tmp_path / "track.ssp", "tracking-controller2", stop_time=5927.0)
    assert out.stat().st_mode & 0o777 == 0o666 & ~current_umask()
    assert_bound_to(out, "tracking-controller2")
    info = read_system(out)
    assert info.default_parameter_set == "tracking-controller2" and info.stop_time == 5927.0
    assert sorted(info.parameter_sets) == sorted(read_system(system_ssp).parameter_sets)
    with zipfile.ZipFile(out) as z:
        ssd = tmp_path / "SystemStructure.ssd"
        ssd.write_bytes(z.read("SystemStructure.ssd"))
    schema10 = etree.XMLSchema(file=f"{SCHEMA_DIR}/SystemStructureDescription.xsd")
    assert schema10.validate(etree.parse(str(ssd))), schema10.error_log
    xmlschema.XMLSchema11(f"{SCHEMA_DIR}/SystemStructureDescription11.xsd").validate(str(ssd))
    with pytest.raises(SspError, match="has no parameter set 'nope'"):
        export_ssp(system_ssp, tmp_path / "x.ssp", "nope")


def test_system_ssp_is_readable_like_every_result(system_ssp):
    assert system_ssp.stat().st_mode & 0o777 == 0o666 & ~current_umask()  # 0644 under the usual umask 022


def test_a_system_level_binding_of_another_tool_still_names_the_default(system_ssp, tmp_path):
    from tests.faults.conftest import rewrite_ssp

    def edit(root):
        system = root.find("ssd:System", namespaces=NS)
        for element in system.findall("ssd:Elements/ssd:Component", namespaces=NS):
            for b in element.findall("ssd:ParameterBindings", namespaces=NS):
                element.remove(b)
        b = etree.SubElement(system, f"{{{NS['ssd']}}}ParameterBindings")
        etree.SubElement(b, f"{{{NS['ssd']}}}ParameterBinding", source="resources/actuators-dc.ssv")
        system.remove(b)
        system.insert(0, b)

    ssp = rewrite_ssp(system_ssp, tmp_path / "system-level.ssp", edit=edit)
    assert read_system(ssp).default_parameter_set == "actuators-dc"


def test_every_fmu_has_a_default_experiment(fmus):
    """What a host runs when told nothing else: the thesis' 1000 s at 0.1 s, and for the torque-input
    plant and the servo drives their 1 ms (the tracking manoeuvre's first minute): every host reads it."""
    for name, fmu in fmus.items():
        de = read_model_description(str(fmu)).defaultExperiment
        servo = name in ("TorquePlant", "WheelMotors", "GimbalMotors")
        expected = (60.0, 1e-3) if servo else (1000.0, 0.1)
        assert de is not None and (float(de.stopTime), float(de.stepSize)) == expected, name


def test_default_experiment_and_omsimulator_step(system_ssp):
    root = etree.fromstring(zipfile.ZipFile(system_ssp).read("SystemStructure.ssd"))
    de = root.find("ssd:DefaultExperiment", namespaces=NS)
    assert float(de.get("stopTime")) == 1000.0 and float(de.get("startTime")) == 0.0
    annotation = root.find("ssd:System/ssd:Annotations/ssc:Annotation", namespaces=NS)
    assert annotation.get("type") == "org.openmodelica"
    fsm = annotation.find("oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster", namespaces=NS)
    assert float(fsm.get("stepSize")) == 0.1
    info = read_system(system_ssp)
    assert (info.stop_time, info.step) == (1000.0, 0.1)


def test_bad_archives_are_named(tmp_path):
    with pytest.raises(SspError, match="not found"):
        read_system(tmp_path / "missing.ssp")
    bad = tmp_path / "corrupt.ssp"
    bad.write_bytes(b"this is not a zip file")
    with pytest.raises(SspError, match="corrupt.ssp.*not an SSP archive"):
        read_system(bad)
    empty = tmp_path / "empty.ssp"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("readme.txt", "hello")
    with pytest.raises(SspError, match="no SystemStructure.ssd"):
        read_system(empty)
    broken = tmp_path / "broken.ssp"
    with zipfile.ZipFile(broken, "w") as z:
        z.writestr("SystemStructure.ssd", "<ssd:SystemStructureDescription/>")
    with pytest.raises(SspError, match="broken.ssp.*SystemStructure.ssd is not well-formed XML"):
        read_system(broken)


def test_system_variants_are_further_ssds_that_validate_and_are_picked_by_set(system_ssp, tmp_path):
    """power.ssd and battery.ssd: SSP 1.0 documents of their own; a set of a variant selects it."""
    schema10 = etree.XMLSchema(file=f"{SCHEMA_DIR}/SystemStructureDescription.xsd")
    with zipfile.ZipFile(system_ssp) as z:
        for member in ("power.ssd", "battery.ssd", "estimator.ssd", "torque.ssd", "hardware.ssd"):
            assert schema10.validate(etree.fromstring(z.read(member)).getroottree()), (member, schema10.error_log)
    default = read_system(system_ssp)
    assert default.structure == "SystemStructure.ssd" and "PowerSystem" not in default.components
    assert default.variants == {"ipacs-orbit": "power.ssd", "ipacs-battery": "battery.ssd",
                                "sensors-estimated": "estimator.ssd", "tracking-torque": "torque.ssd",
                                "hardware-realistic": "hardware.ssd"}
    torque = read_system(system_ssp, "tracking-torque")
    assert torque.step == workbench.TORQUE_STEP and "TorquePlant" in torque.components
    assert "Plant" not in torque.components
    assert ("GimbalMotors", "u_g_motor[1]", "TorquePlant", "u_g[1]") in set(torque.connections)
    assert ("TorquePlant", "u_g_load[4]", "GimbalMotors", "u_g_load[4]") in set(torque.connections)
    power = read_system(system_ssp, "ipacs-orbit")
    assert power.structure == "power.ssd" and power.default_parameter_set == "ipacs-orbit"
    assert power.stop_time == workbench.IPACS_STOP_TIME and power.output_interval == workbench.IPACS_OUTPUT_INTERVAL
    pairs = set(power.connections)
    assert ("PowerSystem", "P_ref", "Controller", "P_ref") in pairs
    assert ("Reference", "P_ref", "Controller", "P_ref") not in pairs
    battery = read_system(system_ssp, "ipacs-battery")
    # a connection between differently named variables
    assert ("Battery", "P_taken", "PowerSystem", "P_W") in set(battery.connections)
    assert not any(d == "Controller" and c == "P_ref" for _, _, d, c in battery.connections)
    assert read_system(system_ssp, "regulation-controller1").structure == "SystemStructure.ssd"


def test_export_of_a_variant_set_is_a_standalone_ssp_of_that_system(system_ssp, tmp_path):
    from vscmg.system.ssp_write import export_ssp

    out = export_ssp(system_ssp, tmp_path / "ipacs.ssp", "ipacs-orbit")
    with zipfile.ZipFile(out) as z:
        names = set(z.namelist())
    assert "power.ssd" not in names and "battery.ssd" not in names
    info = read_system(out)
    assert info.variants == {} and info.default_parameter_set == "ipacs-orbit"
    assert "PowerSystem" in info.components and info.stop_time == workbench.IPACS_STOP_TIME
    assert_bound_to(out, "ipacs-orbit")
    ssd = read_ssd(str(out))  # what fmpy (and every other host) reads: the power system
    assert "PowerSystem" in [e.name for e in ssd.system.elements]


def _rewrite_stop_time(source, target, stop: str) -> None:
    """``target`` := ``source`` with the default experiment's stop time changed (written in place)."""
    with zipfile.ZipFile(source) as z:
        members = [(info, z.read(info)) for info in z.infolist()]
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        for info, data in members:
            if info.filename == "SystemStructure.ssd":
                root = etree.fromstring(data)
                root.find("ssd:DefaultExperiment", NS).set("stopTime", stop)
                data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
            z.writestr(info.filename, data)


def test_an_archive_is_read_once_per_process_and_read_afresh_when_rewritten(system_ssp, tmp_path, monkeypatch):
    """A campaign worker reads the same SSP for every run: what it read is kept, keyed by the
    file's identity (vscmg.cosim.ssp.ArchiveIdentity); each caller gets its own copy, and a rewrite of
    the file (here in place, under the same name) is read again."""
    import shutil

    from vscmg.cosim import ssp as ssp_module

    copy = tmp_path / "system.ssp"
    shutil.copy(system_ssp, copy)
    reads = []
    real = ssp_module._read_system
    monkeypatch.setattr(ssp_module, "_read_system", lambda *a: reads.append(a) or real(*a))
    first = read_system(copy)
    second = read_system(copy)
    assert len(reads) == 1, "the unchanged archive was read twice"
    assert second == first and second is not first
    first.components.clear()  # what one caller does to its copy (read_all_structures merges into it)
    first.connections.append(("a", "b", "c", "d"))
    third = read_system(copy)
    assert len(reads) == 1 and set(third.components) == set(second.components)
    assert third.connections == second.connections
    monkeypatch.chdir(tmp_path)  # the path as this caller names it
    assert read_system("system.ssp").path == Path("system.ssp")
    # the parameter sets too
    values = read_parameter_set(second, second.default_parameter_set)
    values.clear()
    assert read_parameter_set(second, second.default_parameter_set) != []

    _rewrite_stop_time(copy, copy, "123.0")
    changed = read_system(copy)
    assert len(reads) == 2 and changed.stop_time == 123.0
    # a broken archive is not kept: each read says what is wrong
    copy.write_bytes(b"not a zip")
    for _ in range(2):
        with pytest.raises(SspError, match="not an SSP archive"):
            read_system(copy)
