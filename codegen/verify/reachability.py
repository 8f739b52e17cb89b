"""Reachability: every state of every machine is entered on some run from the initial state,
and every state a transition leads to is entered by one: for the initial state, a run that
leaves it and comes back (a fallback source and its return, a gait that disables again).

Bounded search: BMC from the initial state, tick by tick up to `depth`, with every input value
(NaN, stale and out-of-range included: the fault state is entered that way) and every
parameter value in range. Runs are first searched over the reals, where the solver is fast,
and a run counts only once the spec's float arithmetic, evaluated on its concrete inputs and
parameters, reaches the goal too; the goals left are searched in float32. A state found gets its shortest witness run. A state not found is
then put to k-induction as the invariant "never in this state": proved, it is unreachable at
any depth; otherwise it is reported as not reached within the depth searched.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import z3

from .. import ir
from .arith import Arith, make_arith
from .cex import Witness, extract
from .encode import Frame, System
from .engine import Budget, InductionResult, Session, k_induction
from .report import PropertyResult
from .search import REAL_DEPTH, holds_in_float, real_budget


def _entered_by_transition(m: ir.Machine) -> set[int]:
    """States that some transition from another state enters."""
    return {t.dst for t in m.transitions if t.dst != t.src}


def check_all(spec: ir.Spec, depth: int, kmax: int, budget: Budget, deadline: float) -> list[PropertyResult]:
    t0 = time.monotonic()
    arith = make_arith("float", spec.real)
    # (machine, state, kind): 'reach' a state other than the initial one (its first entry is by
    # a transition), 'return' to the initial state by a transition (it is left first).
    todo = [(m, st.index, "reach") for m in spec.machines for st in m.states if st.index != m.initial]
    todo += [(m, m.initial, "return") for m in spec.machines if m.initial in _entered_by_transition(m)]
    found: dict[tuple[int, int, str], tuple[int, Witness]] = {}
    unknown: dict[tuple[int, int, str], str] = {}
    # Runs are searched over the reals first (seconds where float32 takes minutes: the insole
    # sums are bit-blasted), each one then checked in the spec's float arithmetic on its
    # concrete values; what that does not settle is searched in float32.
    # The real pass is a fast path for short runs: nonlinear real queries get slow when deep.
    searched = _search(spec, make_arith("real", spec.real), todo, min(depth, REAL_DEPTH), real_budget(budget), deadline,
                       found, {})
    rest = [g for g in todo if (g[0].index, g[1], g[2]) not in found]
    if rest:
        searched = max(searched, _search(spec, arith, rest, depth, budget, deadline, found, unknown))
    results: list[PropertyResult] = []
    search_s = (time.monotonic() - t0) / max(len(spec.machines), 1)  # one search serves all machines
    for m in spec.machines:
        t1 = time.monotonic()
        lines: list[str] = []
        bad: list[str] = []
        undecided: list[str] = []
        entered = _entered_by_transition(m)
        for st in m.states:
            kind = "return" if st.index == m.initial else "reach"
            key = (m.index, st.index, kind)
            if st.index == m.initial and st.index not in entered:
                lines.append(f"{st.name}: initial; no transition enters it")
            elif key in found:
                d = found[key][0]
                lines.append(f"{st.name}: initial; left and entered again at tick {d - 1}" if kind == "return"
                             else f"{st.name}: entered at tick {d - 1}")
            else:
                proof = _prove_unreachable(spec, m, st.index, kind, kmax, budget, deadline)
                what = "RETURN UNREACHABLE" if kind == "return" else "UNREACHABLE"
                if proof.status == "proved" and proof.k - 1 <= searched:
                    bad.append(f"{st.name}: {what} (proved by k-induction, k={proof.k})")
                else:
                    why = unknown.get(key, f"not {'re-entered' if kind == 'return' else 'reached'} within {searched} ticks")
                    undecided.append(f"{st.name}: {why}; {'no return' if kind == 'return' else 'unreachability'} not proved ({proof.status})")
        verdict = "violated" if bad else ("unknown" if undecided else "proved")
        mine = {(s_, kind): v for (mi, s_, kind), v in found.items() if mi == m.index}
        results.append(PropertyResult(
            prop="reachability", name=f"reachability {m.name}", verdict=verdict,
            method=f"BMC from the initial state, depth {searched}, runs found over the reals and confirmed in {arith.label}"
                   + ("; k-induction for the states not reached" if bad or undecided else ""),
            arithmetic=arith.label, detail="\n".join(bad + undecided + lines), depth=searched,
            data={"reached": {m.states[s_].name: d - 1 for (s_, kind), (d, _) in mine.items() if kind == "reach"},
                  "reentered": {m.states[s_].name: d - 1 for (s_, kind), (d, _) in mine.items() if kind == "return"},
                  "unreachable": [b.split(":")[0] for b in bad]},
            seconds=search_s + time.monotonic() - t1,
        ))
        results[-1].witnesses = {witness_key(m.states[s_].name, kind): w for (s_, kind), (_, w) in mine.items()}
    return results


Goal = tuple[ir.Machine, int, str]




def _search(spec: ir.Spec, arith: Arith, goals: list[Goal], depth: int, budget: Budget, deadline: float,
            found: dict[tuple[int, int, str], tuple[int, Witness]], unknown: dict[tuple[int, int, str], str]) -> int:
    """BMC for each goal's first tick; records what it finds, returns the ticks searched. Over
    the reals a run counts only once the float arithmetic confirms it."""
    sys_ = System(spec, arith, from_init=True, tag="r_")
    s = Session(sys_, budget.query_ms)
    todo = list(goals)
    check = None if arith.rounding else _reaches_in_float
    searched = 0
    for k in range(depth):
        if not todo or time.monotonic() > deadline:
            break
        fr = sys_.frame(k)
        searched = k + 1
        # One query for any goal still open: a run often reaches several at once, and one
        # unsat answer closes the tick for all of them (each query costs seconds of float32).
        # A goal the disjunction leaves undecided is then asked alone.
        open_ = list(todo)
        while open_ and time.monotonic() <= deadline:
            terms = {g: _goal(fr, g[0], g[1], g[2]) for g in open_}
            r = s.check(z3.Or(list(terms.values())))
            if r == z3.unsat:
                break
            if r == z3.unknown:
                if len(open_) == 1:
                    m, idx, kind = open_[0]
                    unknown[(m.index, idx, kind)] = f"solver: {s.reason} at tick {k}"
                    break
                for g in open_:  # undecided together: ask each alone
                    rg = s.check(terms[g])
                    if rg == z3.sat:
                        _record(found, todo, sys_, s, g, k, terms, check)
                    elif rg == z3.unknown:
                        unknown[(g[0].index, g[1], g[2])] = f"solver: {s.reason} at tick {k}"
                break
            _record(found, todo, sys_, s, None, k, terms, check)
            left = [g for g in open_ if g in todo]
            if len(left) == len(open_):
                break  # the model reached nothing the float arithmetic confirms: over to float32
            open_ = left
    return searched


def _record(found: dict[tuple[int, int, str], tuple[int, Witness]], todo: list[Goal], sys_: System, s: Session,
            only: Goal | None, k: int, goals: dict[Goal, object],
            check: Callable[[ir.Spec, Witness, Goal], bool] | None) -> None:
    """Every open goal the model satisfies (or just `only`) is found at tick k, with its run
    (when `check` confirms it)."""
    w = extract(sys_, s.model, k + 1)
    for g, term in goals.items():
        if g in todo and (g == only or (only is None and z3.is_true(s.model.eval(term, model_completion=True)))):
            if check is not None and not check(sys_.spec, w, g):
                continue
            found[(g[0].index, g[1], g[2])] = (k + 1, w)
            todo.remove(g)


def _reaches_in_float(spec: ir.Spec, w: Witness, g: Goal) -> bool:
    return holds_in_float(spec, w, lambda fr: _goal(fr, *g))


def witness_key(state: str, kind: str) -> str:
    """The name of a witness run: the state, or 'STATE (re-entered)' for a return."""
    return f"{state} (re-entered)" if kind == "return" else state


def _goal(fr: Frame, m: ir.Machine, idx: int, kind: str) -> object:
    """After this tick the machine is in `idx`; for a return, it was elsewhere before."""
    post = fr.post(("st", m.index))
    here = post == z3.BitVecVal(idx, post.size())
    if kind == "reach":
        return here
    pre = fr.pre(("st", m.index))
    return z3.And(pre != z3.BitVecVal(idx, pre.size()), here)


def _prove_unreachable(spec: ir.Spec, m: ir.Machine, st: int, kind: str, kmax: int, budget: Budget,
                       deadline: float) -> InductionResult:
    def never(fr: Frame) -> object:
        return z3.Not(_goal(fr, m, st, kind))

    return k_induction(spec, make_arith("float", spec.real), never, kmax, budget, deadline=deadline)
