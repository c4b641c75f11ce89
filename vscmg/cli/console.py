"""What a command shows and hears at the terminal: the progress line, and interrupts (SIGINT,
SIGTERM) turned into a flag the run polls."""

from __future__ import annotations

import signal
import sys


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

    def __call__(self, done: float, total: float) -> None:
        if not self.enabled:
            return
        pct = int(100 * done / total)
        if pct != self.last:
            self.last = pct
            bar = "#" * (pct // 4)
            sys.stderr.write(f"\r[{bar:<25}] {pct:3d}%  t = {done:.1f} / {total:.1f} s")
            sys.stderr.flush()

    def stage(self, what: str) -> None:
        if self.enabled:
            sys.stderr.write(f"\r\033[K{what} ...")
            sys.stderr.flush()

    def done(self) -> None:
        if self.enabled and self.last >= 0:
            sys.stderr.write("\r\033[K")
            sys.stderr.flush()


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
