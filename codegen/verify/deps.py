"""Static facts the verifier needs about a spec, read off the IR without a solver.

- which inputs the torque outputs depend on, for each choice of the enum and bool parameters
  that steer the logic (a stale hip sensor must stop the exoskeleton in the actuators-velocity
  framework, but is simply unused with foot sensors);
- which machine states are fault states: targets of a transition whose guard can be made true
  by a failed validity check.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

from .. import ir
from ..ir import Ty

TORQUE_UNITS = ((("Nm", 1),), (("N", 1), ("m", 1)))
MAX_CONFIGS = 512


def torque_outputs(spec: ir.Spec) -> tuple[list[ir.Output], bool]:
    """Outputs in N*m; all outputs when none is (the flag says which)."""
    outs = [o for o in spec.outputs if o.unit in TORQUE_UNITS]
    return (outs, True) if outs else (list(spec.outputs), False)


def steering_params(spec: ir.Spec) -> list[ir.Param]:
    """Enum and bool parameters that appear in expressions (they can switch logic on and off)."""
    seen: dict[str, ir.Param] = {}
    for e in ir.walk_all(spec):
        if isinstance(e, ir.EnumIs) or (isinstance(e, ir.ParamRef) and e.param.kind is Ty.BOOL):
            seen.setdefault(e.param.name, e.param)
    return [p for p in spec.params if p.name in seen]


def configs(spec: ir.Spec) -> list[dict[str, int]] | None:
    """Every combination of the steering parameters, or None when there are too many."""
    ps = steering_params(spec)
    sizes = [len(p.members) if p.kind is Ty.ENUM else 2 for p in ps]
    total = 1
    for n in sizes:
        total *= n
    if total > MAX_CONFIGS:
        return None
    return [dict(zip([p.name for p in ps], combo, strict=False)) for combo in itertools.product(*[range(n) for n in sizes])]


@dataclass
class _Deps:
    const: bool | None  # the value, when the expression is a constant under the configuration
    inputs: frozenset[str]


class DepAnalysis:
    """Inputs an expression depends on (through signals, machine states and time) when the
    steering parameters take the values in `env`; branches fixed by them are dropped."""

    def __init__(self, spec: ir.Spec, env: dict[str, int]) -> None:
        self.spec = spec
        self.env = env
        self.memo: dict[int, _Deps] = {}
        self.machine_memo: dict[int, frozenset[str]] = {}
        self.visiting: set[int] = set()

    def machine(self, m: ir.Machine) -> frozenset[str]:
        got = self.machine_memo.get(m.index)
        if got is not None:
            return got
        if m.index in self.visiting:
            return frozenset()  # a guard reading its own machine's state adds nothing new
        self.visiting.add(m.index)
        out: set[str] = set()
        for t in m.transitions:
            d = self.of(t.guard)
            if d.const is not False:
                out |= d.inputs
        self.visiting.discard(m.index)
        res = frozenset(out)
        self.machine_memo[m.index] = res
        return res

    def of(self, e: ir.Expr) -> _Deps:
        got = self.memo.get(id(e))
        if got is None:
            got = self._of(e)
            self.memo[id(e)] = got
        return got

    def _of(self, e: ir.Expr) -> _Deps:
        none: frozenset[str] = frozenset()
        if isinstance(e, ir.Const):
            return _Deps(bool(e.value) if e.ty is Ty.BOOL else None, none)
        if isinstance(e, ir.EnumIs):
            v = self.env.get(e.param.name)
            return _Deps(None if v is None else v == e.member, none)
        if isinstance(e, ir.ParamRef):
            v = self.env.get(e.param.name)
            return _Deps(None if v is None or e.ty is not Ty.BOOL else bool(v), none)
        if isinstance(e, (ir.InputElem, ir.Valid)):
            return _Deps(None, frozenset([e.input.name]))
        if isinstance(e, ir.SignalRef):
            return self.of(e.signal.expr)
        if isinstance(e, ir.InState):
            return _Deps(None, self.machine(e.machine))
        if isinstance(e, ir.StateOut):
            out = set(self.machine(e.machine))
            for st in e.machine.states:
                out |= self.of(st.outs[e.key]).inputs
            return _Deps(None, frozenset(out))
        if isinstance(e, (ir.OutputRef, ir.Settled)):
            return _Deps(None, self.of(e.output.expr).inputs)
        if isinstance(e, ir.Unary):
            d = self.of(e.arg)
            return _Deps(None if d.const is None or e.op != "not" else not d.const, d.inputs)
        if isinstance(e, ir.Binary) and e.op in ("and", "or"):
            a, b = self.of(e.left), self.of(e.right)
            absorb = e.op == "or"  # true absorbs an 'or', false an 'and'
            if a.const is absorb or b.const is absorb:
                return _Deps(absorb, none)
            if a.const is not None and b.const is not None:
                return _Deps(a.const, none)  # neither absorbs, so both are the identity
            if a.const is not None:
                return b
            if b.const is not None:
                return a
            return _Deps(None, a.inputs | b.inputs)
        if isinstance(e, ir.Cond):
            c = self.of(e.cond)
            if c.const is not None:
                return self.of(e.then if c.const else e.other)
            t, o = self.of(e.then), self.of(e.other)
            return _Deps(None, c.inputs | t.inputs | o.inputs)
        out = set()
        for ch in ir.children(e):
            out |= self.of(ch).inputs
        return _Deps(None, frozenset(out))


def torque_inputs(spec: ir.Spec, env: dict[str, int]) -> frozenset[str]:
    da = DepAnalysis(spec, env)
    outs, _ = torque_outputs(spec)
    res: set[str] = set()
    for o in outs:
        res |= da.of(o.expr).inputs
        if o.ramp is not None:
            res |= da.of(o.expr).inputs
    return frozenset(res)


def relevance(spec: ir.Spec) -> tuple[list[ir.Param], dict[str, list[dict[str, int]]]] | None:
    """For each input, the steering configurations under which the torque depends on it."""
    cfgs = configs(spec)
    if cfgs is None:
        return None
    out: dict[str, list[dict[str, int]]] = {i.name: [] for i in spec.inputs}
    for env in cfgs:
        for name in torque_inputs(spec, env):
            out[name].append(env)
    return steering_params(spec), out


# ------------------------------------------------------------------ fault states


def _negative_valid(e: ir.Expr, positive: bool) -> bool:
    """True when a validity check occurs in `e` under an odd number of negations."""
    if isinstance(e, ir.Valid):
        return not positive
    if isinstance(e, ir.SignalRef):
        return _negative_valid(e.signal.expr, positive)
    if isinstance(e, ir.Unary) and e.op == "not":
        return _negative_valid(e.arg, not positive)
    if isinstance(e, ir.Binary) and e.op in ("and", "or"):
        return _negative_valid(e.left, positive) or _negative_valid(e.right, positive)
    if isinstance(e, ir.Cond):
        return (_negative_valid(e.cond, True) or _negative_valid(e.cond, False)
                or _negative_valid(e.then, positive) or _negative_valid(e.other, positive))
    if isinstance(e, ir.Binary) and e.left.ty is Ty.BOOL:  # == and != between conditions
        return any(_negative_valid(c, p) for c in (e.left, e.right) for p in (True, False))
    return False


def fault_states(spec: ir.Spec) -> dict[int, set[int]]:
    """Per machine index, the states entered when a validity check fails."""
    out: dict[int, set[int]] = {}
    for m in spec.machines:
        for t in m.transitions:
            if t.dst != t.src and _negative_valid(t.guard, True):
                out.setdefault(m.index, set()).add(t.dst)
    return out
