"""An SSP is validated, not trusted: each malformed archive is refused with one line naming the problem."""

import pytest
from lxml import etree

import vscmg.cosim.ssp
from vscmg.cosim.master import Master
from vscmg.cosim.ssp import NS, read_system
from vscmg.errors import ConfigurationError, SspError

from .conftest import connections, find_connection, rewrite_ssp


def _end_connector_missing(root):
    find_connection(root, "Controller", "beta_r[0]").set("endConnector", "beta_r_nope")


def _start_connector_missing(root):
    find_connection(root, "Controller", "beta_r[0]").set("startConnector", "beta_r_nope")


def _two_into_one(root):
    extra = etree.SubElement(connections(root), f"{{{NS['ssd']}}}Connection", startElement="Plant",
                             startConnector="omega[1]", endElement="Controller", endConnector="omega_m[1]")
    assert extra is not None


def _ends_on_output(root):
    c = find_connection(root, "Sensors", "beta[0]")
    c.set("endElement", "Plant")
    c.set("startElement", "Sensors")
    c.set("startConnector", "beta_m[0]")
    c.set("endConnector", "beta[0]")


def _source(value):
    def edit(root):
        for element in root.findall("ssd:System/ssd:Elements/ssd:Component", namespaces=NS):
            if element.get("name") == "Plant":
                element.set("source", value)
    return edit


CASES = [
    ("end-missing", _end_connector_missing, {}, "connection Reference.beta_r[0] -> Controller.beta_r_nope: "
                                                "Controller declares no connector 'beta_r_nope'"),
    ("start-missing", _start_connector_missing, {}, "connection Reference.beta_r_nope -> Controller.beta_r[0]: "
                                                    "Reference declares no connector 'beta_r_nope'"),
    ("two-into-one", _two_into_one, {}, "Controller.omega_m[1] is driven by two connections: connection "
                                        "Sensors.omega_m[1] -> Controller.omega_m[1] and connection "
                                        "Plant.omega[1] -> Controller.omega_m[1]"),
    ("ends-on-output", _ends_on_output, {}, "connection Sensors.beta_m[0] -> Plant.beta[0]: Plant.beta[0] is an "
                                            "output, not an input"),
    ("parent-source", _source("../Plant.fmu"), {"../Plant.fmu": b"x"},
     "component Plant: source '../Plant.fmu' is not a path inside the archive"),
    ("absolute-source", _source("/tmp/Plant.fmu"), {}, "component Plant: source '/tmp/Plant.fmu' is not a path "
                                                       "inside the archive"),
    ("missing-source", _source("resources/Nope.fmu"), {}, "component Plant refers to missing 'resources/Nope.fmu'"),
]


@pytest.mark.slow
@pytest.mark.parametrize("name, edit, extra, message", CASES, ids=[c[0] for c in CASES])
def test_malformed_system_is_refused(system_ssp, command, name, edit, extra, message):
    ssp = rewrite_ssp(system_ssp, command.cwd / f"{name}.ssp", edit=edit, extra=extra)
    with pytest.raises(SspError) as info:
        read_system(ssp)
    assert message in str(info.value)
    before = sorted(p.name for p in command.cwd.iterdir())
    done = command.run("run", ssp, "--stop", "1")
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], done.stderr
    assert sorted(p.name for p in command.cwd.iterdir()) == before
    assert command.leftovers() == []


def test_connection_checked_against_the_fmu_too(system_ssp, fmus3):
    """The SSD may declare a connector that the FMU behind it does not have (here a 3-unit Plant
    swapped into the 4-unit archive): the FMU's own variables decide."""
    ssp = rewrite_ssp(system_ssp, system_ssp.parent / "three-unit-plant.ssp",
                      extra={"resources/Plant3.fmu": fmus3["Plant"].read_bytes()}, edit=_source("resources/Plant3.fmu"))
    missing = r"-> Plant.Omega_dot\[4\]: the FMU of Plant has no variable 'Omega_dot\[4\]'"
    with pytest.raises(ConfigurationError, match=missing):
        Master(ssp)


ENTITY_HEADER = {
    "xxe": '<!DOCTYPE x [<!ENTITY secret SYSTEM "file:///etc/hostname">]>',
    "billion-laughs": '<!DOCTYPE x [<!ENTITY a "lol"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">'
                      '<!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;"><!ENTITY d "&c;&c;&c;&c;&c;&c;&c;&c;&c;&c;">'
                      '<!ENTITY e "&d;&d;&d;&d;&d;&d;&d;&d;&d;&d;"><!ENTITY f "&e;&e;&e;&e;&e;&e;&e;&e;&e;&e;">'
                      '<!ENTITY g "&f;&f;&f;&f;&f;&f;&f;&f;&f;&f;"><!ENTITY h "&g;&g;&g;&g;&g;&g;&g;&g;&g;&g;">]>',
}


@pytest.mark.parametrize("kind", list(ENTITY_HEADER))
def test_dtds_and_entities_are_refused(system_ssp, tmp_path, kind):
    import zipfile

    with zipfile.ZipFile(system_ssp) as z:
        ssd = z.read("SystemStructure.ssd").decode()
    body = ssd.split("?>", 1)[1]
    reference = "&secret;" if kind == "xxe" else "&h;"
    body = body.replace('name="VSCMGWorkbench"', f'name="VSCMGWorkbench" description="{reference}"', 1)
    bad = rewrite_ssp(system_ssp, tmp_path / f"{kind}.ssp", drop=("SystemStructure.ssd",),
                      extra={"SystemStructure.ssd": '<?xml version="1.0"?>\n' + ENTITY_HEADER[kind] + body})
    with pytest.raises(SspError, match="declares a DTD or entities"):
        read_system(bad)


def test_zip_slip_members_are_never_written(system_ssp, command):
    """Only the members the system uses are extracted, each below the work folder; a member named
    '../../escaped.txt' stays in the archive."""
    ssp = rewrite_ssp(system_ssp, command.cwd / "slip.ssp", extra={"../../escaped.txt": "gotcha",
                                                                   "/tmp/vscmg-escaped.txt": "gotcha"})
    done = command.run("run", ssp, "--stop", "0.5", "--no-plots", "--out", "run")
    assert done.returncode == 0, done.stderr
    for place in (command.cwd.parent, command.cwd.parent.parent, command.tmp, command.tmp.parent):
        assert not (place / "escaped.txt").exists()
    assert command.leftovers() == []


def test_member_sizes_are_limited(system_ssp, monkeypatch):
    """A member that expands past the limit is refused before it is read or extracted."""
    monkeypatch.setattr(vscmg.cosim.ssp, "MAX_MEMBER_BYTES", 50_000)  # the FMUs are larger than this
    with pytest.raises(ConfigurationError, match=r"member 'resources/\w+\.fmu' expands to .* more than"):
        Master(system_ssp)
    monkeypatch.setattr(vscmg.cosim.ssp, "MAX_XML_BYTES", 1_000)
    with pytest.raises(SspError, match=r"member 'SystemStructure.ssd' expands to"):
        read_system(system_ssp)
