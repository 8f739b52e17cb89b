"""Declared invariants: k-induction over the step relation, else BMC to a stated depth.

The step relation carries everything the model keeps between ticks: machine states and timers,
prev() and lowpass() slots, and each ramp's start, target, progress and length. Inputs range over
every value of the real type including NaN and the infinities, with any age: an invariant must
survive faulty sensors. Parameters range over their declared intervals.
"""

from __future__ import annotations

import time
from typing import Any

from .. import ir
from .arith import make_arith
from .cex import extract
from .encode import Frame
from .engine import Budget, InductionResult, bmc, k_induction
from .report import PropertyResult


def check_one(spec: ir.Spec, inv: ir.Invariant, depth: int, kmax: int, budget: Budget, deadline: float) -> PropertyResult:
    t0 = time.monotonic()
    label = make_arith("float", spec.real).label

    def prop(fr: Frame) -> object:
        return fr.inv(inv)

    base: dict[str, Any] = dict(prop="invariant", name=f"invariant {inv.name}", arithmetic=label)
    # The first tick first: most violations show there, and finding one from the initial state
    # is cheaper than refuting induction steps; a longer BMC runs only when induction fails.
    res = bmc(spec, make_arith("float", spec.real), prop, min(depth, 1), budget, deadline=deadline)
    if res.status == "clean":
        ind = k_induction(spec, make_arith("float", spec.real), prop, kmax, budget, deadline=deadline)
        if ind.status != "proved":
            res = bmc(spec, make_arith("float", spec.real), prop, depth, budget, deadline=deadline)
    else:
        ind = InductionResult("unknown", 0, "not tried")
    text = f"{inv.text!r} (line {inv.loc.line})"
    if res.status == "violated":
        w = extract(res.system, res.model, res.depth)
        return PropertyResult(**base, verdict="violated", method=f"BMC, fails at tick {res.depth - 1}",
                              detail=text, depth=res.depth, witness=w, data={"tick": res.depth - 1},
                              seconds=time.monotonic() - t0)
    if ind.status == "proved" and res.status == "clean":
        return PropertyResult(**base, verdict="proved", method=f"k-induction, k={ind.k}", detail=text, k=ind.k,
                              seconds=time.monotonic() - t0)
    if res.status == "clean":
        why = "not inductive" if ind.status == "not_inductive" else f"induction undecided ({ind.reason})"
        return PropertyResult(**base, verdict="bounded", method=f"BMC, holds for the first {res.depth} ticks",
                              detail=f"{text}\n{why} up to k={ind.k}", depth=res.depth, seconds=time.monotonic() - t0)
    return PropertyResult(**base, verdict="unknown", method=f"BMC undecided after {res.depth} ticks",
                          detail=f"{text}\n{res.reason}; induction: {ind.status} {ind.reason}", depth=res.depth,
                          seconds=time.monotonic() - t0)


def check_all(spec: ir.Spec, depth: int, kmax: int, budget: Budget, deadline: float) -> list[PropertyResult]:
    return [check_one(spec, inv, depth, kmax, budget, deadline) for inv in spec.invariants]
