"""Real-time ticks on absolute deadlines (perf_counter_ns), so that a long run does not drift.

Tick k is due at `t0 + k * period`; waiting is done by the caller's receive function (a bus
read with a timeout), so frames are handled while waiting. A tick that starts late is counted,
and its lateness kept for the printed distribution; the next deadline stays where it was.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Lateness:
    """How late each tick started, in ns after its deadline."""

    late_after_ns: int
    samples_ns: list[int] = field(default_factory=list)

    @property
    def late(self) -> int:
        return sum(1 for s in self.samples_ns if s > self.late_after_ns)

    def summary(self) -> str:
        if not self.samples_ns:
            return "no ticks"
        a = np.asarray(self.samples_ns, dtype=np.float64) / 1e3
        return (f"{self.late} of {len(a)} ticks late by more than {self.late_after_ns / 1e3:g} us "
                f"(lateness p50 {np.percentile(a, 50):.0f} us, p99 {np.percentile(a, 99):.0f} us, max {a.max():.0f} us)")


class Deadlines:
    """Absolute deadlines every `period_ns` from the first call to `start()`."""

    def __init__(self, period_ns: int, late_after_ns: int | None = None) -> None:
        if period_ns <= 0:
            raise ValueError("the tick period must be positive")
        self.period_ns = period_ns
        self.t0_ns = 0
        self.lateness = Lateness(late_after_ns if late_after_ns is not None else period_ns // 2)

    def start(self, t0_ns: int | None = None) -> None:
        self.t0_ns = time.perf_counter_ns() if t0_ns is None else t0_ns

    def deadline(self, k: int) -> int:
        return self.t0_ns + k * self.period_ns

    def wait(self, k: int, receive: Callable[[float], object]) -> int:
        """Call `receive(timeout_s)` until tick k is due; returns (and counts) its lateness in ns."""
        due = self.deadline(k)
        while (now := time.perf_counter_ns()) < due:
            receive((due - now) / 1e9)
        late = now - due
        self.lateness.samples_ns.append(late)
        return late
