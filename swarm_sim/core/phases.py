"""Where a process's wall time goes: seconds per named phase (imports, scenario, compile, flight, ...), for `fly
--verbose` and `fly --json`'s `phases_s`.

A phase is timed around plain host code (`with phases("plan"): ...` or `phases.call("plan", fn, *args)`), never
inside traced code. Phases nest: an inner phase's time is its own, not its parent's too, so the phases of one
process add up to at most its wall time.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TypeVar

ORDER = (
    "imports", "scenario", "assignment", "controller", "plan", "env", "compile", "flight", "summary", "recording",
    "video", "plot",
)  # fmt: skip
"""The order phases are reported in (the order a `fly` process runs them); any other phase follows."""

T = TypeVar("T")


class Phases:
    """Wall seconds per phase, accumulated over every time a phase is entered; `note` passes a line about the
    run's progress (a flight segment's time, a capacity rerun) to `log` as it happens (`fly --verbose`: stderr)."""

    def __init__(self, clock: Callable[[], float] = time.perf_counter, log: Callable[[str], None] | None = None):
        self.seconds: dict[str, float] = {}
        self._clock = clock
        self._log = log
        self._open: list[list] = []  # [name, when it last resumed] of the phases entered and not yet left

    @contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        now = self._clock()
        if self._open:  # the enclosing phase pauses while this one runs
            self._charge(self._open[-1], now)
        self._open.append([name, now])
        try:
            yield
        finally:
            now = self._clock()
            self._charge(self._open.pop(), now)
            if self._open:
                self._open[-1][1] = now

    def call(self, name: str, fn: Callable[..., T], *args, **kwargs) -> T:
        """fn(*args, **kwargs), timed as phase `name`."""
        with self(name):
            return fn(*args, **kwargs)

    def note(self, line: str) -> None:
        """Hand `line` to the log, if there is one."""
        if self._log is not None:
            self._log(line)

    def _charge(self, entry: list, now: float) -> None:
        self.seconds[entry[0]] = self.seconds.get(entry[0], 0.0) + now - entry[1]

    def rounded(self, ndigits: int = 3) -> dict[str, float]:
        """{phase: seconds} in ORDER, rounded (`fly --json`'s `phases_s`)."""
        rank = {name: i for i, name in enumerate(ORDER)}
        names = sorted(self.seconds, key=lambda n: rank.get(n, len(ORDER)))
        return {n: round(self.seconds[n], ndigits) for n in names}


def phase_lines(phases_s: dict[str, float]) -> list[str]:
    """One line per phase, with its share of their total (`fly --verbose`)."""
    total = sum(phases_s.values()) or 1.0
    return [f"  {name + ':':<20}{s:8.2f} s  {100 * s / total:5.1f}%" for name, s in phases_s.items()]
