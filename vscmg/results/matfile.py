"""MATLAB 5 MAT-files of named column vectors (what ``results.mat`` holds), written directly.

The format (MathWorks, "MAT-File Format", Level 5): a 128-byte header (descriptive text, the
subsystem offset, version 0x0100, the endian indicator ``IM`` of a little-endian writer), then
one ``miMATRIX`` element per variable: array flags (class), dimensions, name, data; every
element is a tag (type, byte count) and its data padded to 8 bytes.  Only what a run writes
is supported: real float64 column vectors (``mxDOUBLE_CLASS``) and one column cell array of
strings (``mxCELL_CLASS`` of ``mxCHAR_CLASS``, UTF-8 encoded), uncompressed.

scipy.io.savemat writes the same content, but importing scipy.io costs a run about 0.3 s of
CPU (it brings scipy.sparse), more than writing the file; tests/results/test_matfile.py reads these
files back with scipy.io.loadmat.
"""

from __future__ import annotations

import struct
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

MI_INT8, MI_INT32, MI_UINT32, MI_DOUBLE, MI_MATRIX, MI_UTF8 = 1, 5, 6, 9, 14, 16
MX_CELL_CLASS, MX_CHAR_CLASS, MX_DOUBLE_CLASS = 1, 4, 6


def _element(kind: int, data: bytes) -> bytes:
    """One data element: its tag, its data, zeros up to the next multiple of 8 bytes."""
    return struct.pack("<II", kind, len(data)) + data + b"\0" * (-len(data) % 8)


def _matrix(name: str, mx_class: int, dims: tuple[int, ...], content: bytes) -> bytes:
    head = (_element(MI_UINT32, struct.pack("<II", mx_class, 0))
            + _element(MI_INT32, struct.pack(f"<{len(dims)}i", *dims))
            + _element(MI_INT8, name.encode("ascii")))
    return _element(MI_MATRIX, head + content)


def _check_name(name: str) -> None:
    if not (name.isascii() and name[:1].isalpha() and all(c.isalnum() or c == "_" for c in name)):
        raise ValueError(f"'{name}' is not a MATLAB variable name (a letter, then letters, digits or _)")


def column(name: str, values: np.ndarray) -> bytes:
    """The variable ``name``: an N x 1 double column."""
    _check_name(name)
    data = np.ascontiguousarray(values, dtype="<f8")
    if data.ndim != 1:
        raise ValueError(f"'{name}': a column vector needs a 1-D array, got shape {data.shape}")
    return _matrix(name, MX_DOUBLE_CLASS, (len(data), 1), _element(MI_DOUBLE, data.tobytes()))


def _char(text: str) -> bytes:
    """A 1 x len char array (0 x 0 when empty, as MATLAB stores ''), UTF-8 encoded."""
    return _matrix("", MX_CHAR_CLASS, (1, len(text)) if text else (0, 0), _element(MI_UTF8, text.encode("utf-8")))


def cell_of_strings(name: str, texts: Sequence[str]) -> bytes:
    """The variable ``name``: a k x 1 cell array of strings."""
    _check_name(name)
    return _matrix(name, MX_CELL_CLASS, (len(texts), 1), b"".join(_char(t) for t in texts))


def header(text: str = "") -> bytes:
    """The 128-byte file header."""
    text = text or f"MATLAB 5.0 MAT-file Platform: {sys.platform}, Created on: {time.asctime()} by VSCMG Workbench"
    descriptive = text.encode("ascii", "replace")[:116].ljust(116, b" ")
    return descriptive + b" " * 8 + struct.pack("<H", 0x0100) + b"IM"  # every element is written little-endian


def write_columns(path: str | Path, columns: Mapping[str, np.ndarray], strings: Mapping[str, Sequence[str]]) -> None:
    """A MAT-file of the double ``columns`` (name -> 1-D array) and the cell arrays ``strings``
    (name -> texts), in that order; ValueError for a name MATLAB would refuse or one given twice."""
    names = list(columns) + list(strings)
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"variable names given twice: {', '.join(twice)}")
    with open(path, "wb") as f:
        f.write(header())
        for name, values in columns.items():
            f.write(column(name, values))
        for name, texts in strings.items():
            f.write(cell_of_strings(name, texts))
