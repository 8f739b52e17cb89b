"""A minimal progress bar on stderr for long runs (no dependency; silent unless asked or a TTY)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """`step(label)` after each unit of work; `close()` ends the line."""

    def __init__(self, total: int, title: str, enabled: bool | None = None, stream: TextIO | None = None,
                 width: int = 30) -> None:
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.total = max(total, 1)
        self.title = title
        self.width = width
        self.done = 0
        self.t0 = time.perf_counter()

    def step(self, label: str = "") -> None:
        self.done += 1
        if not self.enabled:
            return
        filled = int(self.width * self.done / self.total)
        bar = "#" * filled + "." * (self.width - filled)
        secs = time.perf_counter() - self.t0
        # \r rewrites the same line; the padding clears a longer previous label.
        self.stream.write(f"\r{self.title} [{bar}] {self.done}/{self.total} {secs:5.1f} s {label:<28.28}")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
