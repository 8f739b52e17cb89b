"""Reachability: every state of every machine is entered on some run from the initial state.

Bounded search: BMC from the initial state, tick by tick up to `depth`, with every input value
(NaN, stale and out-of-range included: the fault state is entered that way) and every
parameter value in range. A state found gets its shortest witness run. A state not found is
then put to k-induction as the invariant "never in this state": proved, it is unreachable at
any depth; otherwise it is reported as not reached within the depth searched.
"""

from __future__ import annotations

import time

import z3

from .. import ir
from .arith import make_arith
from .cex import Witness, extract
from .encode import Frame, System
from .engine import Budget, InductionResult, Session, k_induction
from .report import PropertyResult


def check_all(spec: ir.Spec, depth: int, kmax: int, budget: Budget, deadline: float) -> list[PropertyResult]:
    t0 = time.monotonic()
    arith = make_arith("float", spec.real)
    sys_ = System(spec, arith, from_init=True, tag="r_")
    s = Session(sys_, budget.query_ms)
    todo = [(m, st.index) for m in spec.machines for st in m.states if st.index != m.initial]
    found: dict[tuple[int, int], tuple[int, Witness]] = {}
    unknown: dict[tuple[int, int], str] = {}
    searched = 0
    for k in range(depth):
        if not todo or time.monotonic() > deadline:
            break
        fr = sys_.frame(k)
        searched = k + 1
        for m, idx in list(todo):
            post = fr.post(("st", m.index))
            r = s.check(post == z3.BitVecVal(idx, post.size()))
            if r == z3.sat:
                found[(m.index, idx)] = (k + 1, extract(sys_, s.model, k + 1))
                todo.remove((m, idx))
            elif r == z3.unknown:
                unknown[(m.index, idx)] = f"solver: {s.reason} at tick {k}"
    results: list[PropertyResult] = []
    search_s = (time.monotonic() - t0) / max(len(spec.machines), 1)  # one search serves all machines
    for m in spec.machines:
        t1 = time.monotonic()
        lines: list[str] = []
        bad: list[str] = []
        undecided: list[str] = []
        for st in m.states:
            key = (m.index, st.index)
            if st.index == m.initial:
                lines.append(f"{st.name}: initial")
            elif key in found:
                d = found[key][0]
                lines.append(f"{st.name}: reached at tick {d - 1}")
            else:
                proof = _prove_unreachable(spec, m, st.index, kmax, budget, deadline)
                if proof.status == "proved" and proof.k - 1 <= searched:
                    bad.append(f"{st.name}: UNREACHABLE (proved by k-induction, k={proof.k})")
                else:
                    why = unknown.get(key, f"not reached within {searched} ticks")
                    undecided.append(f"{st.name}: {why}; unreachability not proved ({proof.status})")
        verdict = "violated" if bad else ("unknown" if undecided else "proved")
        results.append(PropertyResult(
            prop="reachability", name=f"reachability {m.name}", verdict=verdict,
            method=f"BMC from the initial state, depth {searched}" + ("; k-induction for the states not reached" if bad or undecided else ""),
            arithmetic=arith.label, detail="\n".join(bad + undecided + lines), depth=searched,
            data={"reached": {m.states[s_].name: d - 1 for (mi, s_), (d, _) in found.items() if mi == m.index},
                  "unreachable": [b.split(":")[0] for b in bad]},
            seconds=search_s + time.monotonic() - t1,
        ))
        results[-1].witnesses = {m.states[s_].name: w for (mi, s_), (_, w) in found.items() if mi == m.index}
    return results


def _prove_unreachable(spec: ir.Spec, m: ir.Machine, st: int, kmax: int, budget: Budget, deadline: float) -> InductionResult:
    def never(fr: Frame) -> object:
        post = fr.post(("st", m.index))
        return post != z3.BitVecVal(st, post.size())

    return k_induction(spec, make_arith("float", spec.real), never, kmax, budget, deadline=deadline)
