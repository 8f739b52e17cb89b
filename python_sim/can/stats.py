"""What a node counts on the bus, and how it prints it: frames sent, received, lost, latency."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np


@dataclass
class BusStats:
    sent: int = 0
    received: int = 0
    lost: int = 0  # frames expected (commands per tick) that never came
    expected: int = 0
    by_kind: Counter[str] = field(default_factory=Counter)  # received frames by what they carry
    latency_ns: list[int] = field(default_factory=list)  # sensor frames sent -> first command back
    elapsed_s: float = 0.0

    def latency_summary(self) -> str:
        if not self.latency_ns:
            return "no sensor-to-command latency measured"
        a = np.asarray(self.latency_ns, dtype=np.float64) / 1e6
        return (f"sensor-to-command latency over {len(a)} ticks: p50 {np.percentile(a, 50):.3f} ms, "
                f"p99 {np.percentile(a, 99):.3f} ms, max {a.max():.3f} ms")

    def latency_percentiles_ms(self) -> tuple[float, float]:
        a = np.asarray(self.latency_ns or [0], dtype=np.float64) / 1e6
        return float(np.percentile(a, 50)), float(np.percentile(a, 99))

    def lines(self) -> list[str]:
        rate = (self.sent + self.received) / self.elapsed_s if self.elapsed_s > 0 else 0.0
        kinds = ", ".join(f"{k} {n}" for k, n in sorted(self.by_kind.items())) or "none"
        return [
            f"frames sent: {self.sent}",
            f"frames received: {self.received} ({kinds})",
            f"frames lost: {self.lost} of {self.expected} commands expected",
            f"bus traffic: {rate:.0f} frames/s over {self.elapsed_s:.2f} s",
            self.latency_summary(),
        ]
