"""Make pythonfmu's Linux export library exit cleanly (used by build_fmus.py; see docs/fmu-exit.md).

pythonfmu 0.7.0's ``libpythonfmu-export.so`` keeps the embedded interpreter's state in a
global ``std::shared_ptr<PyState>``.  That global is destroyed twice when the host process
exits: once by its own static destructor (registered with ``__cxa_atexit`` when the library is
loaded, run by ``exit``), and again by the library's ELF destructor ``onLibraryUnload`` (an
entry of ``.fini_array``, run later by the dynamic loader), which assigns ``nullptr`` to the
already destroyed pointer and so releases its freed control block a second time.  Depending on
what else was freed in between (numpy's bundled libgfortran, scipy), glibc detects the
corruption and aborts the host (exit status 134).

The fix: point that ``.fini_array`` entry at the library's ``_fini`` (a function that only
returns), so the static destructor alone releases the state, once.  The patch edits one
relocation addend, after checking that the symbols are where it expects them; a library
without ``onLibraryUnload`` (another pythonfmu build) is left as it is.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

UNLOAD_SYMBOL = "_ZN12_GLOBAL__N_115onLibraryUnloadEv"  # (anonymous namespace)::onLibraryUnload()
NOOP_SYMBOL = "_fini"
R_X86_64_RELATIVE = 8


class PatchError(ValueError):
    """The library is not the ELF layout this patch understands."""


@dataclass
class _Section:
    name: str
    type: int
    addr: int
    offset: int
    size: int
    entsize: int
    link: int


def _sections(data: bytes) -> list[_Section]:
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        raise PatchError("not a little-endian 64-bit ELF file")
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", data, 0x3A)
    raw = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]
    names = raw[shstrndx]

    def name(offset: int) -> str:
        start = names[4] + offset
        return data[start:data.index(b"\0", start)].decode()

    return [_Section(name(r[0]), r[1], r[3], r[4], r[5], r[9], r[6]) for r in raw]


def _symbols(data: bytes, sections: list[_Section]) -> dict[str, int]:
    symtab = next((s for s in sections if s.name == ".symtab"), None)
    if symtab is None:
        raise PatchError("the library has no symbol table")
    strtab = sections[symtab.link]
    out = {}
    for k in range(symtab.size // symtab.entsize):
        st_name, _info, _other, _shndx, value, _size = struct.unpack_from("<IBBHQQ", data, symtab.offset + k * 24)
        if st_name:
            start = strtab.offset + st_name
            out[data[start:data.index(b"\0", start)].decode(errors="replace")] = value
    return out


def find_unload_destructor(data: bytes) -> tuple[int, int, int] | None:
    """(file offset of the relocation addend, onLibraryUnload address, _fini address), or None."""
    sections = _sections(data)
    symbols = _symbols(data, sections)
    if UNLOAD_SYMBOL not in symbols:
        return None
    unload, noop = symbols[UNLOAD_SYMBOL], symbols.get(NOOP_SYMBOL)
    if noop is None:
        raise PatchError(f"the library has no {NOOP_SYMBOL}")
    fini = next((s for s in sections if s.name == ".fini_array"), None)
    rela = next((s for s in sections if s.name == ".rela.dyn"), None)
    if fini is None or rela is None:
        raise PatchError("the library has no .fini_array or .rela.dyn")
    slots = range(fini.addr, fini.addr + fini.size, 8)
    for k in range(rela.size // 24):
        at = rela.offset + k * 24
        r_offset, r_info, r_addend = struct.unpack_from("<QQq", data, at)
        if r_offset in slots and r_info & 0xFFFFFFFF == R_X86_64_RELATIVE and r_addend in (unload, noop):
            return at + 16, unload, noop
    raise PatchError(f"no .fini_array relocation points at {UNLOAD_SYMBOL}")


def patch_export_library(data: bytes) -> tuple[bytes, bool]:
    """(patched library, whether it changed): the unload destructor no longer runs."""
    found = find_unload_destructor(data)
    if found is None:
        return data, False
    where, unload, noop = found
    current, = struct.unpack_from("<q", data, where)
    if current == noop:
        return data, False
    patched = bytearray(data)
    struct.pack_into("<q", patched, where, noop)
    return bytes(patched), True
