"""Which of a trace's inputs have a new sample at a tick: what a sensor would send then.

A sample is new at tick k when the trace has one (age below the never-fresh mark) and its age
did not grow by a whole tick since tick k-1: a recording's dropout, or a sensor stream that
stops, then sends nothing, and the receiver sees the input age, as the trace says it does.
"""

from __future__ import annotations

import numpy as np

from gaitspec import ir
from gaitspec.sim.traces.trace import NEVER_MS, Trace


def new_samples(spec: ir.Spec, trace: Trace) -> dict[str, np.ndarray]:
    """input name -> (T,) bool: the input has a new sample at that tick."""
    period_ms = 1000.0 / trace.rate_hz
    out: dict[str, np.ndarray] = {}
    for i in spec.inputs:
        age = np.asarray(trace.ages_ms[i.name]).astype(np.int64)
        present = age < NEVER_MS
        grew = np.zeros(len(age), bool)
        grew[1:] = age[1:] >= age[:-1] + period_ms - 1e-9
        out[i.name] = present & ~(grew & present[np.r_[0, np.arange(len(age) - 1)]])
    return out


def tick_values(spec: ir.Spec, trace: Trace, k: int, new: dict[str, np.ndarray]) -> dict[str, float | list[float]]:
    """The physical values of the inputs with a new sample at tick k (bools as 0.0 / 1.0)."""
    vals: dict[str, float | list[float]] = {}
    for i in spec.inputs:
        if not new[i.name][k]:
            continue
        v = trace.values[i.name][k]
        if i.kind is ir.Ty.BOOL:
            vals[i.name] = 1.0 if (v == v and v != 0) else 0.0
        elif i.size is None:
            vals[i.name] = float(v)
        else:
            vals[i.name] = [float(x) for x in v]
    return vals
