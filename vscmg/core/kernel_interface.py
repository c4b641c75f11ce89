"""The compiled kernels' interface, read from its one declaration, ``kernels.h``.

kernels.c includes the header; this module reads the same file: the status codes and limits
(``#define VSCMG_<NAME> <integer>``), the layout of every buffer the kernels read or write
(``#define VSCMG_<NAME>_LAYOUT "name:size ..."``, a size a number or ``n``, a ``{...}*n`` group
repeated per unit) and each function's argument types.  ``native.py`` binds the functions from it
and sizes its buffers by it; the Plant, TorquePlant and Controller FMUs check their variables
against the layouts when they declare them, so a mismatch fails the build, not a run.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path

HEADER = Path(__file__).with_name("kernels.h")

_CONSTANT = re.compile(r"^#define VSCMG_(\w+) (-?\d+)\b")
_LAYOUT = re.compile(r'^#define VSCMG_(\w+)_LAYOUT "([^"]*)"')
_FUNCTION = re.compile(r"^(int|void) (vscmg_\w+)\((.*)\);$")
_FIELD = re.compile(r"(\w+):(\d+|n)")


@dataclass(frozen=True)
class Layout:
    """A buffer: fixed fields, then (optionally) a group of fields repeated once per unit."""

    name: str
    fields: tuple[tuple[str, int | str], ...]  # (name, size or "n")
    per_unit: tuple[tuple[str, int], ...] = ()

    def fields_for(self, n: int) -> list[tuple[str, int]]:
        """(field, size) in buffer order for n units (a per-unit group is named ``unit``)."""
        out = [(name, n if size == "n" else size) for name, size in self.fields]
        if self.per_unit:
            out.append(("unit", n * sum(size for _, size in self.per_unit)))
        return out

    def size(self, n: int) -> int:
        """Values in the buffer for n units."""
        return sum(size for _, size in self.fields_for(n))

    def slices(self, n: int) -> dict[str, slice]:
        """Each field's slice of the buffer for n units."""
        out, start = {}, 0
        for name, size in self.fields_for(n):
            out[name] = slice(start, start + size)
            start += size
        return out

    def check(self, declared: list[tuple[str, int]], n: int, what: str) -> None:
        """RuntimeError unless ``declared`` (name, size) is this layout for n units."""
        expected = self.fields_for(n)
        if list(declared) != expected:
            raise RuntimeError(f"{what} does not match the compiled kernels' layout VSCMG_{self.name}_LAYOUT "
                               f"in kernels.h: declared {declared}, kernels.h {expected}")


@dataclass(frozen=True)
class Function:
    name: str
    returns: str  # "int" or "void"
    arguments: tuple[str, ...]  # "int", "double" or "pointer"


@dataclass(frozen=True)
class Interface:
    constants: dict[str, int]
    layouts: dict[str, Layout]
    functions: dict[str, Function]


def _layout(name: str, text: str) -> Layout:
    group = re.search(r"\{([^}]*)\}\*n", text)
    per_unit: tuple[tuple[str, int], ...] = ()
    if group:
        per_unit = tuple((f, int(s)) for f, s in _FIELD.findall(group.group(1)))
        text = text[:group.start()] + text[group.end():]
    fields = tuple((f, s if s == "n" else int(s)) for f, s in _FIELD.findall(text))
    return Layout(name, fields, per_unit)


def _argument(text: str, where: str) -> str:
    text = " ".join(text.replace("const ", "").split())
    if "*" in text:
        return "pointer"
    kind = text.rsplit(" ", 1)[0]
    if kind not in ("int", "double"):
        raise ValueError(f"{where}: argument '{text}' is not int, double or a pointer")
    return kind


@cache
def read(path: Path = HEADER) -> Interface:
    """The interface declared in ``path`` (kernels.h)."""
    constants, layouts, functions = {}, {}, {}
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        where = f"{path.name}:{number}"
        if m := _LAYOUT.match(line):
            layouts[m.group(1)] = _layout(m.group(1), m.group(2))
        elif m := _CONSTANT.match(line):
            constants[m.group(1)] = int(m.group(2))
        elif m := _FUNCTION.match(line):
            args = tuple(_argument(a, where) for a in m.group(3).split(","))
            functions[m.group(2)] = Function(m.group(2), m.group(1), args)
    return Interface(constants, layouts, functions)
