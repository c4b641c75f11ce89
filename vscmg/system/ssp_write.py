"""Writing the workbench's SSP 1.0 archive (``system.ssp``); ``ssp`` reads and checks it.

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

import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, indent, register_namespace, tostring

from fmpy import read_model_description

from vscmg.cosim.ssp import (
    NS,
    OUTPUT_ANNOTATION,
    RATES_ANNOTATION,
    ROLE_ATTRIBUTES,
    ROLES_ANNOTATION,
    SSD_NAME,
    SYSTEM_PARAMETERS_ANNOTATION,
    VARIANTS_ANNOTATION,
    VSCMG_NS,
    check_size,
    component_set_member,
    parse_xml,
    read_member,
    read_system,
)
from vscmg.errors import SspError
from vscmg.results.output import write_atomic

BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset")


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _fmt(value) -> str:
    return repr(float(value)) if isinstance(value, float) else str(value)


@dataclass
class ParameterSetSpec:
    """A named parameter set: ``values`` maps ``Component.variable`` to a value; ``rates`` a
    component to its communication step [s] (a multiple of the system's step; the others step at
    the system's step), written as the set's annotation ``org.vscmg-workbench.rates``."""

    name: str
    description: str
    values: dict[str, float | int | str]
    rates: dict[str, float] = field(default_factory=dict)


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
    roles: dict[str, str | None] | None = None
    """What plays which part in it (vscmg.roles.Roles' fields), declared in its SSD."""

    @property
    def member(self) -> str:
        return f"{self.name}.ssd"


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
    system_parameters: dict[str, tuple[str, ...]] | None = None,
    derived_parameters: dict[str, tuple[str, ...]] | None = None,
    roles: dict[str, str | None] | None = None,
) -> Path:
    """Write an SSP archive of the given FMUs, connections and parameter sets.

    ``SystemStructure.ssd`` holds ``components`` (default: every FMU) wired by ``connections``
    (source, destination, signal base names or (output, input) pairs: every element of each
    vector); each variant adds its own SSD, and the default SSD lists the variants with their
    sets in an annotation, and the system's own parameters (``system_parameters``: name -> the
    ``Component.parameter`` it sets; ``derived_parameters``: ``Component.parameter`` -> the system
    parameters whose sum it is) in another."""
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
                     description, None, roles)
    annotations = root.find(_q("ssd", "System")).find(_q("ssd", "Annotations"))
    if variants:
        annotation = SubElement(annotations, _q("ssc", "Annotation"), type=VARIANTS_ANNOTATION)
        listing = SubElement(annotation, f"{{{VSCMG_NS}}}Variants")
        for v in variants:
            SubElement(listing, f"{{{VSCMG_NS}}}Variant", name=v.name, source=v.member,
                       parameterSets=" ".join(v.parameter_sets))
    if system_parameters or derived_parameters:
        annotation = SubElement(annotations, _q("ssc", "Annotation"), type=SYSTEM_PARAMETERS_ANNOTATION)
        listing = SubElement(annotation, f"{{{VSCMG_NS}}}SystemParameters")
        for parameter, targets in (system_parameters or {}).items():
            SubElement(listing, f"{{{VSCMG_NS}}}SystemParameter", name=parameter, sets=" ".join(targets))
        for target, sources in (derived_parameters or {}).items():
            SubElement(listing, f"{{{VSCMG_NS}}}DerivedParameter", name=target, sumOf=" ".join(sources))
    roots = {SSD_NAME: root}
    for v in variants:
        # the same model name (OMSimulator takes it as an identifier; results keep their prefix)
        roots[v.member] = _ssd_root(descriptions, v.components, v.connections, by_name[v.parameter_sets[0]],
                                    v.stop_time, v.step or step, name, v.description or description,
                                    v.output_interval, v.roles)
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
              name: str, description: str, output_interval: float | None,
              roles: dict[str, str | None] | None = None) -> Element:
    """One SystemStructureDescription: the components, their connectors and bindings to the
    ``bound`` set, the connections, the units, the default experiment, the roles."""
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
    if roles:
        annotation = SubElement(system.find(_q("ssd", "Annotations")), _q("ssc", "Annotation"), type=ROLES_ANNOTATION)
        SubElement(annotation, f"{{{VSCMG_NS}}}Roles",
                   {attribute: roles[role] for attribute, role in ROLE_ATTRIBUTES.items() if roles.get(role)})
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
                check_size(system.path, info)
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
    if ps.rates and component is None:
        annotation = SubElement(SubElement(root, _q("ssv", "Annotations")), _q("ssc", "Annotation"),
                                type=RATES_ANNOTATION)
        listing = SubElement(annotation, f"{{{VSCMG_NS}}}Rates")
        for comp, step in ps.rates.items():
            SubElement(listing, f"{{{VSCMG_NS}}}Rate", component=comp, step=_fmt(float(step)))
    return root


