"""Determinism: in every state, transitions of equal priority have mutually exclusive guards.

Equal-priority transitions are tried in declaration order, so an overlap means the spec's
meaning depends on the order the lines happen to be written in. Each pair is checked in one
step from a free state (every input value including NaN, every age, every parameter in range,
every timer and slot value), in the spec's IEEE arithmetic; an overlap is then searched from the
initial state by BMC so that it comes with a replayable trace. Two overlapping transitions with
the same target are harmless (the successor does not depend on the order) and are only noted.
"""

from __future__ import annotations

import time
from typing import Any

import z3

from .. import ir
from .arith import make_arith
from .cex import extract
from .encode import Frame, System
from .engine import Budget, Session, find
from .report import PropertyResult


def pairs(m: ir.Machine) -> list[tuple[ir.Transition, ir.Transition]]:
    out = []
    for st in m.states:
        ts = m.outgoing(st.index)
        for i, a in enumerate(ts):
            for b in ts[i + 1:]:
                if a.priority == b.priority:
                    out.append((a, b))
    return out


def _label(m: ir.Machine, t: ir.Transition) -> str:
    return f"{m.states[t.src].name} -> {m.states[t.dst].name} [p{t.priority}] when {t.text!r} (line {t.loc.line})"


def _unblocked(m: ir.Machine, a: ir.Transition, en: dict[int, Any]) -> list[Any]:
    """Every transition tried before `a` is disabled: only then does the pair's order matter."""
    out = []
    for t in m.outgoing(a.src):
        if t is a:
            break
        out.append(z3.Not(en[id(t)]))
    return out


def check_machine(spec: ir.Spec, m: ir.Machine, depth: int, budget: Budget) -> PropertyResult:
    t0 = time.monotonic()
    arith = make_arith("float", spec.real)
    sys_ = System(spec, arith, from_init=False, tag="d_")
    fr = sys_.frame(0)
    ms = fr.machine(m)
    en = {id(t): e for t, e in ms.enabled}
    s = Session(sys_, budget.query_ms)
    overlaps: list[str] = []
    notes: list[str] = []
    unknown: list[str] = []
    first_bad: tuple[ir.Transition, ir.Transition] | None = None
    all_pairs = pairs(m)
    for a, b in all_pairs:
        pre = fr.pre(("st", m.index)) == z3.BitVecVal(a.src, fr.pre(("st", m.index)).size())
        r = s.check(pre, en[id(a)], en[id(b)], *_unblocked(m, a, en))
        if r == z3.unsat:
            continue
        if r == z3.unknown:
            unknown.append(f"{_label(m, a)} / {_label(m, b)}: solver {s.reason}")
            continue
        text = f"overlap: {_label(m, a)}\n  and {_label(m, b)}"
        if a.dst == b.dst:
            notes.append(text + " (same target: harmless)")
            continue
        overlaps.append(text)
        first_bad = first_bad or (a, b)
    base: dict[str, Any] = dict(prop="determinism", name=f"determinism {m.name}", arithmetic=arith.label)
    if first_bad is None:
        verdict = "unknown" if unknown else "proved"
        detail = "\n".join(unknown + notes) or f"{len(all_pairs)} equal-priority pairs, all exclusive"
        return PropertyResult(**base, verdict=verdict, method="SMT, one step from every state", detail=detail,
                              seconds=time.monotonic() - t0)
    a, b = first_bad

    def goal(f: Frame) -> Any:
        st = f.pre(("st", m.index))
        mst = f.machine(m)
        e = {id(t): x for t, x in mst.enabled}
        return z3.And(st == z3.BitVecVal(a.src, st.size()), e[id(a)], e[id(b)], *_unblocked(m, a, e))

    res = find(spec, make_arith("float", spec.real), goal, depth, budget)
    detail = "\n".join(overlaps + notes)
    if res.status != "violated":
        return PropertyResult(**base, verdict="unknown", method=f"SMT one step; BMC to depth {res.depth}",
                              detail=detail + f"\n  the overlap was not reached from the initial state within {res.depth} ticks",
                              depth=res.depth, seconds=time.monotonic() - t0)
    w = extract(res.system, res.model, res.depth)
    return PropertyResult(**base, verdict="violated", method=f"SMT one step; reached by BMC at tick {res.depth - 1}",
                          detail=detail, depth=res.depth, witness=w,
                          data={"machine": m.name, "state": m.states[a.src].name, "first": a.order, "second": b.order,
                                "targets": [m.states[a.dst].name, m.states[b.dst].name]},
                          seconds=time.monotonic() - t0)


def check_all(spec: ir.Spec, depth: int, budget: Budget) -> list[PropertyResult]:
    """One verdict per machine; a machine whose states each have at most one transition per
    priority is deterministic by construction (listed, so that every guard is accounted for)."""
    out = []
    for m in spec.machines:
        if pairs(m):
            out.append(check_machine(spec, m, depth, budget))
            continue
        n = len(m.transitions)
        out.append(PropertyResult(prop="determinism", name=f"determinism {m.name}", verdict="proved", method="static",
                                  arithmetic="none (control only)",
                                  detail=f"{n} transition{'s' if n != 1 else ''}, no two of equal priority leave one state"))
    return out
