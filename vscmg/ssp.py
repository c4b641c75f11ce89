"""Writing and reading the workbench's SSP 1.0 archive (``system.ssp``).

Layout: ``SystemStructure.ssd`` + ``resources/<Component>.fmu`` + one parameter set per
scenario, twice: ``resources/<set>.ssv`` (every value, ``Component.variable`` names: what
fmpy's ``read_ssv`` and ``vscmg run -p`` read) and ``resources/<set>/<Component>.ssv`` (that
component's values, its own variable names).  The SSD declares every connector of every
component (inputs, outputs and non-String parameters) with its type and unit, the
connections of the block diagram, one ``ssd:ParameterBinding`` per component to the bound
set's ``resources/<set>/<Component>.ssv`` (the form OMSimulator, libcosim and ecos all apply;
none of the three applies a system-level binding the same way), a ``DefaultExperiment`` and
the fixed-step annotation that OMSimulator reads.  :func:`export_ssp` writes a copy that
binds another set.
"""

from __future__ import annotations

import shutil
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, indent, register_namespace, tostring

from fmpy import read_model_description

from .output import write_atomic

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
SSD_NAME = "SystemStructure.ssd"
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset")


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _fmt(value) -> str:
    return repr(float(value)) if isinstance(value, float) else str(value)


@dataclass
class ParameterSetSpec:
    """A named parameter set: ``values`` maps ``Component.variable`` to a value."""

    name: str
    description: str
    values: dict[str, float | int | str]


@dataclass
class ComponentInfo:
    name: str
    source: str  # path inside the archive
    connectors: dict[str, tuple[str, str]] = field(default_factory=dict)  # name -> (kind, type)
    units: dict[str, str] = field(default_factory=dict)  # Real connector name -> unit, where declared


def _connector_type(variable) -> str:
    return {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
            "String": "String"}[variable.type]


@dataclass(frozen=True)
class SystemVariant:
    """A further system structure in the archive (``<name>.ssd``): other blocks or wiring for the
    parameter sets ``parameter_sets`` (the first is bound), e.g. the power-bus system.

    ``connections`` as for :func:`write_ssp`; ``output_interval`` [s] is the recording interval
    the workbench uses for it unless told otherwise (None: every step)."""

    name: str
    components: tuple[str, ...]
    connections: tuple
    parameter_sets: tuple[str, ...]
    stop_time: float
    output_interval: float | None = None
    description: str = ""
    step: float | None = None
    """Its communication step [s] (None: the archive's)."""

    @property
    def member(self) -> str:
        return f"{self.name}.ssd"


VARIANTS_ANNOTATION = "org.vscmg-workbench.variants"
OUTPUT_ANNOTATION = "org.vscmg-workbench.output"
VSCMG_NS = "https://github.com/vscmg-workbench/ssp"


def connection_pairs(bases) -> list[tuple[str, str]]:
    """(output base name, input base name) of each entry of a connection's signal list: a name
    joins an output and an input of that name, a pair ``(output, input)`` two different names."""
    return [(b, b) if isinstance(b, str) else (str(b[0]), str(b[1])) for b in bases]


def write_ssp(
    path: str | Path,
    fmus: dict[str, Path],
    connections: tuple[tuple[str, str, tuple], ...],
    parameter_sets: list[ParameterSetSpec],
    default_set: str,
    stop_time: float,
    step: float,
    name: str = "VSCMGWorkbench",
    description: str = "",
    variants: tuple[SystemVariant, ...] = (),
    components: tuple[str, ...] | None = None,
) -> Path:
    """Write an SSP archive of the given FMUs, connections and parameter sets.

    ``SystemStructure.ssd`` holds ``components`` (default: every FMU) wired by ``connections``
    (source, destination, signal base names or (output, input) pairs: every element of each
    vector); each variant adds its own SSD, and the default SSD lists the variants with their
    sets in an annotation."""
    for prefix, uri in NS.items():
        register_namespace(prefix, uri)
    register_namespace("vscmg", VSCMG_NS)
    descriptions = {comp: read_model_description(str(p), validate=False) for comp, p in fmus.items()}
    by_name = {ps.name: ps for ps in parameter_sets}
    if default_set not in by_name:
        raise ValueError(f"the default parameter set '{default_set}' is not among the sets")
    variant_sets = {s: v for v in variants for s in v.parameter_sets}
    for set_name in variant_sets:
        if set_name not in by_name:
            raise ValueError(f"system variant '{variant_sets[set_name].name}': no parameter set '{set_name}'")
    default_components = tuple(components or fmus)
    root = _ssd_root(descriptions, default_components, connections, by_name[default_set], stop_time, step, name,
                     description, None)
    if variants:
        annotations = root.find(_q("ssd", "System")).find(_q("ssd", "Annotations"))
        annotation = SubElement(annotations, _q("ssc", "Annotation"), type=VARIANTS_ANNOTATION)
        listing = SubElement(annotation, f"{{{VSCMG_NS}}}Variants")
        for v in variants:
            SubElement(listing, f"{{{VSCMG_NS}}}Variant", name=v.name, source=v.member,
                       parameterSets=" ".join(v.parameter_sets))
    roots = {SSD_NAME: root}
    for v in variants:
        # the same model name (OMSimulator takes it as an identifier; results keep their prefix)
        roots[v.member] = _ssd_root(descriptions, v.components, v.connections, by_name[v.parameter_sets[0]],
                                    v.stop_time, v.step or step, name, v.description or description,
                                    v.output_interval)
    sets = sorted(parameter_sets, key=lambda s: s.name == default_set)  # default last

    def write(tmp: Path) -> None:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            for member, ssd in roots.items():
                _write_member(z, member, _xml(ssd))
            for comp, p in fmus.items():
                _write_member(z, f"resources/{comp}.fmu", Path(p).read_bytes())
            for ps in sets:
                _write_member(z, f"resources/{ps.name}.ssv", _xml(_parameter_set_xml(ps, descriptions)))
                for comp in fmus:
                    if _component_values(ps, comp):
                        _write_member(z, component_set_member(ps.name, comp),
                                      _xml(_parameter_set_xml(ps, descriptions, comp)))

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_atomic(path, write)


def _ssd_root(descriptions, components, connections, bound: ParameterSetSpec, stop_time: float, step: float,
              name: str, description: str, output_interval: float | None) -> Element:
    """One SystemStructureDescription: the components, their connectors and bindings to the
    ``bound`` set, the connections, the units, the default experiment."""
    root = Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=name)
    if description:
        root.set("description", description)
    system = SubElement(root, _q("ssd", "System"), name="Workbench")
    elements = SubElement(system, _q("ssd", "Elements"))
    units: dict[str, object] = {}
    for comp in components:
        md = descriptions[comp]
        element = SubElement(elements, _q("ssd", "Component"), name=comp, source=f"resources/{comp}.fmu",
                             type="application/x-fmu-sharedlibrary")
        if md.description:
            element.set("description", md.description)
        connectors = SubElement(element, _q("ssd", "Connectors"))
        for u in md.unitDefinitions:
            units[u.name] = u
        for v in md.modelVariables:
            # String parameters (file paths for optional table modes) are left to the FMU's own
            # start values: other tools reject String connectors, and no shipped set needs one.
            if v.causality not in ("input", "output", "parameter") or v.type == "String":
                continue
            c = SubElement(connectors, _q("ssd", "Connector"), name=v.name, kind=v.causality)
            if v.description:
                c.set("description", v.description)
            typed = SubElement(c, _q("ssc", _connector_type(v)))
            if v.type == "Real" and v.unit:
                typed.set("unit", v.unit)
        if _component_values(bound, comp):
            _bind(element, component_set_member(bound.name, comp))
    conns = SubElement(system, _q("ssd", "Connections"))
    for src, dst, bases in connections:
        for out_base, in_base in connection_pairs(bases):
            outputs = [v.name for v in descriptions[src].modelVariables
                       if v.causality == "output" and v.name.split("[", 1)[0] == out_base]
            inputs = {v.name for v in descriptions[dst].modelVariables if v.causality == "input"}
            if not outputs:
                raise ValueError(f"{src} has no output {out_base} to connect to {dst}")
            for out in outputs:
                target = in_base + out[len(out_base):]
                if target not in inputs:
                    raise ValueError(f"{dst} has no input '{target}' for the output {src}.{out}")
                SubElement(conns, _q("ssd", "Connection"), startElement=src, startConnector=out,
                           endElement=dst, endConnector=target)
    _oms_annotation(system, step)
    if units:
        unit_root = SubElement(root, _q("ssd", "Units"))
        for uname in sorted(units):
            u = SubElement(unit_root, _q("ssc", "Unit"), name=uname)
            base = units[uname].baseUnit
            attrs = {}
            if base is not None:
                for key in BASE_UNITS:
                    value = getattr(base, key, None)
                    if value not in (None, 0, 0.0) and not (key == "factor" and value == 1.0):
                        attrs[key] = _fmt(value)
            SubElement(u, _q("ssc", "BaseUnit"), attrs)
    experiment = SubElement(root, _q("ssd", "DefaultExperiment"), startTime="0.0", stopTime=_fmt(float(stop_time)))
    _oms_annotation(experiment, step)
    if output_interval is not None:
        annotations = experiment.find(_q("ssd", "Annotations"))
        annotation = SubElement(annotations, _q("ssc", "Annotation"), type=OUTPUT_ANNOTATION)
        SubElement(annotation, f"{{{VSCMG_NS}}}Output", interval=_fmt(float(output_interval)))
    return root


def _write_member(z: zipfile.ZipFile, name: str, data: bytes) -> None:
    """One archive member, readable by everyone (mode 0644) once extracted."""
    info = zipfile.ZipInfo(name, date_time=(2001, 1, 1, 0, 0, 0))
    info.external_attr = 0o644 << 16
    info.compress_type = zipfile.ZIP_DEFLATED
    z.writestr(info, data)


def component_set_member(set_name: str, component: str) -> str:
    """The archive member of one component's share of a parameter set."""
    return f"resources/{set_name}/{component}.ssv"


def _component_values(ps: ParameterSetSpec, component: str) -> dict:
    """The values of ``ps`` for ``component``, by the component's own variable names."""
    prefix = component + "."
    return {name[len(prefix):]: value for name, value in ps.values.items() if name.startswith(prefix)}


def _bind(element, source: str, factory=SubElement) -> None:
    """Bind a component element to a parameter-set file: its ``ParameterBindings`` right after
    its ``Connectors`` (the SSD schema's order)."""
    bindings = factory(element, _q("ssd", "ParameterBindings"))
    factory(bindings, _q("ssd", "ParameterBinding"), source=source)
    connectors = element.find("ssd:Connectors", namespaces=NS)
    if connectors is not None:
        element.remove(bindings)
        element.insert(list(element).index(connectors) + 1, bindings)


def _oms_annotation(parent: Element, step: float) -> None:
    """OMSimulator's fixed-step master annotation (it reads it on the System and on the
    DefaultExperiment; without the latter it reports 'Wrong/deprecated content')."""
    annotations = SubElement(parent, _q("ssd", "Annotations"))
    annotation = SubElement(annotations, _q("ssc", "Annotation"), type="org.openmodelica")
    oms = SubElement(annotation, _q("oms", "Annotations"))
    info = SubElement(oms, _q("oms", "SimulationInformation"))
    SubElement(info, _q("oms", "FixedStepMaster"), description="oms-ma", stepSize=_fmt(float(step)),
               absoluteTolerance="1e-06", relativeTolerance="1e-06")


def export_ssp(source: str | Path, target: str | Path, parameter_set: str, stop_time: float | None = None) -> Path:
    """Copy an SSP archive so that its SystemStructure.ssd is the system that runs
    ``parameter_set`` (a variant's SSD becomes it; the other SSDs are left out) with every
    component bound to that set and nothing else, for tools that apply the bound set; the
    other sets stay in ``resources/``.  ``stop_time`` replaces the DefaultExperiment's stop time."""
    from lxml import etree

    system = read_system(source, parameter_set)
    if parameter_set not in system.parameter_sets:
        known = ", ".join(system.parameter_sets) or "none"
        raise SspError(f"'{system.path}' has no parameter set '{parameter_set}' (available: {known})")
    with zipfile.ZipFile(system.path) as z:
        members = set(z.namelist())
    root = parse_xml(read_member(system.path, system.structure), f"'{system.path}': {system.structure}")
    sys_el = root.find("ssd:System", namespaces=NS)
    for holder in [sys_el, *sys_el.findall("ssd:Elements/ssd:Component", namespaces=NS)]:
        for bindings in holder.findall("ssd:ParameterBindings", namespaces=NS):
            holder.remove(bindings)
    for element in sys_el.findall("ssd:Elements/ssd:Component", namespaces=NS):
        member = component_set_member(parameter_set, element.get("name"))
        if member in members:
            _bind(element, member, etree.SubElement)
    for annotation in root.iterfind(".//ssc:Annotation", namespaces=NS):
        if annotation.get("type") == VARIANTS_ANNOTATION:
            annotation.getparent().remove(annotation)
    if stop_time is not None:
        experiment = root.find("ssd:DefaultExperiment", namespaces=NS)
        experiment.set("stopTime", _fmt(float(stop_time)))
    ssd = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
    dropped = set(system.variants.values()) - {SSD_NAME}

    def write(tmp: Path) -> None:
        with zipfile.ZipFile(system.path) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
            for info in zin.infolist():
                _check_size(system.path, info)
                if info.filename in dropped:
                    continue
                _write_member(zout, info.filename, ssd if info.filename == SSD_NAME else zin.read(info))

    return write_atomic(Path(target), write)


def _xml(root: Element) -> bytes:
    indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="utf-8")


def _parameter_set_xml(ps: ParameterSetSpec, descriptions, component: str | None = None) -> Element:
    """The SSV of a parameter set: every value by ``Component.variable``, or (``component``
    given) that component's values by its own variable names."""
    root = Element(_q("ssv", "ParameterSet"), version="1.0", name=ps.name, description=ps.description)
    params = SubElement(root, _q("ssv", "Parameters"))
    for full_name, value in ps.values.items():
        comp, var = full_name.split(".", 1)
        if component is not None and comp != component:
            continue
        variables = {v.name: v for v in descriptions[comp].modelVariables}
        if var not in variables or variables[var].causality != "parameter":
            raise ValueError(f"parameter set '{ps.name}': {comp} has no parameter '{var}'")
        v = variables[var]
        p = SubElement(params, _q("ssv", "Parameter"), name=full_name if component is None else var)
        kind = _connector_type(v)
        attrs = {"value": str(value).lower() if kind == "Boolean" else _fmt(value)}
        if kind == "Real" and v.unit:
            attrs["unit"] = v.unit
        SubElement(p, _q("ssv", kind), attrs)
    return root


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


class SspError(ValueError):
    """The SSP file is missing, corrupt or not what the workbench expects."""


def _member_path(path: Path, source: str, what: str) -> str:
    """``source`` as a member name inside the archive; anything that leaves it is rejected."""
    parts = source.replace("\\", "/").split("/")
    if source.startswith(("/", "\\")) or ":" in parts[0] or ".." in parts or not source.strip():
        raise SspError(f"'{path}': {what} '{source}' is not a path inside the archive")
    return "/".join(p for p in parts if p not in ("", "."))


def _check_size(path: Path, info: zipfile.ZipInfo, limit: int | None = None) -> None:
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
        _check_size(path, info, limit)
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


def extract_member(path: Path, name: str, target_dir: Path) -> Path:
    """Copy one archive member below ``target_dir`` (its own name, never outside) and return the file."""
    target = target_dir.joinpath(*name.split("/"))
    if not target.resolve().is_relative_to(target_dir.resolve()):
        raise SspError(f"'{path}': member '{name}' is not a path inside the archive")
    with zipfile.ZipFile(path) as z:
        info = z.getinfo(name)
        _check_size(path, info)
        target.parent.mkdir(parents=True, exist_ok=True)
        with z.open(info) as src, open(target, "wb") as dst:
            shutil.copyfileobj(src, dst, 1 << 20)
    return target


def read_system(path: str | Path, parameter_set: str | None = None) -> SystemInfo:
    """Read and validate an SSP archive (fmpy's SSP reader with the SSP 1.0 XML schema).

    The system is ``SystemStructure.ssd``, or the variant SSD that the default SSD's
    annotation assigns to ``parameter_set`` (see :class:`SystemVariant`).

    Checked here, so that every tool of the workbench trusts the same things: the archive
    and its XML (no DTDs or entities, sizes within limits), that every component's source is
    a member of the archive, and that the connections join declared connectors of declared
    components, from an output to an input, with at most one connection into each input.
    """
    from fmpy.ssp.ssd import Component, add_tree_info, handle_system, validate_tree

    path = Path(path)
    if not path.is_file():
        raise SspError(f"SSP file '{path}' not found (build it with: vscmg build-fmus)")
    if not zipfile.is_zipfile(path):
        raise SspError(f"'{path}' is not an SSP archive (not a zip file)")
    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
        if SSD_NAME not in names:
            raise SspError(f"'{path}' has no {SSD_NAME}")
        root = parse_xml(read_member(path, SSD_NAME), f"'{path}': {SSD_NAME}")
        variants = _variants(path, root, names)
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
    return SystemInfo(path, components, connections, sets, default, stop, step, structure, variants, interval)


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
        for name, info in read_system(path, set_name).components.items():
            system.components.setdefault(name, info)
    return system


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
    try:
        parse_xml(read_member(ssp.path, resource), f"'{ssp.path}': {resource}")
        ps = read_ssv(str(ssp.path), resource=resource, validate=True)
    except SspError:
        raise
    except Exception as exc:
        raise SspError(f"'{ssp.path}': parameter set '{name}' is invalid: {exc}") from None
    return [(p.name, p.type, p.value) for p in ps.parameters]
