"""What pythonfmu does not write into modelDescription.xml, completed from a slave's
:class:`~.variables.VariableTable`: ``UnitDefinitions``, ``unit``/``displayUnit`` attributes,
``ModelStructure/Outputs`` dependencies and ``InitialUnknowns``, and the inputs each mode
selector's choices read (``VendorAnnotations``, tool MODE_INPUTS_TOOL).
"""

from __future__ import annotations

from xml.etree.ElementTree import Element, SubElement

from .units import UNIT_FACTORS, UNITS
from .variables import Signal, VariableTable

MODE_INPUTS_TOOL = "org.vscmg-workbench.mode-inputs"
"""VendorAnnotations tool whose ``<ModeInputs>`` holds ``<Reads parameter="storage" value="2"
choice="external" inputs="SOC_storage"/>`` elements: which inputs a mode selector's choice reads."""


def complete_model_description(table: VariableTable, root: Element) -> Element:
    """Add units, output dependencies, InitialUnknowns and the mode inputs to pythonfmu's XML."""
    variables = root.find("ModelVariables")
    scalars = list(variables)
    index_of_vr = {int(sv.get("valueReference")): k + 1 for k, sv in enumerate(scalars)}
    used_units: set[str] = set()
    for signal in table.signals.values():
        if signal.kind != "real" or signal.unit is None:
            continue
        used_units.add(signal.unit)
        for vr in signal.vrs:
            real = scalars[index_of_vr[vr] - 1].find("Real")
            real.set("unit", signal.unit)
            if signal.display_unit:
                real.set("displayUnit", signal.display_unit)
    _insert_unit_definitions(root, sorted(used_units))
    _insert_mode_inputs(root, table)

    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = [(s, i) for s in table.signals.values() if s.causality == "output" for i in range(len(s.vrs))]
    outputs.sort(key=lambda si: index_of_vr[si[0].vrs[si[1]]])
    parameters = [index_of_vr[vr] for s in table.signals.values() if s.causality == "parameter" for vr in s.vrs]
    if outputs:
        out_node = SubElement(structure, "Outputs")
        init_node = SubElement(structure, "InitialUnknowns")
        for signal, i in outputs:
            deps = sorted(index_of_vr[vr] for vr in input_dependencies(table, signal, i))
            index = str(index_of_vr[signal.vrs[i]])
            SubElement(out_node, "Unknown", index=index, dependencies=" ".join(map(str, deps)))
            init_inputs = [index_of_vr[vr] for nm in signal.initial_depends_on for vr in table.signals[nm].vrs]
            init_deps = sorted(set(deps) | set(init_inputs) | set(parameters))
            SubElement(init_node, "Unknown", index=index, dependencies=" ".join(map(str, init_deps)))
    return root

def input_dependencies(table: VariableTable, signal: Signal, i: int) -> list[int]:
    """Value references of the inputs that output element i of ``signal`` depends on."""
    if signal.element_deps is not None:
        vrs = []
        for item in signal.element_deps(i):  # "name" (every element) or ("name", element index)
            if isinstance(item, str):
                vrs.extend(table.signals[item].vrs)
            else:
                vrs.append(table.signals[item[0]].vrs[item[1]])
        return vrs
    return [vr for name in signal.depends_on for vr in table.signals[name].vrs]

def _insert_unit_definitions(root: Element, names: list[str]) -> None:
    if not names:
        return
    units = Element("UnitDefinitions")
    for name in names:
        exponents, displays = UNITS[name]
        unit = SubElement(units, "Unit", name=name)
        if exponents is not None:
            base = {k: str(v) for k, v in exponents.items()}
            if name in UNIT_FACTORS:
                base["factor"] = repr(float(UNIT_FACTORS[name]))
            SubElement(unit, "BaseUnit", base)
        for display, factor in displays.items():
            SubElement(unit, "DisplayUnit", name=display, factor=repr(float(factor)))
    # FMI 2.0 order: ModelExchange?, CoSimulation?, UnitDefinitions?, TypeDefinitions?, ...
    position = [child.tag for child in root].index("CoSimulation") + 1
    root.insert(position, units)


def _insert_mode_inputs(root: Element, table: VariableTable) -> None:
    mode_inputs = table.mode_inputs
    if not mode_inputs:
        return
    annotations = root.find("VendorAnnotations")
    if annotations is None:
        annotations = Element("VendorAnnotations")
        # FMI 2.0 order: ..., LogCategories?, DefaultExperiment?, VendorAnnotations?, ModelVariables
        root.insert([child.tag for child in root].index("ModelVariables"), annotations)
    tool = SubElement(SubElement(annotations, "Tool", name=MODE_INPUTS_TOOL), "ModeInputs")  # a Tool holds one element
    for parameter, code, choice, inputs in mode_inputs:
        unknown = [name for name in inputs if table.signals.get(name) is None
                   or table.signals[name].causality != "input"]
        if unknown:
            raise ValueError(f"choice {parameter} = {choice} reads {', '.join(unknown)}, which is not an input")
        SubElement(tool, "Reads", parameter=parameter, value=str(code), choice=choice, inputs=" ".join(inputs))
