"""The package rings (vscmg/__init__.py): each package imports only from its own ring and those
below it, no module imports itself back through others, modules stay small, and the algorithm
registry is the one list of the master's algorithms."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RINGS = ("core", "fmu", "components", "helpers", "results", "cosim", "system", "campaigns", "cli", "api")
"""Lowest first; ``helpers`` are the modules directly in vscmg/, ``api`` its __init__ and __main__."""
MAX_LINES = 500
MAX_TOP_LEVEL_MODULES = 8


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted((ROOT / "vscmg").rglob("*.py")) + sorted((ROOT / "components").glob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("").parts
        parts = ("vscmg", *rel) if rel[0] == "components" else rel
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _ring(module: str) -> str:
    parts = module.split(".")
    if module in ("vscmg", "vscmg.__main__"):
        return "api"
    return parts[1] if parts[1] in RINGS else "helpers"


def _imports(module: str, path: Path) -> set[str]:
    """Every vscmg module ``module`` imports, at the top or inside a function."""
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not target.startswith("vscmg"):
                continue
            for alias in node.names:  # ``from vscmg.x import y``: the module y where it is one
                found.add(f"{target}.{alias.name}" if f"{target}.{alias.name}" in MODULES else target)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("vscmg"))
    return {t for t in found if t in MODULES and t != module}


GRAPH = {module: _imports(module, path) for module, path in MODULES.items()}


def test_each_package_imports_only_its_own_ring_and_those_below():
    upward = [f"{m} -> {t}" for m, targets in GRAPH.items() for t in targets
              if RINGS.index(_ring(t)) > RINGS.index(_ring(m)) and _ring(t) != "api"]
    assert upward == []


def test_no_import_cycle():
    state: dict[str, int] = {}
    cycles = []

    def visit(node, stack):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(GRAPH[node]):
            if _ring(nxt) == "api":  # the package's lazy API names modules of every ring
                continue
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, stack)
        stack.pop()
        state[node] = 2

    for module in sorted(GRAPH):
        if module not in state:
            visit(module, [])
    assert cycles == []


def test_the_fmu_side_imports_nothing_of_the_host():
    """The FMUs carry vscmg.core, vscmg.fmu and their slave only (vscmg/system/build.py)."""
    host = [f"{m} -> {t}" for m, targets in GRAPH.items() if _ring(m) in ("core", "fmu", "components")
            for t in targets if _ring(t) not in ("core", "fmu", "components")]
    assert host == []


def test_modules_are_small_and_few_stand_at_the_top():
    long = {str(p.relative_to(ROOT)): n for p in MODULES.values() if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert long == {}
    top = sorted(p.name for p in (ROOT / "vscmg").glob("*.py"))
    assert len(top) <= MAX_TOP_LEVEL_MODULES, top


@pytest.mark.parametrize("package", ["system", "cosim", "results", "campaigns", "cli", "cosim.algorithms"])
def test_every_package_says_what_lives_there(package):
    doc = ast.get_docstring(ast.parse((ROOT / "vscmg" / package.replace(".", "/") / "__init__.py").read_text()))
    assert doc and len(doc.split()) > 15


def test_the_algorithm_registry_is_the_one_list_of_choices():
    """The CLI's --mode and study files offer exactly the registry's algorithms."""
    from vscmg.campaigns.study import RUN_KEYS
    from vscmg.cli.main import build_parser
    from vscmg.cosim import algorithms

    run = next(a for a in build_parser()._subparsers._group_actions[0].choices["run"]._actions
               if a.dest == "mode")
    assert tuple(run.choices) == algorithms.names() == ("propagate", "jacobi", "multirate")
    assert run.default is None and algorithms.DEFAULT == "propagate"  # None: chosen from the rates
    assert all(RUN_KEYS["mode"].test(name) for name in algorithms.names()) and not RUN_KEYS["mode"].test("gauss-seidel")


def test_every_deliberate_error_has_one_root():
    import vscmg.errors as errors
    from vscmg.campaigns import cluster, study
    from vscmg.core import integrator, native, pointing
    from vscmg.cosim import fmi, master, ssp
    from vscmg.fmu import failures

    classes = [getattr(errors, name) for name in errors.__all__] + [
        fmi.FmuError, master.SimulationError, failures.FmuFailure, integrator.IntegrationError,
        native.NonFiniteInput, pointing.PointingSingularity, ssp.SspError, study.StudyError, cluster.CampaignError]
    assert all(issubclass(cls, errors.WorkbenchError) for cls in classes)


def test_the_wheel_lists_every_package():
    """pyproject.toml names the packages one by one (components/ is mapped onto vscmg.components):
    a new subpackage missing there would be left out of the wheel."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    packages = {module for module, path in MODULES.items() if path.name == "__init__.py"}
    assert packages == listed
