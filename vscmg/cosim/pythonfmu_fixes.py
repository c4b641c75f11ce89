"""The workarounds for pythonfmu 0.7.0 on the build and host side, in one place (docs/fmu-exit.md).

pythonfmu is pinned exactly (pyproject.toml): what follows is known to hold for that version.

1. **Exit (build side).**  pythonfmu 0.7.0's ``libpythonfmu-export.so`` keeps the embedded
   interpreter's state in a global ``std::shared_ptr<PyState>``.  That global is destroyed twice
   when the host process exits: once by its own static destructor (registered with
   ``__cxa_atexit`` when the library is loaded, run by ``exit``), and again by the library's ELF
   destructor ``onLibraryUnload`` (an entry of ``.fini_array``, run later by the dynamic loader),
   which assigns ``nullptr`` to the already destroyed pointer and so releases its freed control
   block a second time; glibc may detect the corruption and abort the host (status 134).
   :func:`patch_fmu` points that ``.fini_array`` entry at the library's ``_fini`` (a function
   that only returns), so the static destructor alone releases the state, once.  The patch edits
   one relocation addend, after checking that the symbols are where it expects them, and the
   build *fails* (:class:`PatchError`) when the library is not the one it knows.
2. **A failed instance (host side).**  pythonfmu releases a failed instance's objects when it
   reports the exception and again when the host frees it; the workbench's slaves keep one more
   reference (``vscmg/fmu/failures.py``) and say so in their build configuration
   (:func:`free_after_failure`), so the host frees them; any other pythonfmu FMU is left allocated.
3. **The end of a command (host side).**  A replacement FMU made with plain pythonfmu can still
   crash the interpreter's teardown: :func:`exit_without_teardown` ends the ``vscmg`` command
   once its files are closed and its output flushed, so that crash cannot replace its status.
"""

from __future__ import annotations

import json
import os
import struct
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

from vscmg.errors import PatchError

UNLOAD_SYMBOL = "_ZN12_GLOBAL__N_115onLibraryUnloadEv"  # (anonymous namespace)::onLibraryUnload()
NOOP_SYMBOL = "_fini"
R_X86_64_RELATIVE = 8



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
    """(patched library, whether it changed): the unload destructor no longer runs; a library
    without ``onLibraryUnload`` is returned as it is (patch_fmu refuses it)."""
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


def patch_fmu(fmu: Path) -> None:
    """Patch the Linux export library inside ``fmu`` (1 above); PatchError when an FMU's Linux
    library is absent or not the pythonfmu 0.7.0 layout the patch knows."""
    with zipfile.ZipFile(fmu) as z:
        members = [(info, z.read(info)) for info in z.infolist()]
    libraries = [info.filename for info, _ in members
                 if info.filename.startswith("binaries/linux64/") and info.filename.endswith(".so")]
    if not libraries:
        raise PatchError(f"{fmu}: no Linux export library (binaries/linux64/*.so) to patch")
    out, changed = [], False
    for info, data in members:
        if info.filename in libraries:
            data, patched = patch_export_library(data)
            if not patched and find_unload_destructor(data) is None:
                raise PatchError(f"{fmu}: {info.filename} has no {UNLOAD_SYMBOL}: not the pythonfmu 0.7.0 "
                                 "library this build patches (pin pythonfmu==0.7.0)")
            changed |= patched
        out.append((info, data))
    if changed:
        tmp = fmu.with_name(fmu.name + ".tmp")
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            for info, data in out:
                z.writestr(info, data, compress_type=zipfile.ZIP_DEFLATED)
        tmp.replace(fmu)


def free_after_failure(unzip_dir: Path) -> bool:
    """Whether the FMU's build configuration says a failed instance may be freed (2 above)."""
    try:
        config = json.loads((unzip_dir / "resources" / "vscmg_fmu" / "build_config.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return config.get("free_after_failure") is True


def exit_without_teardown(code: int) -> None:
    """End the process with ``code`` once the standard streams are flushed (3 above)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):  # a closed or full stream: nothing more to say there
            pass
    os._exit(code)
