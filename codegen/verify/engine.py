"""Bounded model checking and k-induction over `encode.System` unrollings.

A property is a function from a frame to a z3 boolean that must hold after that tick. BMC
looks for the first tick, from the initial state, at which it fails. The induction step
starts from a free state (every reachable state is one of them) and asks whether k-1 ticks
that satisfy the property can be followed by one that does not; if not, and BMC found no
failure in the first k-1 ticks, the property holds at every tick.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import z3

from .. import ir
from .arith import Arith
from .encode import Extra, Frame, System

Prop = Callable[[Frame], Any]


@dataclass
class Budget:
    """Solver time limits, in ms per query and s per property."""

    query_ms: int = 20000
    property_s: float = 40.0


class Session:
    """Facts about one unrolling, checked by a fresh one-shot solver per query.

    z3 bit-blasts floating point eagerly (fast) only in its non-incremental mode; with push/pop
    or assumptions it falls back to a much slower theory solver. So each query re-asserts the
    facts. `check` runs the lazy arithmetic's refinement loop: sat means a true model."""

    def __init__(self, sys_: System, timeout_ms: int) -> None:
        self.sys = sys_
        self.timeout_ms = timeout_ms
        self.facts: list[Any] = []
        self.model: Any = None
        self.reason = ""

    def add(self, *facts: Any) -> None:
        self.facts += facts

    def check(self, *goal: Any) -> Any:
        while True:
            self.facts += self.sys.pending()
            s = z3.SolverFor("QF_FPBV") if self.sys.a.rounding else z3.Solver()
            s.set("timeout", self.timeout_ms)
            s.add(*self.facts)
            s.add(*goal)
            r = s.check()
            if r == z3.unknown:
                self.reason = s.reason_unknown()
            if r != z3.sat:
                return r
            fixes = self.sys.a.refine(s.model())
            if not fixes:
                self.model = s.model()
                return r
            self.facts += fixes


@dataclass
class BmcResult:
    status: str  # 'violated', 'clean', 'unknown'
    depth: int  # ticks checked without a failure (or the failing tick + 1)
    system: System
    model: Any = None
    reason: str = ""


def make_system(spec: ir.Spec, arith: Arith, from_init: bool, domain: str, fixed: dict[str, float] | None,
                extras: dict[tuple[Any, ...], Extra] | None, tag: str) -> System:
    sys_ = System(spec, arith, from_init=from_init, input_domain=domain, fixed_params=fixed, tag=tag)
    if extras:
        sys_.extras.update(extras)
    return sys_


def bmc(spec: ir.Spec, arith: Arith, prop: Prop, depth: int, budget: Budget, *, domain: str = "any",
        fixed: dict[str, float] | None = None, extras: dict[tuple[Any, ...], Extra] | None = None,
        deadline: float | None = None) -> BmcResult:
    """First tick < depth (from the initial state) at which `prop` fails, if any."""
    sys_ = make_system(spec, arith, True, domain, fixed, extras, "b_")
    s = Session(sys_, budget.query_ms)
    for k in range(depth):
        if deadline is not None and time.monotonic() > deadline:
            return BmcResult("unknown", k, sys_, reason=f"time budget spent after {k} ticks")
        fr = sys_.frame(k)
        p = prop(fr)
        r = s.check(z3.Not(p))
        if r == z3.sat:
            return BmcResult("violated", k + 1, sys_, s.model)
        if r == z3.unknown:
            return BmcResult("unknown", k, sys_, reason=f"solver: {s.reason} at tick {k}")
        s.add(p)  # later ticks: the first failure only
    return BmcResult("clean", depth, sys_)


@dataclass
class InductionResult:
    status: str  # 'proved', 'not_inductive', 'unknown'
    k: int
    reason: str = ""


def k_induction(spec: ir.Spec, arith: Arith, prop: Prop, kmax: int, budget: Budget, *, domain: str = "any",
                fixed: dict[str, float] | None = None, extras: dict[tuple[Any, ...], Extra] | None = None,
                lemmas: Prop | None = None, deadline: float | None = None) -> InductionResult:
    """Smallest k <= kmax for which the step case holds: from any state, k-1 ticks satisfying
    `prop` are followed by a tick satisfying it. The caller checks the base case by BMC."""
    sys_ = make_system(spec, arith, False, domain, fixed, extras, "i_")
    s = Session(sys_, budget.query_ms)
    for k in range(1, kmax + 1):
        if deadline is not None and time.monotonic() > deadline:
            return InductionResult("unknown", k - 1, "time budget spent")
        fr = sys_.frame(k - 1)
        p = prop(fr)
        extra = [lemmas(fr)] if lemmas is not None else []
        r = s.check(z3.Not(p), *extra)
        if r == z3.unsat:
            return InductionResult("proved", k)
        if r == z3.unknown:
            return InductionResult("unknown", k, f"solver: {s.reason}")
        s.add(p, *extra)
    return InductionResult("not_inductive", kmax)


def find(spec: ir.Spec, arith: Arith, goal: Prop, depth: int, budget: Budget, *, domain: str = "any",
         fixed: dict[str, float] | None = None, extras: dict[tuple[Any, ...], Extra] | None = None,
         deadline: float | None = None) -> BmcResult:
    """A run from the initial state reaching a tick where `goal` holds (BMC on `not goal`)."""
    return bmc(spec, arith, lambda fr: z3.Not(goal(fr)), depth, budget, domain=domain, fixed=fixed,
               extras=extras, deadline=deadline)
