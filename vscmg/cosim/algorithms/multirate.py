"""Multi-rate exchange: each component communicates at its own step, a whole multiple m of the
base step h (docs/model.md §19), as a sampled-data system with hardware at several rates does.

At t_k the components *due* (k a multiple of their m) exchange in the visiting order with
feedthrough propagated among them, as ``propagate`` does; the others neither get inputs nor step,
and their outputs stay in the row as they were last read: held over their step (zero-order hold,
what a sampled-data loop sees of a slower block).  Each due component then steps over
[t_k, t_k + m h] (its last step ends at the stop time).  With every m = 1 this is ``propagate``,
call for call.  The power bookkeeping is unchanged: the row holds the command a fast block acted
on at every base step.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from vscmg.cosim.algorithms.base import Algorithm, Point


class MultiRate(Algorithm):
    name = "multirate"
    summary = "each component at its own step (a multiple of the base step), slower blocks' outputs held"

    def __init__(self) -> None:
        self._multiples: tuple[int, ...] = ()
        self._steps = 0
        self._cache: dict[int, tuple[tuple[int, ...], tuple[tuple[int, tuple[int, ...]], ...]]] = {}
        self._period = 1

    def prepare(self, components: Sequence[str], multiples: Mapping[str, int], steps: int) -> None:
        self._multiples = tuple(int(multiples.get(name, 1)) for name in components)
        self._steps = steps
        self._period = math.lcm(*self._multiples) if self._multiples else 1
        self._cache = {}

    def _due(self, k: int) -> tuple[tuple[int, ...], tuple[tuple[int, tuple[int, ...]], ...]]:
        """(the components due at point k, their groups by multiple), cached by k modulo the
        multiples' least common multiple."""
        key = k % self._period
        found = self._cache.get(key)
        if found is None:
            due = tuple(i for i, m in enumerate(self._multiples) if key % m == 0)
            groups: dict[int, list[int]] = {}
            for i in due:
                groups.setdefault(self._multiples[i], []).append(i)
            found = (due, tuple((m, tuple(g)) for m, g in sorted(groups.items())))
            if len(self._cache) < 4096:
                self._cache[key] = found
        return found

    def exchange(self, point: Point, k: int, timed: bool) -> None:
        if k == 0:  # everyone at the start
            point.exchange(True, timed)
            return
        due, _ = self._due(k)
        point.exchange(False, timed, None if len(due) == len(self._multiples) else due)

    def advance(self, point: Point, k: int, t: float, h: float, timed: bool) -> None:
        due, groups = self._due(k)
        if len(groups) == 1 and len(due) == len(self._multiples) and groups[0][0] == 1:
            point.step(t, h, timed)
            return
        left = self._steps - k
        for m, group in groups:
            point.step(t, min(m, left) * h, timed, group)
