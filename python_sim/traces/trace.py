"""Traces: per-tick input values and ages at the spec's rate, plus reference columns.

A trace is what a runner (the Python model or the compiled C) consumes. It is built from a CSV
recording by `gaitspec.sim.traces.tracefile`, or made by the synthetic gait generator.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gaitspec import ir

# Age given to an input that has no sample yet or no source at all: never fresh.
NEVER_MS = 4294967295


@dataclass
class Trace:
    rate_hz: float
    time_s: np.ndarray  # (T,) tick times
    # input -> (T,) or (T, n) values in float64 or the spec's real type; bools as 0/1; NaN if absent
    values: dict[str, np.ndarray]
    ages_ms: dict[str, np.ndarray]  # input -> (T,) uint32 age of the value at each tick
    reference: dict[str, np.ndarray] = field(default_factory=dict)  # e.g. contact_l, contact_r
    source: str = ""
    warnings: list[str] = field(default_factory=list)  # what the reader warned about

    @property
    def ticks(self) -> int:
        return int(self.time_s.shape[0])

    def slice(self, start: int, stop: int) -> Trace:
        return Trace(
            self.rate_hz,
            self.time_s[start:stop],
            {k: v[start:stop] for k, v in self.values.items()},
            {k: v[start:stop] for k, v in self.ages_ms.items()},
            {k: v[start:stop] for k, v in self.reference.items()},
            self.source,
            self.warnings,
        )


def empty_inputs(spec: ir.Spec, ticks: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Values (NaN) and ages (never fresh) for every input of the spec."""
    values: dict[str, np.ndarray] = {}
    ages: dict[str, np.ndarray] = {}
    for i in spec.inputs:
        shape = (ticks,) if i.size is None else (ticks, i.size)
        values[i.name] = np.full(shape, np.nan)
        ages[i.name] = np.full(ticks, NEVER_MS, dtype=np.uint32)
    return values, ages


def make_trace(spec: ir.Spec, columns: dict[str, np.ndarray], rate_hz: float | None = None) -> Trace:
    """A trace from per-tick arrays named after the inputs; missing inputs are absent (stale).

    `columns` maps an input name to its values (fresh every tick) and may give
    `<input>_age_ms` arrays to override the ages.
    """
    rate = rate_hz or spec.rate_hz
    ticks = max(len(v) for v in columns.values())
    values, ages = empty_inputs(spec, ticks)
    for i in spec.inputs:
        if i.name in columns:
            arr = np.asarray(columns[i.name], dtype=np.float64)
            values[i.name] = arr.reshape(values[i.name].shape)
            ages[i.name] = np.zeros(ticks, dtype=np.uint32)
        if f"{i.name}_age_ms" in columns:
            ages[i.name] = np.asarray(columns[f"{i.name}_age_ms"], dtype=np.uint32)
    return Trace(rate, np.arange(ticks) / rate, values, ages)


@dataclass
class RunResult:
    """What a runner returns: per-tick outputs and machine states."""

    outputs: dict[str, np.ndarray]  # output -> (T,) float64 (the real type's values, widened)
    states: dict[str, np.ndarray]  # machine -> (T,) int state index, after the tick's transition
    state_names: dict[str, tuple[str, ...]]
    violated: list[tuple[int, str]] = field(default_factory=list)  # (tick, invariant name)
