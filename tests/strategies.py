"""Hypothesis strategies for the default spec: parameters within range and input traces."""

from __future__ import annotations

from typing import Any

import numpy as np
from hypothesis import strategies as st

from gaitspec import ir
from gaitspec.sim.traces.trace import NEVER_MS, Trace, empty_inputs


@st.composite
def params_for(draw: st.DrawFn, spec: ir.Spec) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for p in spec.params:
        if p.kind is ir.Ty.ENUM:
            out[p.name] = draw(st.sampled_from(p.members))
        elif p.kind is ir.Ty.BOOL:
            out[p.name] = draw(st.booleans())
        else:
            out[p.name] = draw(st.one_of(st.sampled_from([p.lo, p.hi, p.default]),
                                         st.floats(p.lo, p.hi, allow_nan=False)))
    return out


def _value(draw: st.DrawFn, inp: ir.Input, base: float) -> float:
    lo, hi = inp.lo or 0.0, inp.hi or 1.0
    kind = draw(st.sampled_from(["base", "base", "base", "base", "edge", "wild", "any"]))
    if kind == "base":
        return base
    if kind == "edge":
        return float(draw(st.sampled_from([lo, hi])))
    if kind == "wild":
        return float(draw(st.sampled_from([np.nan, np.inf, -np.inf, hi + 1.0, lo - 1.0, -0.0])))
    return float(draw(st.floats(lo, hi, allow_nan=False)))


@st.composite
def traces_for(draw: st.DrawFn, spec: ir.Spec, max_ticks: int = 120) -> Trace:
    """Walking-like segments with abrupt changes, boundary values, NaN, inf and stale inputs."""
    n = draw(st.integers(1, max_ticks))
    values, ages = empty_inputs(spec, n)
    seg = draw(st.lists(st.integers(1, 40), min_size=1, max_size=12))
    for i in spec.inputs:
        ages[i.name][:] = 0
        k = 0
        level_idx = 0
        while k < n:
            length = seg[level_idx % len(seg)]
            level_idx += 1
            if i.kind is ir.Ty.BOOL:
                values[i.name][k:k + length] = draw(st.sampled_from([1.0, 1.0, 1.0, 0.0]))
            else:
                lo, hi = i.lo or 0.0, i.hi or 1.0
                base = float(draw(st.sampled_from([lo, hi, (lo + hi) / 2, lo + 0.02 * (hi - lo), lo + 0.2 * (hi - lo)])))
                for t in range(k, min(k + length, n)):
                    if i.size is None:
                        values[i.name][t] = _value(draw, i, base) if draw(st.integers(0, 9)) == 0 else base
                    else:
                        values[i.name][t, :] = base
                        if draw(st.integers(0, 9)) == 0:
                            values[i.name][t, draw(st.integers(0, i.size - 1))] = _value(draw, i, base)
            if draw(st.integers(0, 7)) == 0:  # a stale stretch
                ages[i.name][k:k + length] = draw(st.sampled_from([int(i.fresh_ms), int(i.fresh_ms) + 1, NEVER_MS]))
            k += length
    return Trace(spec.rate_hz, np.arange(n) / spec.rate_hz, values, ages)
