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
