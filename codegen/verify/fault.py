"""Fault safety and fault recovery.

Fault safety: from every state, once an input the torque depends on has been invalid (stale,
NaN, infinite or out of range) for `fault_bound_ms`, every torque output is zero, and stays
zero while the input stays invalid. "Depends on" is per configuration of the enum/bool
parameters that steer the logic (deps.py): with foot sensors a dead hip encoder is unused.
An observer counts each input's consecutive invalid ticks; the property over the observer is
proved by k-induction from a free state (so: from every state), or refuted by BMC.

Redundant sources (`safety.sources`): in a configuration where the torque uses every input of
at least two alternatives of a group (the counting ones), an input of those alternatives need
not stop the torque alone; zero torque is due once every counting alternative of the group
has an input invalid for the bound. A group with fewer than two counting alternatives is
ignored there: its inputs are ordinary inputs (deps.fault_rule).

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
from .deps import FaultRule, SourceUse, describe_configs, fault_rules, fault_states, torque_outputs
from .encode import Extra, Frame, System, enum_val
from .engine import Budget, InductionResult, Session, bmc, k_induction
from .report import PropertyResult
from .search import find_run, real_budget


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


def _rules(spec: ir.Spec) -> tuple[list[ir.Param], list[tuple[list[dict[str, int]], FaultRule]], list[str]]:
    """The distinct fault rules with the configurations each holds in, and notes."""
    got = fault_rules(spec)
    if got is None:
        # Too many configurations to tell what is used: every input is, and no group counts
        # (the stronger demand: each input alone must stop the torque).
        every = frozenset(i.name for i in spec.inputs)
        rule = FaultRule(every, tuple(SourceUse(g.name, (), tuple(tuple(i.name for i in a) for a in g.alternatives))
                                      for g in spec.sources))
        notes = ["too many steering parameter combinations: every input is treated as used"
                 + (", and no source group counts" if spec.sources else "")]
        return [], [([{}], rule)], notes
    params, per = got
    by_rule: dict[FaultRule, list[dict[str, int]]] = {}
    for env, rule in per:
        by_rule.setdefault(rule, []).append(env)
    return params, [(envs, rule) for rule, envs in by_rule.items()], []


def _alt(a: tuple[str, ...]) -> str:
    return " + ".join(a)


def _source_lines(params: list[ir.Param], rules: list[tuple[list[dict[str, int]], FaultRule]]) -> tuple[list[str], list[dict[str, Any]]]:
    """Per set of configurations, which source groups count: text and JSON."""
    lines = ["source groups, per configuration of the steering parameters:"]
    table: list[dict[str, Any]] = []
    for envs, rule in rules:
        parts = []
        for g in rule.groups:
            if g.counts:
                parts.append(f"{g.group} counted ({' | '.join(_alt(a) for a in g.counting)})")
            else:
                why = f"only {_alt(g.counting[0])} used" if g.counting else "no alternative used whole"
                parts.append(f"{g.group} ignored ({why})")
        lines.append(f"  {describe_configs(params, envs)}: {'; '.join(parts)}")
        table.append({
            "configs": [{p.name: (p.members[env[p.name]] if p.kind is ir.Ty.ENUM else bool(env[p.name])) for p in params}
                        for env in envs],
            "ordinary": sorted(rule.ordinary),
            "groups": {g.group: {"counted": g.counts, "counting": [list(a) for a in g.counting],
                                 "unused": [list(a) for a in g.unused]} for g in rule.groups},
        })
    return lines, table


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
    params, rules, rule_notes = _rules(spec)
    notes = ([] if is_torque else ["no output is in N*m: every output must reach zero"]) + rule_notes
    extras = {("mon", i.index): _monitor(i, limit) for i in spec.inputs}
    by_name = {i.name: i for i in spec.inputs}

    def in_configs(fr: Frame, envs: list[dict[str, int]]) -> Any:
        terms = []
        for env in envs:
            conj = []
            for p in params:
                pv = fr.sys.params.value(p)
                v = env[p.name]
                conj.append(pv == enum_val(p, v) if p.kind is ir.Ty.ENUM else pv == z3.BoolVal(bool(v)))
            terms.append(z3.And(conj))
        return z3.Or(terms) if terms else z3.BoolVal(False)

    def dead(fr: Frame, name: str) -> Any:
        c = fr.post(("mon", by_name[name].index))
        return z3.UGE(c, z3.BitVecVal(limit, c.size()))

    def exhausted(fr: Frame, g: SourceUse) -> Any:
        return z3.And([z3.Or([dead(fr, i) for i in a]) for a in g.counting])

    def demand(fr: Frame, rule: FaultRule) -> Any:
        """When this rule asks for zero torque."""
        ordinary = [dead(fr, i.name) for i in spec.inputs if i.name in rule.ordinary]
        return z3.Or(ordinary + [exhausted(fr, g) for g in rule.counting()])

    def prop(fr: Frame) -> Any:
        a = fr.sys.a
        zero = z3.And([a.eq(fr.out(o), a.const(0.0)) for o in torque])
        conds = [z3.Implies(z3.And(in_configs(fr, envs), demand(fr, rule)), zero)
                 for envs, rule in rules if rule.ordinary or rule.counting()]
        return z3.And(conds)

    kmax = limit + 1
    # BMC over the shortest window that can show a violation first, then induction.
    res = bmc(spec, make_arith("float", spec.real), prop, limit + 1, budget, extras=extras, deadline=deadline)
    ind = InductionResult("unknown", 0, "not tried")
    if res.status == "clean":
        ind = k_induction(spec, make_arith("float", spec.real), prop, kmax, budget, extras=extras, deadline=deadline)
        if ind.status != "proved":
            res = bmc(spec, make_arith("float", spec.real), prop, max(depth, limit + 2), budget, extras=extras, deadline=deadline)
    grouped = any(rule.counting() for _, rule in rules)
    what = (f"torque outputs {', '.join(o.name for o in torque)} are 0 once an input they use has been invalid for "
            f"{spec.fault_bound_ms:g} ms ({n} ticks after the first invalid tick)")
    if grouped:
        what += ("; an input of a counted source group only once every counted alternative of its group has "
                 "an input invalid that long")
    src_lines: list[str] = []
    src_table: list[dict[str, Any]] = []
    if spec.sources:
        src_lines, src_table = _source_lines(params, rules)
    detail = "\n".join([what, *notes, *src_lines])
    data: dict[str, Any] = {"bound_ticks": n}
    if spec.sources:
        data["sources"] = src_table
    if res.status == "violated":
        w = extract(res.system, res.model, res.depth)
        fr = res.system.frame(res.depth - 1)

        def true(t: Any) -> bool:
            return bool(z3.is_true(res.model.eval(t, model_completion=True)))

        rule = next(rule for envs, rule in rules if true(z3.And(in_configs(fr, envs), demand(fr, rule))))
        bad = [i.name for i in spec.inputs if i.name in rule.ordinary and true(dead(fr, i.name))]
        groups = [g for g in rule.counting() if true(exhausted(fr, g))]
        for g in groups:
            bad += [i for a in g.counting for i in a if i not in bad and true(dead(fr, i))]
        why = [f"invalid input(s): {', '.join(bad)}"]
        if groups:
            why.append("every counted alternative of " + ", ".join(g.group for g in groups) + " has an invalid input")
        data.update({"tick": res.depth - 1, "inputs": bad, "groups": [g.group for g in groups],
                     "outputs": [o.name for o in torque]})
        return PropertyResult(**base, verdict="violated", method=f"BMC, torque not zero at tick {res.depth - 1}",
                              detail="\n".join([detail, *why]), depth=res.depth, witness=w, data=data,
                              seconds=time.monotonic() - t0)
    if ind.status == "proved" and res.status == "clean":
        return PropertyResult(**base, verdict="proved", method=f"k-induction with an invalid-input observer, k={ind.k}",
                              detail=detail, k=ind.k, data=data, seconds=time.monotonic() - t0)
    if res.status == "clean":
        return PropertyResult(**base, verdict="bounded", method=f"BMC, holds for the first {res.depth} ticks",
                              detail=detail + f"\ninduction: {ind.status} up to k={ind.k} {ind.reason}", depth=res.depth,
                              data=data, seconds=time.monotonic() - t0)
    return PropertyResult(**base, verdict="unknown", method="undecided", detail=detail + f"\n{res.reason} {ind.reason}",
                          data=data, seconds=time.monotonic() - t0)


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

    def leaves(fr2: Frame) -> Any:
        p0, p1 = fr2.pre(("st", m.index)), fr2.post(("st", m.index))
        return z3.And(p0 == z3.BitVecVal(f, p0.size()), z3.Not(_in(p1, faults)))

    # Fast path: a way out over the reals, then a run from the initial state that takes it,
    # confirmed in the float arithmetic (search.find_run), settles it; else the float query.
    quick = System(spec, make_arith("real", spec.real), from_init=False, input_domain="valid", tag="frq_")
    qf = quick.frame(0)
    qpre, qpost = qf.pre(("st", m.index)), qf.post(("st", m.index))
    if Session(quick, real_budget(budget).query_ms).check(qpre == z3.BitVecVal(f, qpre.size()), z3.Not(_in(qpost, faults))) == z3.sat:
        run, ticks = find_run(spec, leaves, depth, budget, deadline)
        if run is not None:
            return PropertyResult(**base, verdict="proved", method=f"witness run of {ticks} ticks",
                                  detail=f"{m.states[f].name} can be left with valid inputs", witnesses={"exit": run},
                                  seconds=time.monotonic() - t0)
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
        exit_run, ticks = find_run(spec, leaves, depth, budget, deadline)
        if exit_run is not None:
            return PropertyResult(**base, verdict="proved", method=f"SMT one step; witness run of {ticks} ticks",
                                  detail=f"{m.states[f].name} can be left with valid inputs", witnesses={"exit": exit_run},
                                  seconds=time.monotonic() - t0)
        return PropertyResult(**base, verdict="bounded", method=f"SMT one step; no run from the initial state within {ticks} ticks",
                              detail=f"a way out exists from some {m.states[f].name} configuration, not reached from the initial state",
                              depth=ticks, seconds=time.monotonic() - t0)
    # No way out with valid inputs from any state of the machine in f: a trap. Show a run that
    # enters it and stays there under valid inputs, with every bool input low and then high.
    def enters(fr2: Frame) -> Any:
        p1 = fr2.post(("st", m.index))
        return p1 == z3.BitVecVal(f, p1.size())

    entry, _ = find_run(spec, enters, depth, budget, deadline)
    w = _append_valid(entry, 4) if entry is not None else None
    return PropertyResult(**base, verdict="violated", method="SMT, one step from every state with valid inputs",
                          detail=f"no transition leaves {m.states[f].name} (towards a state outside {fault_names}) while the inputs are valid: a trap",
                          witness=w, data={"machine": m.name, "state": m.states[f].name, "entered": entry.ticks - 1 if entry is not None else None},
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
