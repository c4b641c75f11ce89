"""What ``vscmg info`` prints of one component: its variables as a table."""

from __future__ import annotations

from pathlib import Path

from vscmg.errors import ConfigurationError
from vscmg.user_cache import temporary_prefix


def component_table(system, name: str) -> str:
    """Every variable of one component's FMU: causality, type, unit, start value and description."""
    import shutil
    import tempfile

    from fmpy import read_model_description

    from vscmg.cosim.ssp import extract_member

    if name not in system.components:
        raise ConfigurationError(f"'{system.path}' has no component '{name}' "
                                 f"(components: {', '.join(system.components)})")
    tmp = Path(tempfile.mkdtemp(prefix=temporary_prefix("info")))
    try:
        fmu = extract_member(system.path, system.components[name].source, tmp)
        md = read_model_description(str(fmu), validate=False)
    except Exception as exc:
        raise ConfigurationError(f"component {name}: not a readable FMU ({exc})") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    rows = [(f"{name}.{v.name}", v.causality, v.type, v.unit or "", "" if v.start is None else str(v.start),
             " ".join((v.description or "").split()))
            for v in md.modelVariables if v.causality in ("parameter", "input", "output")]
    order = {"parameter": 0, "input": 1, "output": 2}
    rows.sort(key=lambda r: order[r[1]])
    head = ("name", "causality", "type", "unit", "start", "description")
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(5)]
    lines = [f"{md.modelName}: {md.description or ''}".rstrip(": ")]
    for r in [head, *rows]:
        lines.append("  ".join(r[i].ljust(widths[i]) for i in range(5)) + "  " + r[5])
    return "\n".join(lines)


def system_info(system) -> dict:
    """What ``vscmg info --json`` prints of an SSP: components, connections, parameter sets with
    their descriptions and system variants, the system's own parameters, the default experiment."""
    blocks: dict[str, set[str]] = {}  # the system's own parameters (--set spacecraft.I_Ws[1]=1.4) -> blocks set
    for name, targets in system.system_parameters.items():
        blocks.setdefault(name.split("[")[0], set()).update(component for component, _ in targets)
    return {
        "components": {name: {"source": c.source, "connectors": len(c.connectors)}
                       for name, c in system.components.items()},
        "connections": len(system.connections),
        "parameter_sets": list(system.parameter_sets),
        "parameter_set_descriptions": parameter_set_descriptions(system),
        "default_parameter_set": system.default_parameter_set,
        "system_variants": {name: member for name, member in system.variants.items()},
        "system_parameters": {base: sorted(components) for base, components in blocks.items()},
        "stop_time": system.stop_time,
        "step": system.step,
    }


def parameter_set_descriptions(system) -> dict[str, str]:
    """Parameter set -> the description its SSV gives ("" where it gives none)."""
    from vscmg.cosim.ssp import parse_xml, read_member
    from vscmg.errors import SspError

    out = {}
    for name, member in system.parameter_sets.items():
        try:
            root = parse_xml(read_member(system.path, member), f"'{system.path}': {member}")
            out[name] = " ".join((root.get("description") or "").split())
        except SspError:
            out[name] = ""
    return out


def system_table(system) -> str:
    """``vscmg info``: the SSP as tables a person reads (``--json`` gives system_info)."""
    info = system_info(system)
    step = f"{info['step']:g} s" if info["step"] else "not given"
    stop = f"{info['stop_time']:g} s" if info["stop_time"] else "not given"
    structures = sorted({system.structure, *info["system_variants"].values()})
    lines = [f"{system.path}: {len(info['components'])} components in {len(structures)} system variants "
             f"({', '.join(structures)}); the default one, {system.structure}, has {info['connections']} connections; "
             f"default experiment: step {step}, stop {stop}", "", "Components"]
    width = max(len(n) for n in info["components"])
    for name, c in info["components"].items():
        lines.append(f"  {name.ljust(width)}  {c['connectors']:4d} variables  {c['source']}"
                     + ("" if any(a == name or b == name for a, _, b, _ in system.connections) else
                        "  (in a system variant only)"))
    lines += ["", f"Parameter sets (vscmg run -p NAME; the default: {info['default_parameter_set']})"]
    width = max(len(n) for n in info["parameter_sets"])
    for name in info["parameter_sets"]:
        variant = info["system_variants"].get(name, system.structure)
        lines.append(f"  {name.ljust(width)}  {variant:<22}  {info['parameter_set_descriptions'].get(name, '')}")
    if info["system_parameters"]:
        lines += ["", "The spacecraft's parameters (--set spacecraft.NAME[i]=VALUE sets every block listed)"]
        width = max(len(n) for n in info["system_parameters"])
        for name, components in info["system_parameters"].items():
            lines.append(f"  {name.ljust(width)}  {', '.join(components)}")
    lines += ["", "vscmg info COMPONENT lists one component's parameters, inputs and outputs; --json gives this as "
              "JSON."]
    return "\n".join(lines)
