"""Fault safety and fault recovery.

Fault safety: from every state, once an input the torque depends on has been invalid (stale,
NaN, infinite or out of range) for `fault_bound_ms`, every torque output is zero, and stays
zero while the input stays invalid. "Depends on" is per configuration of the enum/bool
parameters that steer the logic (deps.py): with foot sensors a dead hip encoder is unused.
An observer counts each input's consecutive invalid ticks; the property over the observer is
proved by k-induction from a free state (so: from every state), or refuted by BMC.

Fault recovery: a fault state (one entered when a validity check fails) has a way out once the
inputs are valid again: DESIGN section 7 asks for an explicit re-enable, not a power cycle.
"""

from __future__ import annotations

import math
import time
from typing import Any

import z3

from .. import ir
from .arith import make_arith
from .cex import Witness, extract, nominal
from .deps import fault_states, relevance, torque_outputs
from .encode import Extra, Frame, System, enum_val
from .engine import Budget, InductionResult, Session, bmc, find, k_induction
from .report import PropertyResult


def bound_ticks(spec: ir.Spec) -> int:
    """Ticks whose time stays within the bound after the first invalid tick (floor)."""
    assert spec.fault_bound_ms is not None
    return math.floor(spec.fault_bound_ms * spec.rate_hz / 1000.0 + 1e-9)


def _monitor(i: ir.Input, limit: int) -> Extra:
    w = 16 if limit < 65535 else 32
    cap = z3.BitVecVal(limit, w)

    def make_var(name: str) -> tuple[Any, list[Any]]:
        v = z3.BitVec(name, w)
        return v, [z3.ULE(v, cap)]

    def step(fr: Frame) -> Any:
        c = fr.pre(("mon", i.index))
        return z3.If(z3.Not(fr.ok(i)), z3.If(z3.ULT(c, cap), c + 1, c), z3.BitVecVal(0, w))

    return Extra(z3.BitVecVal(0, w), make_var, step)


def check_safety(spec: ir.Spec, depth: int, budget: Budget, deadline: float) -> PropertyResult:
    t0 = time.monotonic()
    label = make_arith("float", spec.real).label
    base: dict[str, Any] = dict(prop="fault_safety", name="fault safety", arithmetic=label)
    if spec.fault_bound_ms is None:
        # `safety` is optional: without a bound there is nothing to prove (as for max_rate).
        return PropertyResult(**base, verdict="n/a", method="not checked",
                              detail="the spec declares no safety.fault_bound_ms", seconds=time.monotonic() - t0)
    n = bound_ticks(spec)
    limit = n + 1
    torque, is_torque = torque_outputs(spec)
    rel = relevance(spec)
    notes = [] if is_torque else ["no output is in N*m: every output must reach zero"]
    if rel is None:
        notes.append("too many steering parameter combinations: every input is treated as used")
    extras = {("mon", i.index): _monitor(i, limit) for i in spec.inputs}

    def relevant(fr: Frame, i: ir.Input) -> Any:
        if rel is None:
            return z3.BoolVal(True)
        ps, per = rel
        by_name = {p.name: p for p in ps}
        terms = []
        for env in per[i.name]:
            conj = []
            for name, v in env.items():
                p = by_name[name]
                pv = fr.sys.params.value(p)
                conj.append(pv == enum_val(p, v) if p.kind is ir.Ty.ENUM else pv == z3.BoolVal(bool(v)))
            terms.append(z3.And(conj))
        return z3.Or(terms) if terms else z3.BoolVal(False)

    def prop(fr: Frame) -> Any:
        a = fr.sys.a
        zero = z3.And([a.eq(fr.out(o), a.const(0.0)) for o in torque])
        conds = []
        for i in spec.inputs:
            c = fr.post(("mon", i.index))
            conds.append(z3.Implies(z3.And(relevant(fr, i), z3.UGE(c, z3.BitVecVal(limit, c.size()))), zero))
        return z3.And(conds)

    kmax = limit + 1
    # BMC over the shortest window that can show a violation first, then induction.
    res = bmc(spec, make_arith("float", spec.real), prop, limit + 1, budget, extras=extras, deadline=deadline)
    ind = InductionResult("unknown", 0, "not tried")
    if res.status == "clean":
        ind = k_induction(spec, make_arith("float", spec.real), prop, kmax, budget, extras=extras, deadline=deadline)
        if ind.status != "proved":
            res = bmc(spec, make_arith("float", spec.real), prop, max(depth, limit + 2), budget, extras=extras, deadline=deadline)
    what = f"torque outputs {', '.join(o.name for o in torque)} are 0 once an input they use has been invalid for {spec.fault_bound_ms:g} ms ({n} ticks after the first invalid tick)"
    detail = "\n".join([what, *notes])
    if res.status == "violated":
        w = extract(res.system, res.model, res.depth)
        fr = res.system.frame(res.depth - 1)
        bad = [i.name for i in spec.inputs
               if z3.is_true(res.model.eval(z3.And(relevant(fr, i), z3.UGE(fr.post(("mon", i.index)), z3.BitVecVal(limit, fr.post(("mon", i.index)).size()))), model_completion=True))]
        return PropertyResult(**base, verdict="violated", method=f"BMC, torque not zero at tick {res.depth - 1}",
                              detail=detail + f"\ninvalid input(s): {', '.join(bad)}", depth=res.depth, witness=w,
                              data={"tick": res.depth - 1, "inputs": bad, "outputs": [o.name for o in torque], "bound_ticks": n},
                              seconds=time.monotonic() - t0)
    if ind.status == "proved" and res.status == "clean":
        return PropertyResult(**base, verdict="proved", method=f"k-induction with an invalid-input observer, k={ind.k}",
                              detail=detail, k=ind.k, data={"bound_ticks": n}, seconds=time.monotonic() - t0)
    if res.status == "clean":
        return PropertyResult(**base, verdict="bounded", method=f"BMC, holds for the first {res.depth} ticks",
                              detail=detail + f"\ninduction: {ind.status} up to k={ind.k} {ind.reason}", depth=res.depth,
                              seconds=time.monotonic() - t0)
    return PropertyResult(**base, verdict="unknown", method="undecided", detail=detail + f"\n{res.reason} {ind.reason}",
                          seconds=time.monotonic() - t0)


def check_recovery(spec: ir.Spec, depth: int, budget: Budget, deadline: float) -> list[PropertyResult]:
    out: list[PropertyResult] = []
    fs = fault_states(spec)
    label = make_arith("float", spec.real).label
    if not fs:
        return [PropertyResult(prop="fault_recovery", name="fault recovery", verdict="n/a", method="static",
                               arithmetic="none", detail="no state is entered on a failed validity check")]
    for mi, states in fs.items():
        m = spec.machines[mi]
        for f in sorted(states):
            out.append(_recover_one(spec, m, f, states, depth, budget, deadline, label))
    return out


def _in(st: Any, states: set[int]) -> Any:
    return z3.Or([st == z3.BitVecVal(s, st.size()) for s in states])


def _recover_one(spec: ir.Spec, m: ir.Machine, f: int, faults: set[int], depth: int, budget: Budget,
                 deadline: float, label: str) -> PropertyResult:
    t0 = time.monotonic()
    name = f"fault recovery {m.name}.{m.states[f].name}"
    base: dict[str, Any] = dict(prop="fault_recovery", name=name, arithmetic=label)
    arith = make_arith("float", spec.real)
    free = System(spec, arith, from_init=False, input_domain="valid", tag="fr_")
    fr = free.frame(0)
    pre, post = fr.pre(("st", m.index)), fr.post(("st", m.index))
    s = Session(free, budget.query_ms)
    r = s.check(pre == z3.BitVecVal(f, pre.size()), z3.Not(_in(post, faults)))
    if r == z3.unknown:
        return PropertyResult(**base, verdict="unknown", method="SMT one step", detail=f"solver: {s.reason}",
                              seconds=time.monotonic() - t0)
    fault_names = ", ".join(m.states[x].name for x in sorted(faults))
    if r == z3.sat:
        def leaves(fr2: Frame) -> Any:
            p0, p1 = fr2.pre(("st", m.index)), fr2.post(("st", m.index))
            return z3.And(p0 == z3.BitVecVal(f, p0.size()), z3.Not(_in(p1, faults)))

        res = find(spec, make_arith("float", spec.real), leaves, depth, budget, deadline=deadline)
        if res.status == "violated":
            exit_run = extract(res.system, res.model, res.depth)
            return PropertyResult(**base, verdict="proved", method=f"SMT one step; witness run of {res.depth} ticks",
                                  detail=f"{m.states[f].name} can be left with valid inputs", witnesses={"exit": exit_run},
                                  seconds=time.monotonic() - t0)
        return PropertyResult(**base, verdict="bounded", method=f"SMT one step; no run from the initial state within {res.depth} ticks",
                              detail=f"a way out exists from some {m.states[f].name} configuration, not reached from the initial state",
                              depth=res.depth, seconds=time.monotonic() - t0)
    # No way out with valid inputs from any state of the machine in f: a trap. Show a run that
    # enters it and stays there under valid inputs, with every bool input low and then high.
    def enters(fr2: Frame) -> Any:
        p1 = fr2.post(("st", m.index))
        return p1 == z3.BitVecVal(f, p1.size())

    res = find(spec, make_arith("float", spec.real), enters, depth, budget, deadline=deadline)
    w: Witness | None = None
    if res.status == "violated":
        w = _append_valid(extract(res.system, res.model, res.depth), 4)
    return PropertyResult(**base, verdict="violated", method="SMT, one step from every state with valid inputs",
                          detail=f"no transition leaves {m.states[f].name} (towards a state outside {fault_names}) while the inputs are valid: a trap",
                          witness=w, data={"machine": m.name, "state": m.states[f].name, "entered": res.depth - 1 if w else None},
                          seconds=time.monotonic() - t0)


def _append_valid(w: Witness, h: int) -> Witness:
    spec = w.spec
    cols = {k: list(v) for k, v in w.columns.items()}
    start = w.ticks
    for j in range(2 * h):
        cols["time_s"].append((start + j) / spec.rate_hz)
        for i in spec.inputs:
            if i.kind is ir.Ty.BOOL:
                cols[i.name].append(0.0 if j < h else 1.0)
            elif i.size is None:
                cols[i.name].append(nominal(i))
            else:
                for e in range(i.size):
                    cols[f"{i.name}_{e}"].append(nominal(i))
            cols[f"{i.name}_age_ms"].append(0)
    return Witness(spec, cols, w.params, [*w.notes, f"ticks {start}..{start + 2 * h - 1}: valid inputs, bools low then high"])
