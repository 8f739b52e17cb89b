"""Static facts the verifier needs about a spec, read off the IR without a solver.

- which inputs the torque outputs depend on, for each choice of the enum and bool parameters
  that steer the logic (a stale hip sensor must stop the exoskeleton in the actuators-velocity
  framework, but is simply unused with foot sensors); a machine state that no transition with
  a guard not false under the choice can enter is never occupied, so reading it is false;
- for each group of redundant sources (`safety.sources`), which alternatives count under each
  choice (the torque uses all their inputs), and so what fault safety demands there;
- which machine states are fault states: targets of a transition whose guard can be made true
  by a failed validity check alone.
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
        self.reach_memo: dict[int, frozenset[int]] = {}

    def reachable(self, m: ir.Machine) -> frozenset[int]:
        """States of `m` reachable over transitions whose guard is not false under `env` (with
        `framework: foot_sensors` a fallback state that only `auto` enters is never occupied)."""
        got = self.reach_memo.get(m.index)
        if got is not None:
            return got
        self.reach_memo[m.index] = frozenset(range(len(m.states)))  # while computing: any state
        seen = {m.initial}
        todo = [m.initial]
        while todo:
            s = todo.pop()
            for t in m.outgoing(s):
                if t.dst not in seen and self.of(t.guard).const is not False:
                    seen.add(t.dst)
                    todo.append(t.dst)
        res = frozenset(seen)
        self.reach_memo[m.index] = res
        return res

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
            reach = self.reachable(e.machine)
            if e.state not in reach:
                return _Deps(False, none)
            if len(reach) == 1:
                return _Deps(True, none)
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
        if isinstance(e, ir.Binary) and e.op in ("==", "!=") and e.left.ty is Ty.BOOL:
            a, b = self.of(e.left), self.of(e.right)
            if a.const is not None and b.const is not None:
                return _Deps((a.const == b.const) == (e.op == "=="), none)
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


# ------------------------------------------------------------------ redundant sources

Alternative = tuple[str, ...]  # the names of an alternative's inputs


@dataclass(frozen=True)
class SourceUse:
    """One source group (`safety.sources`) in one configuration: the alternatives the torque
    uses whole (counting) and the others. With fewer than two counting it is ignored."""

    group: str
    counting: tuple[Alternative, ...]
    unused: tuple[Alternative, ...]

    @property
    def counts(self) -> bool:
        return len(self.counting) >= 2


@dataclass(frozen=True)
class FaultRule:
    """What fault safety demands in one configuration: zero torque once an `ordinary` input
    has been invalid for the bound, or once, in some counting group, every counting
    alternative has an input invalid for the bound."""

    ordinary: frozenset[str]
    groups: tuple[SourceUse, ...]  # every declared group, counted or not

    def counting(self) -> tuple[SourceUse, ...]:
        return tuple(g for g in self.groups if g.counts)


def fault_rule(spec: ir.Spec, used: frozenset[str]) -> FaultRule:
    """The rule for a configuration whose torque uses the inputs `used`."""
    groups = []
    for g in spec.sources:
        alts = [tuple(i.name for i in alt) for alt in g.alternatives]
        counting = tuple(a for a in alts if set(a) <= used)
        groups.append(SourceUse(g.name, counting, tuple(a for a in alts if a not in counting)))
    grouped = {i for g in groups if g.counts for a in g.counting for i in a}
    return FaultRule(frozenset(used - grouped), tuple(groups))


def fault_rules(spec: ir.Spec) -> tuple[list[ir.Param], list[tuple[dict[str, int], FaultRule]]] | None:
    """The fault rule of every steering configuration (None: too many configurations)."""
    cfgs = configs(spec)
    if cfgs is None:
        return None
    return steering_params(spec), [(env, fault_rule(spec, torque_inputs(spec, env))) for env in cfgs]


def describe_configs(params: list[ir.Param], envs: list[dict[str, int]]) -> str:
    """A short text for a set of configurations: 'framework in {auto}', 'every configuration'."""
    if not params:
        return "every configuration"

    def member(p: ir.Param, v: int) -> str:
        return p.members[v] if p.kind is Ty.ENUM else ("true" if v else "false")

    values = {p.name: sorted({env[p.name] for env in envs}) for p in params}
    size = 1
    for p in params:
        size *= len(values[p.name])
    if size == len(envs):  # a product of per-parameter choices: name each restricted one
        parts = [f"{p.name} in {{{', '.join(member(p, v) for v in values[p.name])}}}" for p in params
                 if len(values[p.name]) < (len(p.members) if p.kind is Ty.ENUM else 2)]
        return ", ".join(parts) or "every configuration"
    return "; ".join(", ".join(f"{p.name}={member(p, env[p.name])}" for p in params) for env in envs)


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
    """Per machine index, the states entered when a validity check fails: by a transition whose
    guard reads validity only under negation. A guard that also needs a check to pass (a
    switch to a backup source: `not insole_ok and hips_ok`) enters a fallback, not a fault."""
    out: dict[int, set[int]] = {}
    for m in spec.machines:
        for t in m.transitions:
            if t.dst != t.src and _negative_valid(t.guard, True) and not _negative_valid(t.guard, False):
                out.setdefault(m.index, set()).add(t.dst)
    return out
