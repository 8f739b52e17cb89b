"""The step relation of a spec as z3 terms, unrolled over ticks, built on demand.

Each `Frame` is one tick of the generated reference model (backends/python_model.py): inputs
sampled and checked, signals with their prev/lowpass/held slots, machines stepped in order with
timers and at most one transition, outputs with ramps and saturation, invariants on the
post-transition state. Terms are built only when a property asks for them, so a query carries
only the cone of influence of what it checks (a reachability query on `gait` never builds the
ramp polynomials).

Over-approximations, all sound for proofs (a counterexample is replayed before it is trusted):
a parameter's tick count and low-pass coefficient range over the values its declared range
produces, without the exact ms -> ticks rounding tying them to the parameter's value.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import z3

from .. import ir
from ..ir import Ty
from ..semantics import PI, SIN_COEFFS, lowpass_alpha, ms_to_ticks, shape_members, slot_kind, stateful_nodes
from .arith import Arith, Term, counter_const, counter_inc_sat, round_to

Key = tuple[Any, ...]


def state_bits(n: int) -> int:
    return max(8, n.bit_length() + 1)


def enum_val(p: ir.Param, member: int) -> Term:
    return z3.BitVecVal(member, state_bits(len(p.members)))


@dataclass
class Extra:
    """An observer state component (for instance a fault counter) stepped with the model."""

    init: Term
    make_var: Callable[[str], tuple[Term, list[Term]]]  # a free value and its type constraints
    step: Callable[[Frame], Term]


class Params:
    """Parameter values, fixed for a whole run: free within their ranges, or given."""

    def __init__(self, spec: ir.Spec, arith: Arith, tag: str, fixed: dict[str, float] | None) -> None:
        self.spec = spec
        self.a = arith
        self.tag = tag
        self.fixed = dict(fixed or {})
        self.vals: dict[str, Term] = {}
        self.ticks_vars: dict[str, Term] = {}
        self.alpha_vars: dict[str, Term] = {}
        self.constraints: list[Term] = []

    def value(self, p: ir.Param) -> Term:
        t = self.vals.get(p.name)
        if t is not None:
            return t
        fixed = self.fixed.get(p.name)
        if p.kind is Ty.REAL:
            if fixed is not None:
                t = self.a.const(fixed)
            else:
                t = self.a.var(f"{self.tag}p_{p.name}")
                self.constraints += [self.a.le(self.a.const(p.lo), t), self.a.le(t, self.a.const(p.hi))]
        elif p.kind is Ty.ENUM:
            if fixed is not None:
                t = enum_val(p, int(fixed))
            else:
                t = z3.BitVec(f"{self.tag}p_{p.name}", state_bits(len(p.members)))
                self.constraints.append(z3.ULT(t, enum_val(p, len(p.members))))
        else:
            t = z3.BoolVal(bool(fixed)) if fixed is not None else z3.Bool(f"{self.tag}p_{p.name}")
        self.vals[p.name] = t
        return t

    def _f32(self, p: ir.Param, v: float) -> float:
        return round_to(v, self.spec.real)

    def ticks(self, d: ir.Duration) -> Term:
        rate = self.spec.rate_hz
        if d.param is None:
            return counter_const(ms_to_ticks(d.ms or 0.0, rate))
        p = d.param
        if p.name in self.fixed:
            return counter_const(ms_to_ticks(self._f32(p, self.fixed[p.name]), rate))
        t = self.ticks_vars.get(p.name)
        if t is None:
            # ms_to_ticks is monotone, so the tick count ranges over [ticks(lo), ticks(hi)].
            t = z3.BitVec(f"{self.tag}p_{p.name}__ticks", 32)
            lo = ms_to_ticks(self._f32(p, p.lo), rate)
            hi = ms_to_ticks(self._f32(p, p.hi), rate)
            self.constraints += [z3.UGE(t, counter_const(lo)), z3.ULE(t, counter_const(hi))]
            self.ticks_vars[p.name] = t
        return t

    def alpha(self, a: ir.Alpha) -> Term:
        d, rate = a.tau, self.spec.rate_hz
        if d.param is None:
            return self.a.const(lowpass_alpha(d.ms or 0.0, rate))
        p = d.param
        if p.name in self.fixed:
            return self.a.const(lowpass_alpha(self._f32(p, self.fixed[p.name]), rate))
        t = self.alpha_vars.get(p.name)
        if t is None:
            # alpha = dt / (tau + dt) decreases with tau: it ranges over [alpha(hi), alpha(lo)].
            t = self.a.var(f"{self.tag}p_{p.name}__alpha")
            lo = lowpass_alpha(self._f32(p, p.hi), rate)
            hi = lowpass_alpha(self._f32(p, p.lo), rate)
            self.constraints += [self.a.le(self.a.const(lo), t), self.a.le(t, self.a.const(hi))]
            self.alpha_vars[p.name] = t
        return t


class System:
    """An unrolling of the step relation from the initial state or from a free state."""

    def __init__(
        self,
        spec: ir.Spec,
        arith: Arith,
        *,
        from_init: bool,
        input_domain: str = "any",
        fixed_params: dict[str, float] | None = None,
        tag: str = "",
        params: Params | None = None,
    ) -> None:
        self.spec = spec
        self.a = arith
        self.from_init = from_init
        self.input_domain = input_domain  # 'any' (NaN, inf, stale allowed) or 'valid'
        self.tag = tag
        self.params = params or Params(spec, arith, tag, fixed_params)
        self.frames: list[Frame] = []
        self.extras: dict[Key, Extra] = {}
        self.frame_constraints: list[Term] = []
        self._taken_params = 0
        self.slot_nodes: dict[Key, ir.Expr] = {}
        for node in stateful_nodes(spec):
            self.slot_nodes[(slot_kind(node), node.slot)] = node  # type: ignore[attr-defined]
        # Every input constraint of the chosen domain, keyed (frame, input) so each goes in once.
        self.free_state: dict[Key, Term] = {}

    def frame(self, i: int) -> Frame:
        while len(self.frames) <= i:
            self.frames.append(Frame(self, len(self.frames)))
        return self.frames[i]

    def pending(self) -> list[Term]:
        """Constraints created since the last call (ranges of new variables)."""
        out = self.frame_constraints
        self.frame_constraints = []
        out += self.params.constraints[self._taken_params:]
        self._taken_params = len(self.params.constraints)
        return out + self.a.take_pending()

    # -- the state before the first frame

    def initial(self, key: Key) -> Term:
        spec, a = self.spec, self.a
        kind = key[0]
        if kind in self.extras_kinds():
            return self.extras[key].init
        if not self.from_init:
            return self._free(key)
        if kind == "started":
            return z3.BoolVal(False)
        if kind == "st":
            m = spec.machines[key[1]]
            return z3.BitVecVal(m.initial, state_bits(len(m.states)))
        if kind in ("tk", "rk", "rn", "held"):
            return counter_const(0)
        if kind == "prev":
            return z3.BoolVal(False) if spec.prev_slots[key[1]] is Ty.BOOL else a.const(0.0)
        return a.const(0.0)  # lp, ry, rs, rt

    def extras_kinds(self) -> set[str]:
        return {k[0] for k in self.extras}

    def _free(self, key: Key) -> Term:
        t = self.free_state.get(key)
        if t is not None:
            return t
        name = self.tag + "s0_" + "_".join(str(k) for k in key)
        kind = key[0]
        if kind == "started":
            t = z3.Bool(name)
        elif kind == "st":
            m = self.spec.machines[key[1]]
            t = z3.BitVec(name, state_bits(len(m.states)))
            # A machine variable only ever holds one of its states.
            self.frame_constraints.append(z3.ULT(t, z3.BitVecVal(len(m.states), t.size())))
        elif kind in ("tk", "rk", "rn", "held"):  # counters: any 32-bit value
            t = z3.BitVec(name, 32)
        elif kind == "prev" and self.spec.prev_slots[key[1]] is Ty.BOOL:
            t = z3.Bool(name)
        else:
            t = self.a.var(name)
        self.free_state[key] = t
        return t


@dataclass
class MachineStep:
    t: Term  # the timer after this tick's increment, before a transition resets it
    enabled: list[tuple[ir.Transition, Term]]  # guard and timer condition, per transition
    fired: list[tuple[ir.Transition, Term]]
    post: Term
    post_ticks: Term


@dataclass
class RampStep:
    y: Term
    start: Term
    target: Term
    k: Term
    n: Term
    settled: Term
    restart: Term


@dataclass
class Frame:
    sys: System
    i: int
    memo: dict[Key, Term] = field(default_factory=dict)
    inputs: dict[Key, Term] = field(default_factory=dict)
    machines: dict[int, MachineStep] = field(default_factory=dict)
    ramps: dict[int, RampStep] = field(default_factory=dict)

    # -- state before and after this tick

    def pre(self, key: Key) -> Term:
        if self.i == 0:
            if key[0] in self.sys.extras_kinds() and not self.sys.from_init:
                t = self.sys.free_state.get(key)
                if t is None:
                    t, cons = self.sys.extras[key].make_var(self.sys.tag + "s0_" + "_".join(map(str, key)))
                    self.sys.free_state[key] = t
                    self.sys.frame_constraints.extend(cons)
                return t
            return self.sys.initial(key)
        return self.sys.frame(self.i - 1).post(key)

    def post(self, key: Key) -> Term:
        t = self.memo.get(("post", *key))
        if t is not None:
            return t
        kind = key[0]
        if key in self.sys.extras:
            t = self.sys.extras[key].step(self)
        elif kind == "started":
            t = z3.BoolVal(True)
        elif kind == "st":
            t = self.machine(self.sys.spec.machines[key[1]]).post
        elif kind == "tk":
            t = self.machine(self.sys.spec.machines[key[1]]).post_ticks
        elif kind in ("prev", "lp", "held"):
            t = self.stateful_update(kind, key[1])[1]
        else:
            r = self.ramp(key[1])
            t = {"ry": r.y, "rs": r.start, "rt": r.target, "rk": r.k, "rn": r.n}[kind]
        self.memo[("post", *key)] = t
        return t

    @property
    def first(self) -> Term:
        return z3.Not(self.pre(("started",)))

    # -- inputs

    def inp(self, i: ir.Input, elem: int | None) -> Term:
        key = ("v", i.name, elem)
        t = self.inputs.get(key)
        if t is None:
            name = f"{self.sys.tag}f{self.i}_{i.name}" + ("" if elem is None else f"_{elem}")
            t = z3.Bool(name) if i.kind is Ty.BOOL else self.sys.a.var(name)
            self.inputs[key] = t
            if self.sys.input_domain == "valid" and i.kind is Ty.REAL:
                self.sys.frame_constraints.append(self._in_range(i, t))
        return t

    def fresh(self, i: ir.Input) -> Term:
        key = ("fresh", i.name, None)
        t = self.inputs.get(key)
        if t is None:
            t = z3.Bool(f"{self.sys.tag}f{self.i}_{i.name}__fresh")
            self.inputs[key] = t
            if self.sys.input_domain == "valid":
                self.sys.frame_constraints.append(t)
        return t

    def _in_range(self, i: ir.Input, x: Term) -> Term:
        a = self.sys.a
        return z3.And(a.le(a.const(i.lo or 0.0), x), a.le(x, a.const(i.hi or 0.0)))

    def ok(self, i: ir.Input) -> Term:
        """Fresh, finite and in range (the `ok_<input>` of the model)."""
        key = ("ok", i.name)
        t = self.memo.get(key)
        if t is None:
            if i.kind is Ty.BOOL:
                t = self.fresh(i)
            else:
                elems = [None] if i.size is None else list(range(i.size))
                t = z3.And([self.fresh(i)] + [self._in_range(i, self.inp(i, k)) for k in elems])
            self.memo[key] = t
        return t

    # -- expressions

    def e(self, x: ir.Expr, ctx: ir.Machine | None = None) -> Term:
        """The value of `x` in this tick; `ctx` is the machine whose guard this is (its own state
        is then the pre-transition one; every other machine it reads has already stepped)."""
        key = ("e", id(x), ctx.index if ctx is not None else -1)
        t = self.memo.get(key)
        if t is None:
            t = self._e(x, ctx)
            self.memo[key] = t
        return t

    def _e(self, x: ir.Expr, ctx: ir.Machine | None) -> Term:
        a = self.sys.a
        if isinstance(x, ir.Const):
            return z3.BoolVal(bool(x.value)) if x.ty is Ty.BOOL else a.const(x.value)
        if isinstance(x, ir.InputElem):
            return self.inp(x.input, x.elem)
        if isinstance(x, ir.ParamRef):
            return self.sys.params.value(x.param)
        if isinstance(x, ir.EnumIs):
            return self.sys.params.value(x.param) == enum_val(x.param, x.member)
        if isinstance(x, ir.SignalRef):
            return self.e(x.signal.expr, None)
        if isinstance(x, ir.InState):
            m = x.machine
            st = self.pre(("st", m.index)) if ctx is not None and ctx.index == m.index else self.post(("st", m.index))
            return st == z3.BitVecVal(x.state, st.size())
        if isinstance(x, ir.StateOut):
            return self.stateout(x.machine, x.key)
        if isinstance(x, ir.OutputRef):
            return self.out(x.output)
        if isinstance(x, ir.Settled):
            return self.ramp(x.output.ramp_slot).settled
        if isinstance(x, ir.Valid):
            return self.ok(x.input)
        if isinstance(x, ir.Unary):
            v = self.e(x.arg, ctx)
            if x.op == "not":
                return z3.Not(v)
            if x.op == "neg":
                return a.neg(v)
            return z3.If(a.lt(v, a.const(0.0)), a.neg(v), v)  # _abs: -x if x < 0 else x
        if isinstance(x, ir.Binary):
            lhs, rhs = self.e(x.left, ctx), self.e(x.right, ctx)
            op = x.op
            if op == "and":
                return z3.And(lhs, rhs)
            if op == "or":
                return z3.Or(lhs, rhs)
            if x.left.ty is Ty.BOOL and op in ("==", "!="):
                return lhs == rhs if op == "==" else lhs != rhs
            ops: dict[str, Callable[[Term, Term], Term]] = {
                "+": a.add, "-": a.sub, "*": a.mul, "/": a.div, "<": a.lt, "<=": a.le,
                ">": a.gt, ">=": a.ge, "==": a.eq, "!=": a.ne,
            }
            if op in ops:
                return ops[op](lhs, rhs)
            if op == "min":
                return z3.If(a.lt(lhs, rhs), lhs, rhs)
            if op == "max":
                return z3.If(a.gt(lhs, rhs), lhs, rhs)
            raise NotImplementedError(f"operator {op}")
        if isinstance(x, ir.Cond):
            return z3.If(self.e(x.cond, ctx), self.e(x.then, ctx), self.e(x.other, ctx))
        if isinstance(x, ir.Clamp):
            v, lo, hi = self.e(x.arg, ctx), self.e(x.lo, ctx), self.e(x.hi, ctx)
            return z3.If(a.lt(v, lo), lo, z3.If(a.gt(v, hi), hi, v))
        if isinstance(x, ir.Prev):
            return self.stateful_update("prev", x.slot)[0]
        if isinstance(x, ir.LowPass):
            return self.stateful_update("lp", x.slot)[0]
        if isinstance(x, ir.Held):
            return self.stateful_update("held", x.slot)[0]
        raise NotImplementedError(f"IR node {type(x).__name__}")

    def stateful_update(self, kind: str, slot: int) -> tuple[Term, Term]:
        """(value this tick, value kept for the next tick) of a prev(), lowpass() or held() slot."""
        key = ("slot", kind, slot)
        got = self.memo.get(key)
        if got is not None:
            return got  # type: ignore[no-any-return]
        node = self.sys.slot_nodes[(kind, slot)]
        a = self.sys.a
        y = self.pre((kind, slot))
        if isinstance(node, ir.Prev):
            new = self.e(node.arg, None)
            res = (z3.If(self.first, new, y), new)
        elif isinstance(node, ir.Held):
            # consecutive ticks on which the condition is true, saturating; held is `c > ticks`
            c = z3.If(self.e(node.arg, None), counter_inc_sat(y), counter_const(0))
            res = (z3.UGT(c, self.sys.params.ticks(node.duration)), c)
        else:
            assert isinstance(node, ir.LowPass)
            xv = self.e(node.arg, None)
            alpha = self.sys.params.alpha(node.alpha)
            filt = a.add(y, a.mul(alpha, a.sub(xv, y)))
            val = z3.If(z3.Or(self.first, z3.Not(a.is_finite(y))), xv, filt)
            res = (val, val)
        self.memo[key] = res  # type: ignore[assignment]
        return res

    # -- machines

    def machine(self, m: ir.Machine) -> MachineStep:
        got = self.machines.get(m.index)
        if got is not None:
            return got
        s = self.pre(("st", m.index))
        t = counter_inc_sat(self.pre(("tk", m.index)))
        enabled: list[tuple[ir.Transition, Term]] = []
        fired: list[tuple[ir.Transition, Term]] = []
        post = s
        for st in m.states:
            blocked: list[Term] = []
            for tr in m.outgoing(st.index):
                en = self.e(tr.guard, m)
                if tr.after is not None:
                    en = z3.And(z3.UGE(t, self.sys.params.ticks(tr.after)), en)
                enabled.append((tr, en))
                fired.append((tr, z3.And([s == z3.BitVecVal(st.index, s.size()), en] + [z3.Not(b) for b in blocked])))
                blocked.append(en)
        for tr, f in reversed(fired):
            post = z3.If(f, z3.BitVecVal(tr.dst, s.size()), post)
        any_fired = z3.Or([f for _, f in fired]) if fired else z3.BoolVal(False)
        step = MachineStep(t, enabled, fired, post, z3.If(any_fired, counter_const(0), t))
        self.machines[m.index] = step
        return step

    def stateout(self, m: ir.Machine, key: str) -> Term:
        post = self.post(("st", m.index))
        states = m.states
        v = self.e(states[-1].outs[key], None)
        for st in reversed(states[:-1]):
            v = z3.If(post == z3.BitVecVal(st.index, post.size()), self.e(st.outs[key], None), v)
        return v

    # -- outputs

    def ramp(self, j: int) -> RampStep:
        got = self.ramps.get(j)
        if got is not None:
            return got
        o = self.sys.spec.ramped()[j]
        r = o.ramp
        assert r is not None
        a, P = self.sys.a, self.sys.params
        v = self.e(o.expr, None)
        y0, s0, tg0 = self.pre(("ry", j)), self.pre(("rs", j)), self.pre(("rt", j))
        k0, n0 = self.pre(("rk", j)), self.pre(("rn", j))
        first = self.first
        restart = z3.And(z3.Not(first), a.ne(v, tg0))
        s1 = z3.If(first, v, z3.If(restart, y0, s0))
        tg1 = z3.If(z3.Or(first, restart), v, tg0)
        members = shape_members(r)
        sel = P.value(r.shape_param) if r.shape_param is not None else None
        dur = z3.If(a.gt(v, s1), P.ticks(r.on), P.ticks(r.off))
        none_idx = [i for i, sh in enumerate(members) if sh == "none"]
        if none_idx and len(members) == 1:
            n_new = counter_const(0)
        elif none_idx:
            assert r.shape_param is not None
            n_new = z3.If(sel == enum_val(r.shape_param, none_idx[0]), counter_const(0), dur)
        else:
            n_new = dur
        k1 = z3.If(restart, counter_const(0), k0)
        n1 = z3.If(restart, n_new, n0)
        k2 = z3.If(z3.ULT(k1, n1), k1 + 1, k1)
        settled = z3.UGE(k2, n1)
        xs = a.div(a.from_counter(k2), a.from_counter(n1))
        sh = shape_term(a, members[0], xs)
        if sel is not None and r.shape_param is not None:
            sh = shape_term(a, members[-1], xs)
            for idx in range(len(members) - 2, -1, -1):
                sh = z3.If(sel == enum_val(r.shape_param, idx), shape_term(a, members[idx], xs), sh)
        y2 = z3.If(settled, v, a.add(s1, a.mul(a.sub(v, s1), sh)))
        step = RampStep(y2, s1, tg1, k2, n1, settled, restart)
        self.ramps[j] = step
        return step

    def out(self, o: ir.Output) -> Term:
        key = ("out", o.index)
        t = self.memo.get(key)
        if t is None:
            a = self.sys.a
            v = self.ramp(o.ramp_slot).y if o.ramp is not None else self.e(o.expr, None)
            lo, hi = a.const(o.lo), a.const(o.hi)
            t = z3.If(z3.Not(a.is_finite(v)), a.const(o.safe), z3.If(a.lt(v, lo), lo, z3.If(a.gt(v, hi), hi, v)))
            self.memo[key] = t
        return t

    def inv(self, v: ir.Invariant) -> Term:
        return self.e(v.expr, None)


def shape_term(a: Arith, shape: str, x: Term) -> Term:
    """`_shape(shape, x)` of the model, in its evaluation order (anything else is the cosine)."""
    c = a.const
    if shape == "linear":
        return x
    if shape == "smoothstep":
        return a.mul(a.mul(x, x), a.sub(c(3.0), a.mul(c(2.0), x)))
    if shape == "minjerk":
        inner = a.add(c(10.0), a.mul(x, a.sub(a.mul(c(6.0), x), c(15.0))))
        return a.mul(a.mul(a.mul(x, x), x), inner)
    u = a.mul(c(PI), a.sub(x, c(0.5)))
    u2 = a.mul(u, u)
    poly = c(SIN_COEFFS[5])
    for coef in reversed(SIN_COEFFS[:5]):
        poly = a.add(c(coef), a.mul(u2, poly))
    sn = a.mul(u, poly)
    return a.add(c(0.5), a.mul(c(0.5), sn))
