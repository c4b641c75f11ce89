"""Reading and checking the workbench's SSP 1.0 archive (``system.ssp``); ``ssp_write`` writes it.

Layout: ``SystemStructure.ssd`` + ``resources/<Component>.fmu`` + one parameter set per
scenario, twice: ``resources/<set>.ssv`` (every value, ``Component.variable`` names: what
fmpy's ``read_ssv`` and ``vscmg run -p`` read) and ``resources/<set>/<Component>.ssv`` (that
component's values, its own variable names); further system structures (``<variant>.ssd``) for
the sets that run on other blocks or wiring.  Every member is read with size limits, every XML
parsed safely, and what is wrong is named with the archive and the member.
"""

from __future__ import annotations

import copy
import dataclasses
import os
import shutil
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from vscmg.errors import SspError

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
SSD_NAME = "SystemStructure.ssd"

VARIANTS_ANNOTATION = "org.vscmg-workbench.variants"
OUTPUT_ANNOTATION = "org.vscmg-workbench.output"
SYSTEM_PARAMETERS_ANNOTATION = "org.vscmg-workbench.system-parameters"
ROLES_ANNOTATION = "org.vscmg-workbench.roles"
RATES_ANNOTATION = "org.vscmg-workbench.rates"
ROLE_ATTRIBUTES = {"plant": "plant", "reference": "reference", "controller": "controller",
                   "powerCommand": "power_command"}
"""The roles annotation's attributes -> vscmg.roles.Roles' fields."""
VSCMG_NS = "https://github.com/vscmg-workbench/ssp"


@dataclass
class ComponentInfo:
    name: str
    source: str  # path inside the archive
    connectors: dict[str, tuple[str, str]] = field(default_factory=dict)  # name -> (kind, type)
    units: dict[str, str] = field(default_factory=dict)  # Real connector name -> unit, where declared


def component_set_member(set_name: str, component: str) -> str:
    """The archive member of one component's share of a parameter set."""
    return f"resources/{set_name}/{component}.ssv"


# -- reading -------------------------------------------------------------------------
MAX_MEMBER_BYTES = 256 * 2**20
"""Largest uncompressed size of one archive member that the workbench reads or extracts."""
MAX_XML_BYTES = 32 * 2**20
"""Largest uncompressed size of the SSD or an SSV."""


@dataclass
class SystemInfo:
    """What the master needs from an SSP: components, connections, parameter sets."""

    path: Path
    components: dict[str, ComponentInfo]
    connections: list[tuple[str, str, str, str]]  # (start element, start connector, end element, end connector)
    parameter_sets: dict[str, str]  # name -> path inside the archive, in binding order
    default_parameter_set: str | None
    stop_time: float | None
    step: float | None
    structure: str = SSD_NAME  # the SSD member read
    variants: dict[str, str] = field(default_factory=dict)  # parameter set -> SSD member of its variant
    output_interval: float | None = None  # the workbench's recording interval annotation [s]
    system_parameters: dict[str, list[tuple[str, str]]] = field(default_factory=dict)
    """The system's own parameters: name (``spacecraft.I_Ws[1]``) -> the (component, parameter) pairs it
    sets, among this structure's components."""
    derived_parameters: dict[tuple[str, str], list[str]] = field(default_factory=dict)
    """(component, parameter) -> the system parameters whose sum it is (GimbalMotors.J_g = I_Wg + I_Gg)."""
    roles: dict[str, str | None] = field(default_factory=dict)
    """What plays which part, as the SSD declares it (vscmg.roles.Roles' fields; empty: not declared)."""



def _member_path(path: Path, source: str, what: str) -> str:
    """``source`` as a member name inside the archive; anything that leaves it is rejected."""
    parts = source.replace("\\", "/").split("/")
    if source.startswith(("/", "\\")) or ":" in parts[0] or ".." in parts or not source.strip():
        raise SspError(f"'{path}': {what} '{source}' is not a path inside the archive")
    return "/".join(p for p in parts if p not in ("", "."))


def check_size(path: Path, info: zipfile.ZipInfo, limit: int | None = None) -> None:
    """SspError when an archive member is larger uncompressed than ``limit`` (default MAX_MEMBER_BYTES)."""
    limit = MAX_MEMBER_BYTES if limit is None else limit
    if info.file_size > limit:
        raise SspError(f"'{path}': member '{info.filename}' expands to {info.file_size / 2**20:.0f} MiB, more than "
                       f"the {limit / 2**20:.0f} MiB the workbench reads from an SSP")


def read_member(path: Path, name: str, limit: int | None = None) -> bytes:
    """One member of the archive (XML: at most MAX_XML_BYTES), after checking its uncompressed size."""
    limit = MAX_XML_BYTES if limit is None else limit
    with zipfile.ZipFile(path) as z:
        try:
            info = z.getinfo(name)
        except KeyError:
            raise SspError(f"'{path}' has no member '{name}'") from None
        check_size(path, info, limit)
        return z.read(info)


def parse_xml(data: bytes, where: str):
    """Parse SSP XML with a parser that refuses DTDs, entities and network access (no XXE, no
    entity expansion), whatever the lxml version's defaults."""
    from lxml import etree

    if b"<!DOCTYPE" in data[:65536] or b"<!ENTITY" in data[:65536]:
        raise SspError(f"{where} declares a DTD or entities, which SSP files do not use")
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, huge_tree=False)
    try:
        root = etree.fromstring(data, parser=parser)
    except etree.XMLSyntaxError as exc:
        raise SspError(f"{where} is not well-formed XML: {exc}") from None
    if root.getroottree().docinfo.internalDTD is not None:
        raise SspError(f"{where} declares a DTD or entities, which SSP files do not use")
    return root


def extract_member(path: Path, name: str, target_dir: Path, reuse: bool = False) -> Path:
    """Copy one archive member below ``target_dir`` (its own name, never outside) and return the file.

    ``reuse``: ``target_dir`` holds this archive's members only (its caller names it by the
    archive's content), so a member already there of the right size is this one and is not
    copied again; a new copy is written beside it and renamed into place, so a process that
    reads it never sees half a file, and two that extract it at once both succeed."""
    target = target_dir.joinpath(*name.split("/"))
    if not target.resolve().is_relative_to(target_dir.resolve()):
        raise SspError(f"'{path}': member '{name}' is not a path inside the archive")
    with zipfile.ZipFile(path) as z:
        info = z.getinfo(name)
        check_size(path, info)
        if reuse and target.is_file() and target.stat().st_size == info.file_size:
            return target
        target.parent.mkdir(parents=True, exist_ok=True)
        part = target.with_name(f".{target.name}.{os.getpid()}.part") if reuse else target
        try:
            with z.open(info) as src, open(part, "wb") as dst:
                shutil.copyfileobj(src, dst, 1 << 20)
            if reuse:
                os.replace(part, target)
        finally:
            if reuse:
                part.unlink(missing_ok=True)
    return target


@dataclass(frozen=True)
class ArchiveIdentity:
    """What tells one archive file from another, or from itself rewritten: its resolved path,
    inode, size, modification and change times, and every member's CRC-32 (one stat and one
    read of the zip directory).  What a process keeps of what it read from an archive is kept
    under this (a campaign worker reads the same archive for every run)."""

    path: str
    inode: int
    size: int
    mtime_ns: int
    ctime_ns: int
    crcs: tuple[tuple[str, int], ...]

    @classmethod
    def of(cls, path: Path) -> ArchiveIdentity:
        stat = path.stat()
        with zipfile.ZipFile(path) as z:
            crcs = tuple(sorted((info.filename, info.CRC) for info in z.infolist()))
        return cls(str(path.resolve()), stat.st_ino, stat.st_size, stat.st_mtime_ns, stat.st_ctime_ns, crcs)


READS_KEPT = 96
"""How many results of reading archives a process keeps (systems, parameter sets and the
members' modelDescriptions: several builds of the seven-FMU system); the oldest go first."""
_READS: dict[tuple, object] = {}


def kept(key: tuple, read: Callable[[], object], copied: bool = True) -> object:
    """What ``read()`` returned for ``key`` before, else what it returns now; ``copied``: each
    caller gets a deep copy of its own (for what callers may change; a value nobody changes is
    shared).  Errors are not kept: a broken archive is read, and reported, every time.  The size
    limits are part of the key: what was read under other limits is read again."""
    key = (*key, MAX_XML_BYTES, MAX_MEMBER_BYTES)
    if key not in _READS:
        value = read()
        if len(_READS) >= READS_KEPT:
            _READS.pop(next(iter(_READS)))
        _READS[key] = copy.deepcopy(value) if copied else value
        return value
    return copy.deepcopy(_READS[key]) if copied else _READS[key]


def read_system(path: str | Path, parameter_set: str | None = None) -> SystemInfo:
    """Read and validate an SSP archive (fmpy's SSP reader with the SSP 1.0 XML schema).

    The system is ``SystemStructure.ssd``, or the variant SSD that the default SSD's
    annotation assigns to ``parameter_set`` (see :class:`SystemVariant`).

    Checked here, so that every tool of the workbench trusts the same things: the archive
    and its XML (no DTDs or entities, sizes within limits), that every component's source is
    a member of the archive, and that the connections join declared connectors of declared
    components, from an output to an input, with at most one connection into each input.
    """
    path = Path(path)
    if not path.is_file():
        raise SspError(f"SSP file '{path}' not found (build it with: vscmg build-fmus)")
    if not zipfile.is_zipfile(path):
        raise SspError(f"'{path}' is not an SSP archive (not a zip file)")
    try:
        identity = ArchiveIdentity.of(path)
    except (OSError, zipfile.BadZipFile, ValueError):
        return _read_system(path, parameter_set)  # not kept: reading it says what is wrong
    system = kept(("system", identity, parameter_set), lambda: _read_system(path, parameter_set))
    return dataclasses.replace(system, path=path)  # as this caller names it


def _read_system(path: Path, parameter_set: str | None) -> SystemInfo:
    """read_system's reading and checks, every time."""
    from fmpy.ssp.ssd import Component, add_tree_info, handle_system, validate_tree

    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
        if SSD_NAME not in names:
            raise SspError(f"'{path}' has no {SSD_NAME}")
        root = parse_xml(read_member(path, SSD_NAME), f"'{path}': {SSD_NAME}")
        variants = _variants(path, root, names)
        shared, derived = _system_parameters(root)
        structure = variants.get(parameter_set, SSD_NAME) if parameter_set else SSD_NAME
        if structure != SSD_NAME:
            root = parse_xml(read_member(path, structure), f"'{path}': {structure}")
        validate_tree(root, "SystemStructureDescription.xsd")
        system = handle_system(root.find("ssd:System", namespaces=NS), filename=str(path))
        add_tree_info(system)
    except SspError:
        raise
    except Exception as exc:
        raise SspError(f"'{path}' is not a valid SSP 1.0 archive: {exc}") from None
    components = {}
    for element in system.elements:
        if not isinstance(element, Component):
            raise SspError(f"'{path}': nested systems are not supported ({element.name})")
        source = _member_path(path, element.source or "", f"component {element.name}: source")
        if source not in names:
            raise SspError(f"'{path}': component {element.name} refers to missing '{element.source}'")
        info = ComponentInfo(element.name, source)
        types, info.units = _connector_types(root, element.name)
        for c in element.connectors:
            info.connectors[c.name] = (c.kind, types.get(c.name, ""))
        components[element.name] = info
    connections = [(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in system.connections]
    check_connections(path, components, connections)
    # every parameter set in the archive can be picked by name; the bound one is the default
    sets = {Path(m).stem: m for m in sorted(names)
            if m.startswith("resources/") and m.count("/") == 1 and m.endswith(".ssv")}
    default = None
    for owner, bindings in [(None, system.parameterBindings)] + [(e.name, e.parameterBindings)
                                                                   for e in system.elements]:
        for binding in bindings:
            if not binding.source:
                continue
            source = _member_path(path, binding.source, "parameter binding source")
            if source not in names:
                raise SspError(f"'{path}': parameter binding refers to missing '{binding.source}'")
            if owner is None:  # a system-level binding of the whole set (older archives, other tools)
                sets[Path(source).stem] = source
                default = Path(source).stem
            elif source == component_set_member(Path(source).parent.name, owner):
                default = Path(source).parent.name
    if default is not None and default not in sets:
        raise SspError(f"'{path}': the bound parameter set '{default}' has no resources/{default}.ssv")
    stop, step, interval = _experiment(path, root)
    shared = {name: present for name, targets in shared.items()
              if (present := [(c, v) for c, v in targets if c in components])}
    derived = {target: sources for target, sources in derived.items() if target[0] in components}
    return SystemInfo(path, components, connections, sets, default, stop, step, structure, variants, interval,
                      shared, derived, _roles(path, root, components))


def _roles(path: Path, root, components) -> dict[str, str | None]:
    """The roles the SSD declares (its own annotation), each naming one of its components."""
    item = next((a.find(f"{{{VSCMG_NS}}}Roles") for a in root.iterfind(".//ssc:Annotation", namespaces=NS)
                 if a.get("type") == ROLES_ANNOTATION), None)
    if item is None:
        return {}
    roles: dict[str, str | None] = {}
    for attribute, role in ROLE_ATTRIBUTES.items():
        value = item.get(attribute) or None
        component = value.split(".", 1)[0] if value else None
        if component is not None and component not in components:
            raise SspError(f"'{path}': the roles annotation names {attribute}='{value}', but the system has no "
                           f"component '{component}'")
        roles[role] = value
    return roles


def _system_parameters(root) -> tuple[dict[str, list[tuple[str, str]]], dict[tuple[str, str], list[str]]]:
    """The system parameters and the derived component parameters the default SSD's annotation lists."""
    shared: dict[str, list[tuple[str, str]]] = {}
    derived: dict[tuple[str, str], list[str]] = {}
    for item in root.iterfind(f".//{{{VSCMG_NS}}}SystemParameter"):
        shared[item.get("name") or ""] = [tuple(target.split(".", 1)) for target in (item.get("sets") or "").split()]
    for item in root.iterfind(f".//{{{VSCMG_NS}}}DerivedParameter"):
        derived[tuple((item.get("name") or "").split(".", 1))] = (item.get("sumOf") or "").split()
    return shared, derived


def read_all_structures(path: str | Path) -> SystemInfo:
    """The default system with the components of every variant SSD merged in (each variant
    read and validated): what names a study, ``vscmg info`` or a figure may use anywhere in the
    archive.  Connections and bindings are the default system's."""
    system = read_system(path)
    seen = {SSD_NAME}
    for set_name, member in system.variants.items():
        if member in seen:
            continue
        seen.add(member)
        variant = read_system(path, set_name)
        for name, info in variant.components.items():
            system.components.setdefault(name, info)
        for name, targets in variant.system_parameters.items():
            merged = system.system_parameters.setdefault(name, [])
            merged += [target for target in targets if target not in merged]
        for target, sources in variant.derived_parameters.items():
            system.derived_parameters.setdefault(target, sources)
    return system


def system_parameter_values(system: SystemInfo, values: dict[str, str]) -> dict[str, str]:
    """The system parameters' values in ``values`` (``Component.variable`` -> text, e.g. a parameter
    set's): each that of the first block that has it."""
    out = {}
    for name, targets in system.system_parameters.items():
        found = next((values[f"{c}.{v}"] for c, v in targets if f"{c}.{v}" in values), None)
        if found is not None:
            out[name] = found
    return out


def _variants(path: Path, root, names: set[str]) -> dict[str, str]:
    """Parameter set -> the variant SSD that runs it, from the default SSD's annotation."""
    found: dict[str, str] = {}
    for variant in root.iterfind(f".//{{{VSCMG_NS}}}Variant"):
        source = _member_path(path, variant.get("source") or "", f"system variant '{variant.get('name')}'")
        if source not in names:
            raise SspError(f"'{path}': system variant '{variant.get('name')}' refers to missing '{source}'")
        for set_name in (variant.get("parameterSets") or "").split():
            found[set_name] = source
    return found


def _connector_types(root, component: str) -> tuple[dict[str, str], dict[str, str]]:
    """(connector name -> SSP type (Real, Integer, Boolean, String, Enumeration), connector name ->
    unit where one is declared) of one component."""
    types, units = {}, {}
    for element in root.findall("ssd:System/ssd:Elements/ssd:Component", namespaces=NS):
        if element.get("name") != component:
            continue
        for connector in element.findall("ssd:Connectors/ssd:Connector", namespaces=NS):
            for child in connector:
                if isinstance(child.tag, str) and child.tag.startswith("{" + NS["ssc"] + "}"):
                    types[connector.get("name")] = child.tag.split("}", 1)[1]
                    if child.get("unit"):
                        units[connector.get("name")] = child.get("unit")
                    break
    return types, units


def _connection_text(connection: tuple[str, str, str, str]) -> str:
    sc, so, dc, di = connection
    return f"connection {sc}.{so} -> {dc}.{di}"


def check_connections(path, components: dict[str, ComponentInfo], connections, variables=None) -> None:
    """Every connection runs from an existing output to an existing input, at most one into each input.

    ``components`` holds the connectors the SSD declares; ``variables`` (optional) maps a
    component to its FMU's variables ``{name: causality}``, which must agree.
    """
    driven: dict[tuple[str, str], tuple[str, str, str, str]] = {}
    where = f"'{path}': " if path else ""
    for connection in connections:
        sc, so, dc, di = connection
        text = _connection_text(connection)
        for comp, connector, kind in ((sc, so, "output"), (dc, di, "input")):
            if comp not in components:
                raise SspError(f"{where}{text} names an unknown component '{comp}'")
            declared = components[comp].connectors
            if declared and connector not in declared:
                raise SspError(f"{where}{text}: {comp} declares no connector '{connector}'")
            if declared and declared[connector][0] != kind:
                raise SspError(f"{where}{text}: {comp}.{connector} is an {declared[connector][0]}, not an {kind}")
            if variables is not None and comp in variables:
                causality = variables[comp].get(connector)
                if causality is None:
                    raise SspError(f"{where}{text}: the FMU of {comp} has no variable '{connector}'")
                if causality != kind:
                    raise SspError(f"{where}{text}: {comp}.{connector} is an {causality} of its FMU, not an {kind}")
        if (dc, di) in driven:
            raise SspError(f"{where}{dc}.{di} is driven by two connections: {_connection_text(driven[(dc, di)])} "
                           f"and {text}")
        driven[(dc, di)] = connection


def _experiment(path: Path, root) -> tuple[float | None, float | None, float | None]:
    """DefaultExperiment stopTime, the OMSimulator fixed step and the workbench's output interval
    of the parsed SSD, when present."""
    stop = step = interval = None
    try:
        de = root.find("ssd:DefaultExperiment", namespaces=NS)
        if de is not None and de.get("stopTime") is not None:
            stop = float(de.get("stopTime"))
        fsm = root.find(".//oms:FixedStepMaster", namespaces=NS)
        if fsm is not None and fsm.get("stepSize") is not None:
            step = float(fsm.get("stepSize"))
        output = root.find(f".//{{{VSCMG_NS}}}Output")
        if output is not None and output.get("interval") is not None:
            interval = float(output.get("interval"))
    except ValueError as exc:
        raise SspError(f"'{path}': DefaultExperiment or FixedStepMaster: {exc}") from None
    return stop, step, interval


def connector_units(ssp: SystemInfo) -> dict[str, str]:
    """``Component.connector`` -> unit of every connector the SSD declares with one."""
    return {f"{c}.{name}": unit for c, info in ssp.components.items() for name, unit in info.units.items()}


def string_parameters(ssp: SystemInfo) -> set[str]:
    """``Component.variable`` of every String parameter of the system's FMUs (the SSD leaves them
    out): in the workbench's FMUs each names a file the FMU reads (tables)."""
    import io

    found = set()
    with zipfile.ZipFile(ssp.path) as archive:
        for name, info in ssp.components.items():
            with zipfile.ZipFile(io.BytesIO(archive.read(info.source))) as fmu:
                root = parse_xml(fmu.read("modelDescription.xml"), f"'{ssp.path}': {info.source}")
            for variable in root.iter("ScalarVariable"):
                if variable.get("causality") == "parameter" and variable.find("String") is not None:
                    found.add(f"{name}.{variable.get('name')}")
    return found


def read_parameter_set(ssp: SystemInfo, name: str) -> list[tuple[str, str, str]]:
    """(``Component.variable``, type, value text) of a parameter set in the archive."""
    from fmpy.ssp.ssd import read_ssv

    if name not in ssp.parameter_sets:
        known = ", ".join(ssp.parameter_sets) or "none"
        raise SspError(f"'{ssp.path}' has no parameter set '{name}' (available: {known})")
    resource = ssp.parameter_sets[name]

    def read() -> list[tuple[str, str, str]]:
        try:
            parse_xml(read_member(ssp.path, resource), f"'{ssp.path}': {resource}")
            ps = read_ssv(str(ssp.path), resource=resource, validate=True)
        except SspError:
            raise
        except Exception as exc:
            raise SspError(f"'{ssp.path}': parameter set '{name}' is invalid: {exc}") from None
        return [(p.name, p.type, p.value) for p in ps.parameters]

    try:
        identity = ArchiveIdentity.of(Path(ssp.path))
    except (OSError, zipfile.BadZipFile, ValueError):
        return read()
    return kept(("parameter set", identity, resource), read)


def read_rates(ssp: SystemInfo, name: str) -> dict[str, float]:
    """Component -> communication step [s] the parameter set ``name`` gives (its rates annotation;
    empty where it has none: every component at the system's step)."""
    if name not in ssp.parameter_sets:
        return {}
    resource = ssp.parameter_sets[name]
    where = f"'{ssp.path}': {resource}"
    root = parse_xml(read_member(ssp.path, resource), where)
    rates: dict[str, float] = {}
    for annotation in root.iterfind(".//ssc:Annotation", namespaces=NS):
        if annotation.get("type") != RATES_ANNOTATION:
            continue
        for item in annotation.iterfind(f".//{{{VSCMG_NS}}}Rate"):
            component, text = item.get("component") or "", item.get("step") or ""
            try:
                rates[component] = float(text)
            except ValueError:
                raise SspError(f"{where}: the rate of '{component}' is '{text}', not a number of seconds") from None
    return rates
