"""Messages between the workbench's own processes (a run and the processes it forks:
vscmg.results.writer's helper, vscmg.cosim.supervisor's simulation): length-prefixed pickles on a pipe.
Only ever read from a process this one forked, or that forked it."""

from __future__ import annotations

import os
import pickle
import struct


def send(fd: int, message: object) -> None:
    """Write one message (whole, also when a signal interrupts the write)."""
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(struct.pack("<I", len(data)) + data)
    while view:
        view = view[os.write(fd, view):]


def _read_exactly(fd: int, size: int) -> bytes | None:
    chunks, got = [], 0
    while got < size:
        chunk = os.read(fd, size - got)
        if not chunk:
            return None
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def receive(fd: int) -> object | None:
    """The next message, or None at end of file (the other process is gone or gave up)."""
    head = _read_exactly(fd, 4)
    if head is None:
        return None
    body = _read_exactly(fd, struct.unpack("<I", head)[0])
    return None if body is None else pickle.loads(body)
