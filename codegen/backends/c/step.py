"""The step function: validity, signals (some evaluated lazily, where one state needs them),
the machines' switches, state outputs, outputs through the ramp helper, the invariant monitor.

What no guard, output or invariant reads is not computed (dead signals, their prev() and
lowpass() slots, an unread tick counter), and a guard term that an earlier guard of the same
state already decided is dropped (`!in->enable` failed, so `in->enable &&` is true): neither
changes a result, so the C stays bit for bit the reference model's.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from ... import ir
from ...ir import Ty
from ...semantics import (
    STATEFUL_NODES,
    _root_exprs,
    live_held,
    live_signals,
    live_slots,
    live_slots_by_kind,
    lowpass_alpha,
    ms_to_ticks,
    round_real,
    shape_members,
    signal_stateful,
    slot_kind,
    stateful_nodes,
    timed,
)
from .expressions import AND, UNARY, CExpr
from .layout import Out
from .names import Names, comment
from .support import SHAPES, Support, shape_code

_PLAIN = re.compile(r"^[A-Za-z_][\w>\-.\[\]]*$")


class Step:
    def __init__(self, spec: ir.Spec, names: Names, ex: CExpr, support: Support, cite: str) -> None:
        self.spec = spec
        self.names = names
        self.ex = ex
        self.support = support
        self.file = cite
        self.real = "float" if spec.real == "float32" else "double"
        self.locals: list[str] = []
        self.live = live_signals(spec)
        self.live_prev, self.live_lp = live_slots(spec)
        self.live_held = live_held(spec)
        ex.inline = plan_inlining(spec, self.live)
        self.groups = output_groups(spec, ex)
        self.sunk = sink_signals(spec, self.live, ex, self.groups)

    def cite(self, loc: object) -> str:
        return f"{self.file}:{getattr(loc, 'line', 0)}"

    def ctype(self, ty: Ty) -> str:
        return "bool" if ty is Ty.BOOL else self.real

    def duration(self, d: ir.Duration) -> str:
        if d.param is not None:
            return f"p->{d.param.name}__ticks"
        assert d.ms is not None
        return f"{ms_to_ticks(d.ms, self.spec.rate_hz)}u"

    # ------------------------------------------------------------- lazily evaluated locals

    def lazy_functions(self) -> list[str]:
        """The signals and validity checks the step evaluates only where a state needs them."""
        ex, n = self.ex, self.names.n
        lines: list[str] = []
        for i in self.spec.inputs:
            if f"ok__{i.name}" in ex.inline:
                lines += [
                    f"/* input {i.name} valid: fresh, finite and within range, {self.cite(i.loc)} */",
                    f"static inline bool gs_valid_{i.name}(const {n}_inputs *in)",
                    "{",
                    f"    return {self.valid_cond(i)};",
                    "}",
                    "",
                ]
        for sig in self.spec.signals:
            if f"sig__{sig.name}" not in ex.inline:
                continue
            params = ", ".join(self._param_decl(name) for name in ex.free(sig.expr)) or "void"
            doc = f": {comment(sig.doc)}" if sig.doc else ""
            lines += [
                f"/* signal {sig.name}, {self.cite(sig.loc)}{doc} */",
                f"static inline {self.ctype(sig.ty)} gs_sig_{sig.name}({params})",
                "{",
                f"    return {ex(sig.expr)};",
                "}",
                "",
            ]
        return lines

    def _param_decl(self, name: str) -> str:
        n = self.names.n
        if name == "in":
            return f"const {n}_inputs *in"
        if name == "p":
            return f"const {n}_params *p"
        if name.startswith("sig__"):
            sig = next(x for x in self.spec.signals if f"sig__{x.name}" == name)
            return f"{self.ctype(sig.ty)} {name}"
        if name in self.names.prev:
            return f"{self.ctype(self.spec.prev_slots[self.names.prev.index(name)])} {name}"
        if name in self.names.lp:
            return f"{self.real} {name}"
        if name in self.names.held:
            return f"bool {name}"
        return f"bool {name}"

    # ------------------------------------------------------------- the step

    def lines(self) -> list[str]:
        spec, n = self.spec, self.names.n
        out = Out()
        w = out.w
        out.ind = 1
        self.locals = []
        if self.live_prev or self.live_lp or spec.ramped():
            w("const bool first = !s->started__;")
            self.locals.append("first")
        valid_inputs = self._read_valid()
        if any(f"ok__{i.name}" not in self.ex.inline for i in spec.inputs if i.name in valid_inputs):
            w("/* inputs: fresh (age within the deadline), finite and within range */")
        for i in spec.inputs:
            if i.name in valid_inputs and f"ok__{i.name}" not in self.ex.inline:
                w(f"const bool ok__{i.name} = {self.valid_cond(i)}; /* {self.cite(i.loc)} */")
                self.locals.append(f"ok__{i.name}")
        plan = signal_stateful(spec)
        w("/* signals, in declared order */")
        for sig in spec.signals:
            for node in plan[sig.name]:
                self._stateful(out, node)
            if sig.name not in self.live:
                continue
            if sig.name in self.sunk:
                w(f"/* signal {sig.name}, {self.cite(sig.loc)}: computed below, only where outputs "
                  f"{', '.join(o.name for o in self.sunk[sig.name].outputs)} need it */")
                continue
            if f"sig__{sig.name}" in self.ex.inline:
                w(f"/* signal {sig.name}, {self.cite(sig.loc)}: gs_sig_{sig.name}(), evaluated where machine "
                  f"{self.ex.inline['sig__' + sig.name]} needs it */")
                continue
            w(f"const {self.ctype(sig.ty)} sig__{sig.name} = {self.ex(sig.expr)}; /* {self.cite(sig.loc)} */")
            self.locals.append(f"sig__{sig.name}")
        for m in spec.machines:
            self._machine(out, m)
        w("/* outputs, from the post-transition states */")
        for o in spec.outputs:
            group = next((g for g in self.groups if g.outputs[0] is o), None)
            if group is not None:
                self._output_group(out, group)
            elif not any(o in g.outputs for g in self.groups):
                self._output(out, o)
        w("s->started__ = true;")
        body = out.lines
        inv = self._invariants()
        unused = self._unused(body, inv)
        head = [
            f"void {n}_step({n}_state *s, const {n}_params *p, const {n}_inputs *in, {n}_outputs *out)",
            "{",
        ]
        tail = []
        if unused:
            tail.append("    /* read only by the invariant monitor */")
            tail += [f"    (void){name};" for name in unused]
        return head + body + inv + tail + ["}"]

    def _read_valid(self) -> set[str]:
        exprs = [s.expr for s in self.spec.signals if s.name in self.live]
        for m in self.spec.machines:
            exprs += [t.guard for t in m.transitions] + [e for st in m.states for e in st.outs.values()]
        exprs += [o.expr for o in self.spec.outputs] + [inv.expr for inv in self.spec.invariants]
        return {node.input.name for e in exprs for node in ir.walk(e) if isinstance(node, ir.Valid)}

    def _unused(self, body: list[str], inv: list[str]) -> list[str]:
        """Locals the step never reads (outside the invariant monitor), for `(void)` lines."""
        text = "\n".join(body)
        out = []
        for name in self.locals:
            q = re.escape(name)
            uses = len(re.findall(rf"\b{q}\b", text))
            writes = len(re.findall(rf"\b{q}\s*=(?!=)", text))  # definitions and assignments
            bare = len(re.findall(rf"^\s*[a-z0-9_]+ {q};", text, flags=re.M))  # declared, assigned below
            if uses - writes - bare <= 0:
                out.append(name)
        for arg in ("p", "in"):
            if not re.search(rf"\b{arg}->", text + "\n".join(inv)):
                out.append(arg)
        return out

    def valid_cond(self, i: ir.Input) -> str:
        age = f"in->{i.name}_age_ms <= {int(i.fresh_ms)}u"  # an integer age: the deadline rounded down
        if i.kind is Ty.BOOL:
            return age
        lo, hi = self.ex.lit(i.lo or 0.0), self.ex.lit(i.hi or 0.0)
        if i.size is None:
            return f"{age} && in->{i.name} >= {lo} && in->{i.name} <= {hi}"
        return f"{age} && {self.support.helper('all_in')}(in->{i.name}, {i.size}u, {lo}, {hi})"

    def _stateful(self, out: Out, node: ir.Expr) -> None:
        w = out.w
        if isinstance(node, ir.Prev) and node.slot in self.live_prev:
            name, ty = self.names.prev[node.slot], self.ctype(node.ty)
            arg = self.ex(node.arg)
            if not _PLAIN.match(arg):
                w(f"const {ty} {name}__in = {arg};")
                arg = f"{name}__in"
            w(f"const {ty} {name} = first ? {arg} : s->{name}; /* prev(), {self.cite(node.loc)} */")
            w(f"s->{name} = {arg};")
            self.locals.append(name)
        elif isinstance(node, ir.LowPass) and node.slot in self.live_lp:
            name = self.names.lp[node.slot]
            tau = node.alpha.tau
            alpha = f"p->{tau.param.name}__alpha" if tau.param else self.ex.lit(lowpass_alpha(tau.ms or 0.0, self.spec.rate_hz))
            fin = self.support.helper("is_finite")
            w(f"const {self.real} {name}__in = {self.ex(node.arg)}; /* lowpass(), {self.cite(node.loc)} */")
            w(f"const {self.real} {name} = (first || !{fin}(s->{name})) ? {name}__in")
            w(f"    : s->{name} + {alpha} * ({name}__in - s->{name});")
            w(f"s->{name} = {name};")
            self.locals.append(name)
        elif isinstance(node, ir.Held) and node.slot in self.live_held:
            name = self.names.held[node.slot]
            w(f"/* held(), {self.cite(node.loc)}: ticks its condition has been true in a row, saturating */")
            w(f"if ({self.ex(node.arg)}) {{")
            w(f"    if (s->{name} < UINT32_MAX) {{")
            w(f"        s->{name}++;")
            w("    }")
            w("} else {")
            w(f"    s->{name} = 0u;")
            w("}")
            w(f"const bool {name} = s->{name} > {self.duration(node.duration)};")
            self.locals.append(name)

    # ------------------------------------------------------------- machines

    def _fallback(self, m: ir.Machine) -> int:
        """Where a corrupted state value goes: the machine's fault state, else its initial one."""
        for st in m.states:
            if st.name == "fault":
                return st.index
        return m.initial

    def _wildcard(self, m: ir.Machine) -> tuple[ir.Transition, set[int]] | None:
        """A transition written once for many states (`from: '*'`) that comes first in each of them."""
        groups: dict[tuple[object, ...], list[tuple[int, ir.Transition, bool]]] = {}
        for st in m.states:
            for j, t in enumerate(m.outgoing(st.index)):
                key = (t.loc.line, t.loc.col, t.dst, t.text)
                groups.setdefault(key, []).append((st.index, t, j == 0 and t.after is None))
        for members in groups.values():
            if len(members) >= 2 and all(first for _, _, first in members):
                return members[0][1], {src for src, _, _ in members}
        return None

    def _machine(self, out: Out, m: ir.Machine) -> None:
        w, names = out.w, self.names
        clock = timed(m)
        w(f"/* machine {m.name}, {self.cite(m.loc)} */")
        w(f"uint8_t st__{m.name} = s->{m.name};")
        self.locals.append(f"st__{m.name}")
        if clock:
            w("{")
            out.ind += 1
            w(f"uint32_t t = s->{m.name}__ticks;")
            w("if (t < UINT32_MAX) {")
            w("    t++;")
            w("}")
        hoisted = self._wildcard(m)
        known_after: dict[str, bool] = {}
        if hoisted is not None:
            t0, sources = hoisted
            others = [st.index for st in m.states if st.index not in sources]
            where = " && ".join(f"st__{m.name} != {names.state_const(m, k)}" for k in others)
            cond = self.ex.at(t0.guard, AND) if where else self.ex(t0.guard)
            but = f" but {', '.join(m.states[k].name for k in others)}" if others else ""
            w(f"/* first in every state{but}: tested once, before the states' own transitions */")
            w(f"if ({where + ' && ' if where else ''}{cond}) {{")
            self._take(out, m, t0, clock)
            w("} else {")
            out.ind += 1
            _learn(self.ex, t0.guard, False, known_after)
        w(f"switch (st__{m.name}) {{")
        for st in m.states:
            w(f"case {names.state_const(m, st.index)}:")
            out.ind += 1
            trans = m.outgoing(st.index)
            known: dict[str, bool] = {}
            if hoisted is not None and st.index in hoisted[1]:
                trans = trans[1:]
                known = dict(known_after)
            waits = {self._wait(t) for t in trans}
            shared = waits.pop() if len(trans) >= 2 and len(waits) == 1 else None
            if shared is not None:
                w(f"if (t >= {shared}) {{ /* every transition of {st.name} waits as long */")
                out.ind += 1
            self._guards(out, m, trans, known, shared, clock)
            if shared is not None:
                out.ind -= 1
                w("}")
            w("break;")
            out.ind -= 1
        fb = self._fallback(m)
        w(f"default: /* defensive: not a state of {m.name}; enter {m.states[fb].name} */")
        w(f"    st__{m.name} = {names.state_const(m, fb)};")
        w(f"    s->{m.name} = st__{m.name};")
        if clock:
            w("    t = 0u;")
        w("    break;")
        w("}")
        if hoisted is not None:
            out.ind -= 1
            w("}")
        if clock:  # the state is stored where it changes: a state kept needs no store
            w(f"s->{m.name}__ticks = t;")
            out.ind -= 1
            w("}")
        self._state_outs(out, m)

    def _guards(self, out: Out, m: ir.Machine, trans: list[ir.Transition], known: dict[str, bool],
                shared: str | None, clock: bool) -> None:
        """One state's transitions as an if / else if chain, in priority order."""
        w = out.w
        opened = False
        for t in trans:
            guard = _simplify(self.ex, t.guard, known)
            if guard is False:
                continue  # an earlier guard of this state already decides it never holds
            wait = None if shared is not None else self._wait(t)
            parts = ([f"t >= {wait}"] if wait else []) + ([] if guard is True else [self.ex.at(guard, AND)])
            if not parts:
                w("} else {" if opened else "{")
                self._take(out, m, t, clock)
                opened = True
                break
            cond = " && ".join(parts) if len(parts) > 1 else (parts[0] if wait else self.ex(guard))  # type: ignore[arg-type]
            w(f"{'} else if' if opened else 'if'} ({cond}) {{")
            self._take(out, m, t, clock)
            opened = True
            if wait is None and not isinstance(guard, bool):
                _learn(self.ex, guard, False, known)
        if opened:
            w("}")

    def _wait(self, t: ir.Transition) -> str | None:
        """The tick count a transition waits for, None when it need not wait."""
        wait = self.duration(t.after) if t.after is not None else None
        return None if wait == "0u" else wait  # (t >= 0u is always true, and compilers say so)

    def _take(self, out: Out, m: ir.Machine, t: ir.Transition, clock: bool) -> None:
        out.w(f"    /* -> {m.states[t.dst].name}, {self.cite(t.loc)}: {comment(t.text)} */")
        out.w(f"    st__{m.name} = {self.names.state_const(m, t.dst)};")
        out.w(f"    s->{m.name} = st__{m.name};")
        if clock:
            out.w("    t = 0u;")

    def _state_outs(self, out: Out, m: ir.Machine) -> None:
        keys = list(m.out_units)
        if not keys:
            return
        w = out.w
        for key in keys:
            w(f"{self.real} so__{m.name}__{key};")
            self.locals.append(f"so__{m.name}__{key}")
        w(f"switch (st__{m.name}) {{ /* state outputs of {m.name} */")
        last = m.states[-1]
        for st in m.states:
            if st is last:
                w(f"default: /* {last.name}, and (unreachable) any other value: the switch above checked it */")
            else:
                w(f"case {self.names.state_const(m, st.index)}: /* {self.cite(st.loc)} */")
            for key in keys:
                w(f"    so__{m.name}__{key} = {self.ex(st.outs[key])};")
            w("    break;")
        w("}")

    # ------------------------------------------------------------- outputs

    def _shape_arg(self, r: ir.Ramp) -> str:
        members = shape_members(r)
        for name in members:
            self.support.shapes.add(name if name in SHAPES else "cosine")
        codes = [shape_code(name) for name in members]
        if r.shape_param is None:
            return f"GS_SHAPE_{SHAPES[codes[0]].upper()}"
        if codes == list(range(len(codes))):
            return f"p->{r.shape_param.name}"  # the selector's members are the shape codes
        sel = f"p->{r.shape_param.name}"
        chain = "".join(f"{sel} == {self.names.member_const(r.shape_param, k)} ? GS_SHAPE_{SHAPES[c].upper()} : "
                        for k, c in enumerate(codes[:-1]))
        return f"(uint8_t)({chain}GS_SHAPE_{SHAPES[codes[-1]].upper()})"

    def _output(self, out: Out, o: ir.Output) -> None:
        w, R = out.w, self.real
        v = f"v__{o.name}"
        w(f"/* output {o.name}, {self.cite(o.loc)} */")
        if o.ramp is None:
            w(f"const {R} {v} = {self.ex(o.expr)};")
        else:
            r = o.ramp
            ramp = self.support.helper("ramp")
            w(f"/* ramped, {self.cite(r.loc)}: a new target starts from the current value */")
            args = ", ".join([_ref(self._shape_arg(r), "uint8_t")] + [_ref(self.duration(d), "uint32_t") for d in (r.on, r.off)])
            w(f"const {R} {v} = {ramp}(&s->{self.names.ramp_field(o)}, {self.ex(o.expr)}, first, {args});")
        w(f"/* not finite: the safe value; else saturated to [{o.lo:g}, {o.hi:g}] */")
        w(f"const {R} o__{o.name} = {self._saturated(o, v)};")
        w(f"out->{o.name} = o__{o.name};")
        self.locals.append(f"o__{o.name}")

    def _saturated(self, o: ir.Output, v: str) -> str:
        lo, hi, safe = self.ex.lit(o.lo), self.ex.lit(o.hi), self.ex.lit(o.safe)
        fin, clamp = self.support.helper("is_finite"), self.support.helper("clamp")
        return f"{fin}({v}) ? {clamp}({v}, {lo}, {hi}) : {safe}"

    def _saturated_const(self, o: ir.Output, value: float) -> float:
        """What the saturation makes of a constant, worked out here in the real type."""
        real = self.spec.real
        x, lo, hi = round_real(value, real), round_real(o.lo, real), round_real(o.hi, real)
        if not math.isfinite(x):
            return round_real(o.safe, real)
        return lo if x < lo else (hi if x > hi else x)

    def _output_group(self, out: Out, g: OutputGroup) -> None:
        """Outputs that are a constant under one condition: the constant is saturated when the
        code is generated, and the other branch (with the signals only it reads) runs only when
        needed: a faulted step computes no torque."""
        w, R = out.w, self.real
        for o in g.outputs:
            w(f"{R} o__{o.name}; /* output {o.name}, {self.cite(o.loc)} */")
            self.locals.append(f"o__{o.name}")
        cond = g.cond if g.const_then else ir.Unary(Ty.BOOL, g.cond.loc, "not", g.cond)
        w(f"if ({self.ex(cond)}) {{")
        for o in g.outputs:
            value = self._saturated_const(o, g.consts[o.name])
            w(f"    o__{o.name} = {self.ex.lit(value)}; /* {g.consts[o.name]:g}, saturated when generated */")
        w("} else {")
        out.ind += 1
        for sig in self.spec.signals:
            if self.sunk.get(sig.name) is g:
                w(f"const {self.ctype(sig.ty)} sig__{sig.name} = {self.ex(sig.expr)}; /* {self.cite(sig.loc)} */")
                self.locals.append(f"sig__{sig.name}")
        for o in g.outputs:
            w(f"const {R} v__{o.name} = {self.ex(g.others[o.name])}; /* {self.cite(o.loc)} */")
            w(f"o__{o.name} = {self._saturated(o, f'v__{o.name}')};")
        out.ind -= 1
        w("}")
        for o in g.outputs:
            w(f"out->{o.name} = o__{o.name};")

    def _invariants(self) -> list[str]:
        spec = self.spec
        if not spec.invariants:
            return []
        out = Out()
        w = out.w
        out.ind = 1
        words = (len(spec.invariants) + 31) // 32
        for k in range(words):
            w(f"out->violated__[{k}] = 0u;")
        w(f"#if {self.names.P}_CHECK_INVARIANTS")
        for k, inv in enumerate(spec.invariants):
            w(f"if (!{self.ex.at(inv.expr, UNARY)}) {{")
            w(f"    /* {inv.name}, {self.cite(inv.loc)}: {comment(inv.text)} */")
            w(f"    out->violated__[{k // 32}] |= UINT32_C(1) << {k % 32};")
            w("}")
        w("#endif")
        return out.lines


# ---------------------------------------------------------------- outputs constant under a condition


@dataclass
class OutputGroup:
    """Consecutive unramped outputs `if cond then K else e` (or `if cond then e else K`), K constant."""

    cond: ir.Expr
    const_then: bool  # K is the `then` branch
    outputs: list[ir.Output] = field(default_factory=list)
    consts: dict[str, float] = field(default_factory=dict)
    others: dict[str, ir.Expr] = field(default_factory=dict)


def _split(o: ir.Output) -> tuple[ir.Expr, bool, float, ir.Expr] | None:
    e = o.expr
    if o.ramp is not None or not isinstance(e, ir.Cond):
        return None
    if isinstance(e.then, ir.Const) and not isinstance(e.other, ir.Const):
        return e.cond, True, e.then.value, e.other
    if isinstance(e.other, ir.Const) and not isinstance(e.then, ir.Const):
        return e.cond, False, e.other.value, e.then
    return None


def output_groups(spec: ir.Spec, ex: CExpr) -> list[OutputGroup]:
    groups: list[OutputGroup] = []
    last: OutputGroup | None = None
    for o in spec.outputs:
        split = _split(o)
        if split is None:
            last = None
            continue
        cond, const_then, value, other = split
        if last is None or ex(last.cond) != ex(cond) or last.const_then != const_then:
            last = OutputGroup(cond, const_then)
            groups.append(last)
        last.outputs.append(o)
        last.consts[o.name] = value
        last.others[o.name] = other
    return groups


def _signal_reads(e: ir.Expr) -> list[str]:
    return [node.signal.name for node in ir.walk(e) if isinstance(node, ir.SignalRef)]


def sink_signals(spec: ir.Spec, live: set[str], ex: CExpr, groups: list[OutputGroup]) -> dict[str, OutputGroup]:
    """Signals (computed up front, not lazily) that only the non-constant branches of one group read:
    they are computed there. Their stateful calls stay where they are, advanced every tick."""
    reads: dict[str, int] = {}
    roots = [s.expr for s in spec.signals if s.name in live] + _root_exprs(spec)
    for e in roots:
        for name in _signal_reads(e):
            reads[name] = reads.get(name, 0) + 1
    sunk: dict[str, OutputGroup] = {}
    for g in groups:
        inside: dict[str, int] = {}
        for e in g.others.values():
            for name in _signal_reads(e):
                inside[name] = inside.get(name, 0) + 1
        for name, count in inside.items():
            if count == reads.get(name) and f"sig__{name}" not in ex.inline:
                sunk[name] = g
    return sunk


def _ref(arg: str, ctype: str) -> str:
    """A ramp argument by address: a parameter's own, else a compound literal's (the ramp reads it
    only while it moves or takes a new target, so a step at rest loads none of them)."""
    if arg.startswith("p->") and _PLAIN.match(arg):
        return f"&{arg}"
    return f"&({ctype}){{{arg}}}"


# ---------------------------------------------------------------- what earlier guards decided


def _chain(e: ir.Expr, op: str) -> list[ir.Expr]:
    parts: list[ir.Expr] = []
    while isinstance(e, ir.Binary) and e.op == op:
        parts.append(e.right)
        e = e.left
    parts.append(e)
    return parts[::-1]


def _learn(ex: CExpr, e: ir.Expr, value: bool, known: dict[str, bool]) -> None:
    """Record what `e == value` says about its atoms."""
    if isinstance(e, ir.Unary) and e.op == "not":
        _learn(ex, e.arg, not value, known)
    elif isinstance(e, ir.Binary) and e.op == ("or" if not value else "and"):
        for part in _chain(e, e.op):
            _learn(ex, part, value, known)
    elif not (isinstance(e, ir.Binary) and e.op in ("and", "or")):
        known[ex(e)] = value


def _value(ex: CExpr, e: ir.Expr, known: dict[str, bool]) -> bool | None:
    if isinstance(e, ir.Unary) and e.op == "not":
        v = _value(ex, e.arg, known)
        return None if v is None else not v
    if isinstance(e, ir.Binary) and e.op in ("and", "or"):
        return None
    return known.get(ex(e))


def _simplify(ex: CExpr, e: ir.Expr, known: dict[str, bool]) -> ir.Expr | bool:
    """`e` without the terms `known` decides; True or False when it decides all of `e`."""
    if not known:
        return e
    if isinstance(e, ir.Binary) and e.op in ("and", "or"):
        neutral = e.op == "and"  # the value a term may have and be dropped
        keep: list[ir.Expr] = []
        for part in _chain(e, e.op):
            v = _value(ex, part, known)
            if v is None:
                keep.append(part)
            elif v != neutral:
                return not neutral
        if not keep:
            return neutral
        out = keep[0]
        for part in keep[1:]:
            out = ir.Binary(Ty.BOOL, e.loc, e.op, out, part)
        return out
    v = _value(ex, e, known)
    return e if v is None else v


# ---------------------------------------------------------------- lazy evaluation of pure locals

_TOP = ("top", "", -1)  # evaluated on every tick, at the top level of the step
_Ctx = tuple[str, str, int]  # (switch kind, machine, state) or _TOP


def _pure_refs(e: ir.Expr) -> list[ir.Expr]:
    """Signal and valid() references of an expression, not looking inside prev() / lowpass() /
    held() (their arguments are computed where the stateful slot is advanced)."""
    out: list[ir.Expr] = []
    stack = [e]
    while stack:
        node = stack.pop()
        if isinstance(node, (ir.SignalRef, ir.Valid)):
            out.append(node)
        elif not isinstance(node, STATEFUL_NODES):
            stack.extend(ir.children(node))
    return out


def _use_sites(spec: ir.Spec) -> list[tuple[ir.Expr, _Ctx]]:
    sites: list[tuple[ir.Expr, _Ctx]] = []
    live = live_slots_by_kind(spec)
    for node in stateful_nodes(spec):
        assert isinstance(node, STATEFUL_NODES)
        if node.slot in live[slot_kind(node)]:
            sites.append((node.arg, _TOP))
    for m in spec.machines:
        for st in m.states:
            for t in m.outgoing(st.index):
                sites.append((t.guard, ("case", m.name, st.index)))
            for e in st.outs.values():
                sites.append((e, ("out", m.name, st.index)))
    sites += [(o.expr, _TOP) for o in spec.outputs]
    sites += [(inv.expr, _TOP) for inv in spec.invariants]
    return sites


def plan_inlining(spec: ir.Spec, live: set[str]) -> dict[str, str]:
    """Pure locals (signals, valid()) to write out at their uses instead of computing up front.

    A local qualifies when all its uses sit in different cases of one machine's state switch:
    then each tick evaluates it at most once, and only in the state that needs it (the foot
    sensors are not summed in the actuators-velocity framework). Inlining one local moves its
    own uses into its sites, so the plan is iterated to a fixed point.
    """
    sig_by_name = {f"sig__{s.name}": s for s in spec.signals if s.name in live}
    inline: dict[str, str] = {}  # local -> the machine whose switch evaluates it
    sites = _use_sites(spec)
    while True:
        uses: dict[str, list[_Ctx]] = {}
        for name, sig in sig_by_name.items():
            if name not in inline:
                _visit(sig.expr, _TOP, inline, uses)
        for e, ctx in sites:
            _visit(e, ctx, inline, uses)
        grow = {name: ctxs[0][1] for name, ctxs in uses.items() if name not in inline and _exclusive(ctxs)}
        if not grow:
            return inline
        inline.update(grow)


def _visit(e: ir.Expr, ctx: _Ctx, inline: dict[str, str], uses: dict[str, list[_Ctx]]) -> None:
    """Record where `e` reads each pure local, looking through the ones already inlined."""
    for ref in _pure_refs(e):
        if isinstance(ref, ir.SignalRef):
            name = f"sig__{ref.signal.name}"
            if name in inline:
                _visit(ref.signal.expr, ctx, inline, uses)
                continue
        else:
            assert isinstance(ref, ir.Valid)
            name = f"ok__{ref.input.name}"
        uses.setdefault(name, []).append(ctx)


def _exclusive(ctxs: list[_Ctx]) -> bool:
    """All uses in the cases of one machine's switch (several in one case read the same pure
    value, which the compiler computes once)."""
    return bool(ctxs) and _TOP not in ctxs and len({c[:2] for c in ctxs}) == 1
