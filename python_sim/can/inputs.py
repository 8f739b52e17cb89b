"""The latest value of each bound input with its arrival time, as the generated C glue keeps it.

A scalar input counts as received once a frame carrying it came. An array input on several
pages counts as received only when every page came, and its arrival time is that of its
OLDEST page (so a page that stops makes the whole input age). Ages are
`(now_us - arrival_us) // 1000` in uint32 arithmetic, UINT32_MAX when never received.
Values are stored as decoded, never clamped: the step's range check makes them invalid.
"""

from __future__ import annotations

from typing import Any

from gaitspec import ir

U32 = 0xFFFFFFFF


class InputTable:
    def __init__(self, spec: ir.Spec) -> None:
        self.spec = spec
        self.values: dict[str, Any] = {}
        self._elem_us: dict[str, list[int | None]] = {}  # arrival of each element (its page)
        for i in spec.inputs:
            self.values[i.name] = 0.0 if i.size is None else [0.0] * i.size
            self._elem_us[i.name] = [None] * i.width

    def store(self, inputs: dict[str, float | dict[int, float]], now_us: int) -> None:
        """The inputs one decoded frame carries (scalars by name, arrays as {element: value})."""
        for name, v in inputs.items():
            arrival = self._elem_us.get(name)
            if arrival is None:
                continue
            if isinstance(v, dict):
                arr = self.values[name]
                for e, x in v.items():
                    arr[e] = float(x)
                    arrival[e] = now_us & U32
            else:
                self.values[name] = float(v)
                arrival[0] = now_us & U32

    def arrival_us(self, name: str, now_us: int) -> int | None:
        """The arrival time of an input (of its oldest element), None if not all came yet."""
        times = self._elem_us[name]
        if any(t is None for t in times):
            return None
        # the oldest by age, not by value: the clock may wrap
        return max(times, key=lambda t: (now_us - t) & U32)  # type: ignore[operator, return-value]

    def ages_ms(self, now_us: int) -> dict[str, int]:
        out: dict[str, int] = {}
        for i in self.spec.inputs:
            t = self.arrival_us(i.name, now_us)
            out[i.name] = U32 if t is None else ((now_us - t) & U32) // 1000
        return out

    def snapshot(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, list) else v) for k, v in self.values.items()}
