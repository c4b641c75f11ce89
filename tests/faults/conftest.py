"""Fault injection: helpers to run the command as a user would and to make broken inputs."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from lxml import etree

from vscmg.cosim.ssp import NS, SSD_NAME

FIXTURES = Path(__file__).parent / "fixtures"


class Command:
    """``vscmg`` in a subprocess whose temporary folder is private, so leftovers can be seen."""

    def __init__(self, cwd: Path):
        self.cwd = cwd
        self.tmp = cwd / "private-tmp"
        self.tmp.mkdir(exist_ok=True)

    def env(self) -> dict:
        return {**os.environ, "TMPDIR": str(self.tmp)}

    def run(self, *args, timeout=300) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "vscmg", *map(str, args)], cwd=self.cwd, capture_output=True,
                              text=True, timeout=timeout, env=self.env())

    def start(self, *args) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-m", "vscmg", *map(str, args)], cwd=self.cwd, text=True,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=self.env())

    def leftovers(self) -> list[str]:
        return sorted(p.name for p in self.tmp.iterdir())


@pytest.fixture
def command(tmp_path) -> Command:
    return Command(tmp_path)


def rewrite_ssp(source: Path, target: Path, edit=None, extra: dict | None = None, drop=()) -> Path:
    """Copy an SSP, editing its SSD (``edit(root)`` on the lxml tree) and adding members ``extra``."""
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            if info.filename in drop:
                continue
            data = zin.read(info)
            if info.filename == SSD_NAME and edit is not None:
                root = etree.fromstring(data)
                edit(root)
                data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
            zout.writestr(info.filename, data)
        for name, data in (extra or {}).items():
            zout.writestr(name, data)
    return target


def connections(root):
    return root.find("ssd:System/ssd:Connections", namespaces=NS)


def find_connection(root, end_element: str, end_connector: str):
    for c in connections(root):
        if c.get("endElement") == end_element and c.get("endConnector") == end_connector:
            return c
    raise KeyError((end_element, end_connector))


@pytest.fixture(scope="session")
def faulty_disturbance(tmp_path_factory) -> Path:
    """The fixture Disturbance replacement (raises or outputs NaN from fault_time on), built with pythonfmu."""
    from pythonfmu.builder import FmuBuilder

    out = tmp_path_factory.mktemp("faulty")
    return Path(FmuBuilder.build_FMU(FIXTURES / "faulty_disturbance.py", dest=out / "FaultyDisturbance.fmu"))
