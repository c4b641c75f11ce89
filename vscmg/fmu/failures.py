"""How a slave reports a failure to its host, and pythonfmu 0.7.0's double release of a failed
instance absorbed (the slave-side part of docs/fmu-exit.md; the build- and host-side parts are
``vscmg/cosim/pythonfmu_fixes.py``).
"""

from __future__ import annotations

import functools
import sys

from ..core.errors import WorkbenchError

ENTRY_POINTS = ("setup_experiment", "enter_initialization_mode", "exit_initialization_mode", "do_step", "terminate",
                "get_real", "set_real", "get_integer", "set_integer", "get_boolean", "set_boolean", "get_string",
                "set_string")
"""The slave methods pythonfmu calls from C (looked up on the instance)."""
MESSAGE_LIMIT = 600
"""Longest error message an FMU reports (a parameter value or file content may be huge)."""


class FmuFailure(WorkbenchError, RuntimeError):
    """What a slave raises to its host: one printable line, safe as a C format string."""


def safe_message(exc: BaseException) -> str:
    """One printable line for ``exc``: control and non-ASCII characters escaped, at most
    MESSAGE_LIMIT characters, and '%' doubled.  pythonfmu hands the text to the FMI logger as
    its *format* string (FMI 2.0: the message is printf-formatted), so a bare '%s' in a value
    or a file name would make the host read arguments that do not exist and crash."""
    text = str(exc) if isinstance(exc, (FmuFailure, ValueError, RuntimeError)) else f"{type(exc).__name__}: {exc}"
    if isinstance(exc, UnicodeDecodeError):  # its text holds the whole undecodable buffer otherwise
        text = f"{exc.encoding} cannot decode byte 0x{exc.object[exc.start]:02x} at position {exc.start}: {exc.reason}"
    text = " ".join(text.split())
    text = text.encode("ascii", "backslashreplace").decode("ascii")
    text = "".join(c if c.isprintable() else "?" for c in text)
    if len(text) > MESSAGE_LIMIT:
        text = text[:MESSAGE_LIMIT - 3] + "..."
    return text.replace("%", "%%")


HOST_MODULE = "vscmg.cosim.fmi"
"""Loaded where the workbench's master hosts the FMU: it reads the FMU's log and says the error."""
FAILED_INSTANCES: list[tuple] = []
"""One extra reference to each failed slave, its class and its log queue (see guard_entry_points)."""


def failure(slave, exc: Exception) -> FmuFailure:
    """What an entry point of ``slave`` raises for ``exc`` (see guard_entry_points): the
    FmuFailure with a safe message, the failed instance kept referenced.  pythonfmu reports it as
    fmi2Fatal through the host's logger; a host that shows neither (ecos runs on past a failed
    step, fmpy's simulate_ssp has no logger) would leave its user with no word, so outside the
    workbench's own master the instance's first failure is also one line on standard error."""
    FAILED_INSTANCES.append((slave, type(slave), slave.log_queue))
    error = exc if isinstance(exc, FmuFailure) else FmuFailure(safe_message(exc))
    if HOST_MODULE not in sys.modules and not getattr(slave, "_failure_said", False):
        slave._failure_said = True
        name = getattr(slave, "MODEL", None) or type(slave).__name__  # (some hosts name instances by path)
        print(f"{name}: error: {str(error).replace('%%', '%')}", file=sys.stderr, flush=True)
    return error


def guard_entry_points(slave) -> None:
    """Wrap every entry point of ``slave`` so that any exception leaves it as an FmuFailure
    with a :func:`safe_message` (see there why).

    pythonfmu 0.7.0 releases the instance, its class and its log queue when it reports the
    exception (``handle_py_exception`` calls ``cleanPyObject``) and releases them again when the
    host frees the instance (``~PySlaveInstance``), which crashed the host.  Keeping one more
    reference to each of the three objects of a failed instance absorbs the second release, so
    a failed instance can be freed like any other (docs/fmu-exit.md).
    """
    for name in ENTRY_POINTS:
        method = getattr(slave, name, None)
        if method is None or getattr(method, "_guarded", False):
            continue

        def guarded(*args, _method=method):
            try:
                return _method(*args)
            except Exception as exc:
                raise failure(slave, exc) from None

        guarded = functools.wraps(method)(guarded)
        guarded._guarded = True
        setattr(slave, name, guarded)
