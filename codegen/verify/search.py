"""Finding witness runs fast: search over the reals, confirm in the spec's float arithmetic.

A run that reaches a goal is positive evidence (a state entered, a way out of a fault). Over
the reals z3 finds one in a fraction of a second where float32 bit-blasts every sum of the
insole sensors; a run found that way counts only once the step relation in the spec's IEEE
arithmetic, evaluated on the run's concrete inputs and parameters, reaches the goal too. What
the reals do not settle is searched in float32, as before.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import z3

from .. import ir
from .arith import FloatArith, make_arith
from .cex import Witness, extract
from .encode import Frame, System
from .engine import Budget, find

REAL_DEPTH = 4  # ticks searched over the reals before float32 takes over (deep real queries get slow)
REAL_QUERY_MS = 10000

Goal = Callable[[Frame], Any]


def holds_in_float(spec: ir.Spec, w: Witness, goal: Goal) -> bool:
    """Whether the run `w` satisfies `goal` at its last tick in the spec's IEEE arithmetic."""
    fixed: dict[str, float] = {}
    for p in spec.params:
        v = w.params[p.name]
        fixed[p.name] = float(p.members.index(str(v))) if p.kind is ir.Ty.ENUM else float(v)  # bools as 0/1
    sys_ = System(spec, FloatArith(spec.real), from_init=True, fixed_params=fixed, tag="v_")
    term = goal(sys_.frame(w.ticks - 1))
    by_name = {i.name: i for i in spec.inputs}
    subs = []
    for k in range(w.ticks):
        for (kind, name, e), var in sys_.frame(k).inputs.items():
            i = by_name[name]
            if kind == "fresh":
                subs.append((var, z3.BoolVal(w.columns[f"{name}_age_ms"][k] <= i.fresh_ms)))
            elif i.kind is ir.Ty.BOOL:
                subs.append((var, z3.BoolVal(w.columns[name][k] != 0)))
            else:
                subs.append((var, sys_.a.const(w.columns[name if e is None else f"{name}_{e}"][k])))
    return bool(z3.is_true(z3.simplify(z3.substitute(term, *subs))))


def real_budget(budget: Budget) -> Budget:
    return Budget(min(budget.query_ms, REAL_QUERY_MS), budget.property_s)


def find_run(spec: ir.Spec, goal: Goal, depth: int, budget: Budget, deadline: float) -> tuple[Witness | None, int]:
    """A run from the initial state whose last tick satisfies `goal`, and the ticks searched
    (the run's length when found): over the reals first, then in float32."""
    waits = {d.param.name for d in spec.durations() if d.param is not None}
    defaults = {p.name: (p.lo if p.name in waits else p.default) for p in spec.params}
    # Every parameter fixed first, at its default, the durations at their shortest (short runs):
    # products of parameters and signals (gains, low-pass coefficients) are then linear, which
    # the real solver settles at once.
    for fixed in (defaults, None):
        res = find(spec, make_arith("real", spec.real), goal, min(depth, REAL_DEPTH), real_budget(budget), fixed=fixed,
                   deadline=deadline)
        if res.status == "violated":
            w = extract(res.system, res.model, res.depth)
            if holds_in_float(spec, w, goal):
                return w, res.depth
    res = find(spec, make_arith("float", spec.real), goal, depth, budget, deadline=deadline)
    if res.status == "violated":
        return extract(res.system, res.model, res.depth), res.depth
    return None, res.depth
