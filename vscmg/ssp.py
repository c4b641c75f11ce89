"""Writing and reading the workbench's SSP 1.0 archive (``system.ssp``).

Layout: ``SystemStructure.ssd`` + ``resources/<Component>.fmu`` + one parameter
set per scenario in ``resources/<name>.ssv``.  The SSD declares every connector of
every component (inputs, outputs, parameters) with its type and unit, the
connections of the block diagram, the parameter sets as system-level
``ssd:ParameterBinding``s (the default last, so that a tool applying them all in
order ends with the default), a ``DefaultExperiment`` and the fixed-step
annotation that OMSimulator reads.
"""

from __future__ import annotations

import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, indent, register_namespace, tostring

from fmpy import read_model_description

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


def _connector_type(variable) -> str:
    return {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
            "String": "String"}[variable.type]


def write_ssp(
    path: str | Path,
    fmus: dict[str, Path],
    connections: tuple[tuple[str, str, tuple[str, ...]], ...],
    parameter_sets: list[ParameterSetSpec],
    default_set: str,
    stop_time: float,
    step: float,
    name: str = "VSCMGWorkbench",
    description: str = "",
) -> Path:
    """Write an SSP archive of the given FMUs, connections and parameter sets."""
    for prefix, uri in NS.items():
        register_namespace(prefix, uri)
    descriptions = {comp: read_model_description(str(p), validate=False) for comp, p in fmus.items()}

    root = Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=name)
    if description:
        root.set("description", description)
    system = SubElement(root, _q("ssd", "System"), name="Workbench")
    sets = sorted(parameter_sets, key=lambda s: s.name == default_set)  # default last
    bindings = SubElement(system, _q("ssd", "ParameterBindings"))
    for ps in sets:
        SubElement(bindings, _q("ssd", "ParameterBinding"), source=f"resources/{ps.name}.ssv")
    elements = SubElement(system, _q("ssd", "Elements"))
    units: dict[str, object] = {}
    for comp, md in descriptions.items():
        element = SubElement(elements, _q("ssd", "Component"), name=comp, source=f"resources/{comp}.fmu",
                             type="application/x-fmu-sharedlibrary")
        if md.description:
            element.set("description", md.description)
        connectors = SubElement(element, _q("ssd", "Connectors"))
        for u in md.unitDefinitions:
            units[u.name] = u
        for v in md.modelVariables:
            if v.causality not in ("input", "output", "parameter"):
                continue
            c = SubElement(connectors, _q("ssd", "Connector"), name=v.name, kind=v.causality)
            if v.description:
                c.set("description", v.description)
            typed = SubElement(c, _q("ssc", _connector_type(v)))
            if v.type == "Real" and v.unit:
                typed.set("unit", v.unit)
    conns = SubElement(system, _q("ssd", "Connections"))
    for src, dst, bases in connections:
        outputs = [v.name for v in descriptions[src].modelVariables
                   if v.causality == "output" and v.name.split("[", 1)[0] in bases]
        inputs = {v.name for v in descriptions[dst].modelVariables if v.causality == "input"}
        missing_bases = [b for b in bases if not any(o.split("[", 1)[0] == b for o in outputs)]
        if missing_bases:
            raise ValueError(f"{src} has no output {', '.join(missing_bases)} to connect to {dst}")
        for out in outputs:
            if out not in inputs:
                raise ValueError(f"{dst} has no input '{out}' for the output {src}.{out}")
            SubElement(conns, _q("ssd", "Connection"), startElement=src, startConnector=out,
                       endElement=dst, endConnector=out)
    annotations = SubElement(system, _q("ssd", "Annotations"))
    annotation = SubElement(annotations, _q("ssc", "Annotation"), type="org.openmodelica")
    oms = SubElement(annotation, _q("oms", "Annotations"))
    info = SubElement(oms, _q("oms", "SimulationInformation"))
    SubElement(info, _q("oms", "FixedStepMaster"), description="oms-ma", stepSize=_fmt(float(step)),
               absoluteTolerance="1e-06", relativeTolerance="1e-06")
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
    SubElement(root, _q("ssd", "DefaultExperiment"), startTime="0.0", stopTime=_fmt(float(stop_time)))

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=path.parent, prefix=path.name, suffix=".tmp", delete=False) as tmp:
        tmp_path = Path(tmp.name)
    try:
        with zipfile.ZipFile(tmp_path, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr(SSD_NAME, _xml(root))
            for comp, p in fmus.items():
                z.write(p, f"resources/{comp}.fmu")
            for ps in sets:
                z.writestr(f"resources/{ps.name}.ssv", _xml(_parameter_set_xml(ps, descriptions, units)))
        tmp_path.replace(path)
    finally:
        tmp_path.unlink(missing_ok=True)
    return path


def _xml(root: Element) -> bytes:
    indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="utf-8")


def _parameter_set_xml(ps: ParameterSetSpec, descriptions, units) -> Element:
    root = Element(_q("ssv", "ParameterSet"), version="1.0", name=ps.name, description=ps.description)
    params = SubElement(root, _q("ssv", "Parameters"))
    for full_name, value in ps.values.items():
        comp, var = full_name.split(".", 1)
        variables = {v.name: v for v in descriptions[comp].modelVariables}
        if var not in variables or variables[var].causality != "parameter":
            raise ValueError(f"parameter set '{ps.name}': {comp} has no parameter '{var}'")
        v = variables[var]
        p = SubElement(params, _q("ssv", "Parameter"), name=full_name)
        kind = _connector_type(v)
        attrs = {"value": str(value).lower() if kind == "Boolean" else _fmt(value)}
        if kind == "Real" and v.unit:
            attrs["unit"] = v.unit
        SubElement(p, _q("ssv", kind), attrs)
    return root


# -- reading -------------------------------------------------------------------------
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


class SspError(ValueError):
    """The SSP file is missing, corrupt or not what the workbench expects."""


def read_system(path: str | Path) -> SystemInfo:
    """Read and validate an SSP archive (fmpy's SSP reader with the SSP 1.0 XML schema)."""
    from fmpy.ssp.ssd import Component, read_ssd

    path = Path(path)
    if not path.is_file():
        raise SspError(f"SSP file '{path}' not found (build it with: python build_fmus.py)")
    if not zipfile.is_zipfile(path):
        raise SspError(f"'{path}' is not an SSP archive (not a zip file)")
    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
        if SSD_NAME not in names:
            raise SspError(f"'{path}' has no {SSD_NAME}")
        ssd = read_ssd(str(path), validate=True)
    except SspError:
        raise
    except Exception as exc:
        raise SspError(f"'{path}' is not a valid SSP 1.0 archive: {exc}") from None
    system = ssd.system
    components = {}
    for element in system.elements:
        if not isinstance(element, Component):
            raise SspError(f"'{path}': nested systems are not supported ({element.name})")
        if element.source not in names:
            raise SspError(f"'{path}': component {element.name} refers to missing '{element.source}'")
        info = ComponentInfo(element.name, element.source)
        for c in element.connectors:
            info.connectors[c.name] = (c.kind, getattr(c, "type", None) or "")
        components[element.name] = info
    connections = []
    for c in system.connections:
        if c.startElement not in components or c.endElement not in components:
            raise SspError(f"'{path}': connection {c.startElement}.{c.startConnector} -> "
                           f"{c.endElement}.{c.endConnector} names an unknown component")
        connections.append((c.startElement, c.startConnector, c.endElement, c.endConnector))
    sets = {}
    for binding in system.parameterBindings:
        if binding.source:
            sets[Path(binding.source).stem] = binding.source
    stop, step = _experiment(path)
    return SystemInfo(path, components, connections, sets, list(sets)[-1] if sets else None, stop, step)


def _experiment(path: Path) -> tuple[float | None, float | None]:
    """DefaultExperiment stopTime and the OMSimulator fixed step, when present."""
    from lxml import etree

    with zipfile.ZipFile(path) as z:
        root = etree.fromstring(z.read(SSD_NAME))
    stop = step = None
    de = root.find("ssd:DefaultExperiment", namespaces=NS)
    if de is not None and de.get("stopTime") is not None:
        stop = float(de.get("stopTime"))
    fsm = root.find(".//oms:FixedStepMaster", namespaces=NS)
    if fsm is not None and fsm.get("stepSize") is not None:
        step = float(fsm.get("stepSize"))
    return stop, step


def read_parameter_set(ssp: SystemInfo, name: str) -> list[tuple[str, str, str]]:
    """(``Component.variable``, type, value text) of a parameter set in the archive."""
    from fmpy.ssp.ssd import read_ssv

    if name not in ssp.parameter_sets:
        known = ", ".join(ssp.parameter_sets) or "none"
        raise SspError(f"'{ssp.path}' has no parameter set '{name}' (available: {known})")
    try:
        ps = read_ssv(str(ssp.path), resource=ssp.parameter_sets[name], validate=True)
    except Exception as exc:
        raise SspError(f"'{ssp.path}': parameter set '{name}' is invalid: {exc}") from None
    return [(p.name, p.type, p.value) for p in ps.parameters]
