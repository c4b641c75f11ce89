"""What a command shows and hears at the terminal: the progress line, and interrupts (SIGINT,
SIGTERM) turned into a flag the run polls."""

from __future__ import annotations

import signal
import sys

INTERRUPTED = 130
"""Exit status of a command stopped by SIGINT or SIGTERM (results up to then are written)."""


def fail(message: str, code: int = 2) -> int:
    """Print ``vscmg: error: MESSAGE`` as one line on stderr; returns the exit status ``code``."""
    print(f"vscmg: error: {' '.join(str(message).split())}", file=sys.stderr)
    return code


class Interrupts:
    """SIGINT and SIGTERM only set a flag while a command runs: the master polls it at every
    communication point and stops there, so an interrupt never lands inside an FMU's code
    (where it would turn into an FMU failure) and never loses what was computed."""

    SIGNALS = ("SIGINT", "SIGTERM")

    def __init__(self):
        self.received: str | None = None
        self._previous: dict = {}

    def __enter__(self) -> Interrupts:
        for name in self.SIGNALS:
            number = getattr(signal, name)
            self._previous[number] = signal.signal(number, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for number, handler in self._previous.items():
            signal.signal(number, handler)

    def _handle(self, number, _frame) -> None:
        if self.received is None:
            self.received = signal.Signals(number).name

    def is_set(self) -> bool:
        return self.received is not None


class Progress:
    """A one-line progress bar on stderr (only when stderr is a terminal), then the writing stages."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.last = -1
        self.shown = False  # something is on the line (the bar or a stage): done() clears it
        self.started: float | None = None

    def __call__(self, done: float, total: float) -> None:
        if not self.enabled:
            return
        import time

        now = time.monotonic()
        if self.started is None:
            self.started = now
        pct = int(100 * done / total)
        if pct != self.last:
            self.last = pct
            bar = "#" * (pct // 4)
            elapsed = now - self.started
            eta = f"ETA {elapsed / pct * (100 - pct):.0f} s" if pct else "ETA -"
            sys.stderr.write(f"\r\033[K[{bar:<25}] {pct:3d}%  t = {done:.1f} / {total:.1f} s  "
                             f"({elapsed:.0f} s, {eta})")
            sys.stderr.flush()
            self.shown = True

    def stage(self, what: str) -> None:
        if self.enabled:
            sys.stderr.write(f"\r\033[K{what} ...")
            sys.stderr.flush()
            self.shown = True

    def done(self) -> None:
        if self.enabled and self.shown:
            sys.stderr.write("\r\033[K")
            sys.stderr.flush()
            self.shown = False


def print_progress(done: int, total: int, elapsed: float, stream=sys.stderr) -> None:
    """A one-line progress bar over runs with the ETA."""
    width = 30
    filled = int(width * done / total)
    eta = elapsed / done * (total - done) if done else float("nan")
    text = f"[{'#' * filled}{'.' * (width - filled)}] {done}/{total} runs, {elapsed:.0f} s, ETA {eta:.0f} s"
    if stream.isatty():
        stream.write("\r" + text + ("\n" if done == total else ""))
    else:
        stream.write(text + "\n")
    stream.flush()


class StdoutError(OSError):
    """Standard output could not be written (a full disk, a closed or broken descriptor)."""


class _GuardedStdout:
    """Standard output whose write errors are StdoutError: the command says so in one line instead
    of a traceback, and keeps what it wrote to files."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise StdoutError(exc.errno, exc.strerror) from None

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise StdoutError(exc.errno, exc.strerror) from None

    def __getattr__(self, name):
        return getattr(self._stream, name)


def guard_standard_streams() -> None:
    """Standard descriptors 0-2 that were closed at the start (``vscmg run >&-``) are opened on
    the null device, so that no file the command opens takes their number (an FMU's or a
    library's print would go into it) and its lines are dropped; standard output's write errors
    become StdoutError."""
    import os

    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)
    if sys.stdout is None:
        sys.stdout = open(1, "w", closefd=False)  # noqa: SIM115 - the process's own stream
    if sys.stderr is None:
        sys.stderr = open(2, "w", closefd=False)  # noqa: SIM115
    if sys.stdin is None:
        sys.stdin = open(0, closefd=False)  # noqa: SIM115
    _register_users_bytes()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.reconfigure(errors=USERS_BYTES)
        except (AttributeError, ValueError):  # not a text stream of the io module (a test's capture)
            pass
    sys.stdout = _GuardedStdout(sys.stdout)


USERS_BYTES = "vscmg.users-bytes"
"""Encoding error handler of the standard streams: a path the user gave in a locale that cannot
spell it (LC_ALL=C: ASCII) is written back as the bytes the user typed, not as ``\\udcc3``
escapes; a character of the workbench's own text that the locale lacks (a degree sign) is
backslash-escaped."""


def _register_users_bytes() -> None:
    import codecs

    def users_bytes(error: UnicodeError):
        if not isinstance(error, UnicodeEncodeError):
            raise error
        chunk = error.object[error.start:error.end]
        if all("\udc80" <= c <= "\udcff" for c in chunk):  # surrogateescape: the undecodable bytes
            return bytes(ord(c) - 0xDC00 for c in chunk), error.end
        return codecs.backslashreplace_errors(error)

    codecs.register_error(USERS_BYTES, users_bytes)
