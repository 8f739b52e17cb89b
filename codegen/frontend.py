"""Spec file -> typed IR: parse, validate, resolve names, check types, units and causality.

Errors are collected per section where that is safe and raised together; each names the file,
line and column of the offending key or expression.
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from . import ir
from .errors import Loc, SpecError, SpecErrors
from .exprparse import Ast, Bool, Call, IfElse, Index, Name, Num, ParseError, Unary, parse_expr
from .exprparse import Binary as AstBinary
from .ir import Ty
from .units import DIMENSIONLESS, Unit, div, fmt, mul, parse_unit
from .yamlsrc import Map, Node, Scalar, Seq, load_yaml

FORMAT = 1
_IDENT = re.compile(r"^[a-z][a-z0-9_]*$")
# Names that would collide with C, Python or the expression language.
RESERVED = {
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else",
    "enum", "extern", "float", "for", "goto", "if", "inline", "int", "long", "register",
    "restrict", "return", "short", "signed", "sizeof", "static", "struct", "switch", "typedef",
    "union", "unsigned", "void", "volatile", "while", "bool", "true", "false", "and", "or",
    "not", "then", "in", "is", "def", "class", "from", "import", "pass", "lambda", "with",
    "yield", "assert", "del", "global", "nonlocal", "raise", "try", "except", "finally",
    "elif", "none", "self", "min", "max", "abs", "sum", "clamp", "prev", "lowpass", "valid",
    "settled", "peak", "crosses_up", "crosses_down", "rising", "falling", "inputs_valid",
    "np", "math", "state", "params", "inputs", "outputs",
}
TOP_KEYS = {
    "gaitspec", "name", "doc", "rate_hz", "real", "inputs", "params", "signals", "machines",
    "outputs", "invariants", "safety",
}

# A checked expression: its IR node and its unit (None for a bare numeric literal, whose unit
# adapts to the other operand, as in `force > 100`).
Typed = tuple[ir.Expr, Unit | None]


# ------------------------------------------------------------------ helpers over nodes


def _want_map(node: Node | None, what: str, loc: Loc) -> Map:
    if not isinstance(node, Map):
        raise SpecError(node.loc if node else loc, f"{what} must be a mapping")
    return node


def _check_keys(m: Map, allowed: set[str], what: str) -> None:
    for key, (k, _) in m.entries.items():
        if key not in allowed:
            raise SpecError(
                k.loc, f"unknown key '{key}' in {what} (expected one of: {', '.join(sorted(allowed))})"
            )


def _scalar(node: Node | None, what: str, loc: Loc) -> Scalar:
    if not isinstance(node, Scalar):
        raise SpecError(node.loc if node else loc, f"{what} must be a single value")
    return node


def _number(node: Node | None, what: str, loc: Loc) -> float:
    s = _scalar(node, what, loc)
    if isinstance(s.value, bool) or not isinstance(s.value, (int, float)):
        raise SpecError(s.loc, f"{what} must be a number, not '{s.value}'")
    v = float(s.value)
    if math.isnan(v):
        raise SpecError(s.loc, f"{what} must not be NaN")
    return v


def _text(node: Node | None, what: str, loc: Loc) -> str:
    s = _scalar(node, what, loc)
    if isinstance(s.value, bool):
        raise SpecError(s.loc, f"{what} must be text, but YAML reads this as a boolean: quote it")
    if s.value is None:
        raise SpecError(s.loc, f"{what} must be text")
    return str(s.value)


def _ident(name: str, loc: Loc, what: str) -> str:
    if not _IDENT.match(name):
        raise SpecError(loc, f"{what} '{name}' must be lower_case letters, digits and '_'")
    if name in RESERVED:
        raise SpecError(loc, f"{what} '{name}' is a reserved word")
    if "__" in name:
        raise SpecError(loc, f"{what} '{name}' must not contain '__' (reserved for generated names)")
    return name


def _unit(m: Map, loc: Loc) -> Unit:
    node = m.get("unit")
    if node is None:
        return DIMENSIONLESS
    text = _text(node, "unit", loc)
    try:
        return parse_unit(text)
    except ValueError as exc:
        raise SpecError(node.loc, f"bad unit '{text}': {exc}") from None


def _range(m: Map, loc: Loc, required: bool) -> tuple[float, float] | None:
    node = m.get("range")
    if node is None:
        if required:
            raise SpecError(loc, "missing 'range: [lo, hi]'")
        return None
    if not isinstance(node, Seq) or len(node.items) != 2:
        raise SpecError(node.loc, "range must be a list of two numbers [lo, hi]")
    lo = _number(node.items[0], "range lower bound", node.loc)
    hi = _number(node.items[1], "range upper bound", node.loc)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise SpecError(node.loc, "range bounds must be finite")
    if lo > hi:
        raise SpecError(node.loc, f"range lower bound {lo:g} is above the upper bound {hi:g}")
    return lo, hi


def _doc(m: Map) -> str:
    node = m.get("doc")
    return str(node.value) if isinstance(node, Scalar) and node.value is not None else ""


# ------------------------------------------------------------------ the checker


@dataclass
class _Scope:
    """What an expression may refer to, by where it appears."""

    where: str  # 'signal', 'guard', 'stateout', 'output', 'invariant', 'duration'
    signals: int  # signals[:signals] are visible
    outputs: int  # outputs[:outputs] are visible (output and invariant scopes)
    machine: str | None = None  # the machine whose guard or state output this is
    stateful: bool = False  # prev/lowpass allowed


class _Builder:
    def __init__(self, text: str, file: str, overrides: dict[str, str]) -> None:
        self.text = text
        self.file = file
        self.overrides = overrides
        self.inputs: dict[str, ir.Input] = {}
        self.params: dict[str, ir.Param] = {}
        self.signals: dict[str, ir.Signal] = {}
        self.machines: dict[str, ir.Machine] = {}
        self.outputs: dict[str, ir.Output] = {}
        self.prev_slots: dict[ir.Expr, int] = {}
        self.prev_types: list[Ty] = []
        self.lp_slots: dict[tuple[ir.Expr, str], int] = {}
        self.deps: dict[str, set[str]] = {}
        self.errors: list[SpecError] = []
        self.declared: dict[str, str] = {}  # signal and output names -> 'signal' / 'output'

    # -------------------------------------------------------------- driver

    def build(self) -> ir.Spec:
        root = load_yaml(self.text, self.file)
        top = _want_map(root, "the spec", Loc(self.file, 1, 1))
        _check_keys(top, TOP_KEYS, "the spec")
        vnode = top.get("gaitspec")
        if vnode is None:
            raise SpecError(top.loc, "missing version key 'gaitspec: 1' at the top")
        version = _number(vnode, "gaitspec version", top.loc)
        if version != FORMAT:
            raise SpecError(vnode.loc, f"unsupported spec format {version:g} (this gaitspec reads {FORMAT})")
        name_node = top.get("name")
        if name_node is None:
            raise SpecError(top.loc, "missing 'name'")
        name = _ident(_text(name_node, "name", top.loc), name_node.loc, "spec name")
        rate_node = top.get("rate_hz")
        if rate_node is None:
            raise SpecError(top.loc, "missing 'rate_hz'")
        self.rate = _number(rate_node, "rate_hz", top.loc)
        if not (0 < self.rate <= 100000) or not math.isfinite(self.rate):
            raise SpecError(rate_node.loc, "rate_hz must be in (0, 100000]")
        real = "float32"
        if (rnode := top.get("real")) is not None:
            real = _text(rnode, "real", top.loc)
            if real not in ("float32", "float64"):
                raise SpecError(rnode.loc, f"real must be float32 or float64, not '{real}'")

        self._collect(top, "inputs", self._input)
        self._collect(top, "params", self._param)
        self._apply_overrides()
        if self.errors:  # later sections would only repeat these as unknown names
            raise SpecErrors(self.errors)
        # Names declared further down, so that a too-early use gets a precise message.
        for section in ("signals", "outputs"):
            if isinstance(sec := top.get(section), Map):
                self.declared.update({n: section[:-1] for n in sec.entries})
        self._collect(top, "signals", self._signal)
        machines_node = top.get("machines")
        if machines_node is None:
            raise SpecError(top.loc, "missing 'machines': a spec needs at least one state machine")
        self._machines(_want_map(machines_node, "machines", top.loc))
        self._collect(top, "outputs", self._output)
        if not self.outputs:
            self.errors.append(SpecError(top.loc, "missing 'outputs': a spec needs at least one output"))
        invariants = self._invariants(top.get("invariants"))
        fault_bound, max_rate = self._safety(top.get("safety"), top.loc)
        if self.errors:
            raise SpecErrors(self.errors)

        digest = hashlib.sha256(self.text.encode())
        for k in sorted(self.overrides):
            digest.update(f"\n--set {k}={self.overrides[k]}".encode())
        return ir.Spec(
            name=name,
            file=self.file,
            source_hash=digest.hexdigest(),
            rate_hz=self.rate,
            real=real,
            inputs=list(self.inputs.values()),
            params=list(self.params.values()),
            signals=list(self.signals.values()),
            machines=self._step_order(),
            outputs=list(self.outputs.values()),
            invariants=invariants,
            prev_slots=self.prev_types,
            lowpass_slots=len(self.lp_slots),
            doc=_doc(top),
            fault_bound_ms=fault_bound,
            max_rate=max_rate,
        )

    def _collect(self, top: Map, key: str, fn: Callable[[str, Scalar, Node, int], None]) -> None:
        node = top.get(key)
        if node is None:
            return
        section = _want_map(node, key, top.loc)
        for i, (name, (k, v)) in enumerate(section.entries.items()):
            try:
                _ident(name, k.loc, key.rstrip("s"))
                self._unique(name, k.loc)
                fn(name, k, v, i)
            except SpecError as exc:
                self.errors.append(exc)

    def _unique(self, name: str, loc: Loc) -> None:
        for kind, table in (
            ("input", self.inputs), ("parameter", self.params), ("signal", self.signals),
            ("machine", self.machines), ("output", self.outputs),
        ):
            if name in table:
                first = table[name].loc  # type: ignore[attr-defined]
                raise SpecError(loc, f"'{name}' is already defined as a {kind} at line {first.line}")

    # -------------------------------------------------------------- declarations

    def _input(self, name: str, key: Scalar, node: Node, index: int) -> None:
        if name.endswith("_age_ms"):
            raise SpecError(key.loc, f"input name '{name}' ends in '_age_ms', which names the age of an input in traces and C")
        m = _want_map(node, f"input '{name}'", key.loc)
        _check_keys(m, {"type", "shape", "unit", "range", "fresh_ms", "doc"}, f"input '{name}'")
        kind = Ty.REAL
        if (t := m.get("type")) is not None:
            tname = _text(t, "type", m.loc)
            if tname not in ("real", "bool"):
                raise SpecError(t.loc, f"input type must be real or bool, not '{tname}'")
            kind = Ty.BOOL if tname == "bool" else Ty.REAL
        size: int | None = None
        if (sh := m.get("shape")) is not None:
            if not isinstance(sh, Seq) or len(sh.items) != 1:
                raise SpecError(sh.loc, "shape must be a one-element list such as [8]")
            n = _number(sh.items[0], "array length", sh.loc)
            if n != int(n) or not (1 <= n <= 256):
                raise SpecError(sh.items[0].loc, "array length must be an integer from 1 to 256")
            size = int(n)
        fresh = m.get("fresh_ms")
        if fresh is None:
            raise SpecError(key.loc, f"input '{name}' needs 'fresh_ms' (its freshness deadline)")
        fresh_ms = _number(fresh, "fresh_ms", m.loc)
        if not (0 <= fresh_ms <= 60000):
            raise SpecError(fresh.loc, "fresh_ms must be within [0, 60000]")
        rng = _range(m, key.loc, required=kind is Ty.REAL)
        if kind is Ty.BOOL and rng is not None:
            raise SpecError(m.key_loc("range"), "a bool input has no range")
        self.inputs[name] = ir.Input(
            name, index, kind, size, _unit(m, m.loc), rng[0] if rng else None,
            rng[1] if rng else None, fresh_ms, _doc(m), key.loc,
        )

    def _param(self, name: str, key: Scalar, node: Node, index: int) -> None:
        m = _want_map(node, f"parameter '{name}'", key.loc)
        _check_keys(m, {"type", "enum", "default", "range", "unit", "doc"}, f"parameter '{name}'")
        dnode = m.get("default")
        if dnode is None:
            raise SpecError(key.loc, f"parameter '{name}' needs a 'default'")
        if (en := m.get("enum")) is not None:
            if not isinstance(en, Seq) or len(en.items) < 2:
                raise SpecError(en.loc, "enum must list at least two members")
            members: list[str] = []
            for item in en.items:
                member = _text(item, "enum member", en.loc)
                if not _IDENT.match(member):
                    raise SpecError(item.loc, f"enum member '{member}' must be lower_case letters, digits and '_'")
                if member in members:
                    raise SpecError(item.loc, f"duplicate enum member '{member}'")
                members.append(member)
            default = _text(dnode, "default", m.loc)
            if default not in members:
                raise SpecError(dnode.loc, f"default '{default}' is not one of {members}")
            self.params[name] = ir.Param(
                name, index, Ty.ENUM, float(members.index(default)), 0, len(members) - 1,
                DIMENSIONLESS, tuple(members), _doc(m), key.loc,
            )
            return
        tnode = m.get("type")
        if tnode is not None and _text(tnode, "type", m.loc) == "bool":
            d = _scalar(dnode, "default", m.loc)
            if not isinstance(d.value, bool):
                raise SpecError(d.loc, "a bool parameter's default must be true or false")
            self.params[name] = ir.Param(
                name, index, Ty.BOOL, float(d.value), 0, 1, DIMENSIONLESS, (), _doc(m), key.loc
            )
            return
        if tnode is not None and _text(tnode, "type", m.loc) != "real":
            raise SpecError(tnode.loc, "parameter type must be real or bool (or give 'enum')")
        rng = _range(m, key.loc, required=True)
        assert rng is not None
        default_v = _number(dnode, "default", m.loc)
        if not (rng[0] <= default_v <= rng[1]):
            raise SpecError(dnode.loc, f"default {default_v:g} is outside the range [{rng[0]:g}, {rng[1]:g}]")
        self.params[name] = ir.Param(
            name, index, Ty.REAL, default_v, rng[0], rng[1], _unit(m, m.loc), (), _doc(m), key.loc
        )

    def _apply_overrides(self) -> None:
        for name, value in self.overrides.items():
            p = self.params.get(name)
            if p is None:
                raise SpecError(None, f"--set {name}: no such parameter (have: {', '.join(self.params)})")
            self.params[name] = _override(p, value)

    def _signal(self, name: str, key: Scalar, node: Node, index: int) -> None:
        doc = ""
        unit_decl: Unit | None = None
        if isinstance(node, Map):
            _check_keys(node, {"expr", "unit", "doc"}, f"signal '{name}'")
            expr_node = node.get("expr")
            if expr_node is None:
                raise SpecError(key.loc, f"signal '{name}' needs 'expr'")
            doc = _doc(node)
            if node.get("unit") is not None:
                unit_decl = _unit(node, node.loc)
        else:
            expr_node = node
        scope = _Scope("signal", signals=len(self.signals), outputs=0, stateful=True)
        e, u = self.expr(expr_node, scope, key.loc)
        unit = u if u is not None else (unit_decl or DIMENSIONLESS)
        if unit_decl is not None and e.ty is Ty.REAL and unit != unit_decl:
            raise SpecError(expr_node.loc, f"signal '{name}' is declared in {fmt(unit_decl)} but its expression is in {fmt(unit)}")
        if e.ty is Ty.ENUM:
            raise SpecError(expr_node.loc, "a signal cannot hold an enum value")
        self.signals[name] = ir.Signal(name, index, e.ty, unit, e, doc, key.loc)

    def _duration(self, node: Node, where: Loc) -> ir.Duration:
        """A time in ms: a literal or a real parameter with unit ms."""
        s = _scalar(node, "duration", where)
        if isinstance(s.value, (int, float)) and not isinstance(s.value, bool):
            v = float(s.value)
            if not (0 <= v <= 600000) or math.isnan(v):
                raise SpecError(s.loc, "durations must be within [0, 600000] ms")
            return ir.Duration(v, None, s.loc)
        if isinstance(s.value, str):
            p = self.params.get(s.value)
            if p is None:
                raise SpecError(s.loc, f"unknown parameter '{s.value}' (a duration is a number of ms or a parameter)")
            if p.kind is not Ty.REAL or p.unit != (("ms", 1),):
                raise SpecError(s.loc, f"parameter '{p.name}' used as a duration must be real with unit ms")
            if p.lo < 0:
                raise SpecError(s.loc, f"parameter '{p.name}' used as a duration must have a range >= 0")
            return ir.Duration(None, p, s.loc)
        raise SpecError(s.loc, "a duration is a number of ms or the name of a parameter in ms")

    def _machines(self, section: Map) -> None:
        # Pass 1: names and states, so that guards may refer to any machine.
        shells: list[tuple[str, Scalar, Map]] = []
        for i, (name, (k, v)) in enumerate(section.entries.items()):
            try:
                _ident(name, k.loc, "machine")
                self._unique(name, k.loc)
                m = _want_map(v, f"machine '{name}'", k.loc)
                _check_keys(m, {"initial", "states", "transitions", "out", "doc"}, f"machine '{name}'")
                states = self._states(name, m, k.loc)
                init_node = m.get("initial")
                if init_node is None:
                    raise SpecError(k.loc, f"machine '{name}' has no 'initial' state")
                init = _text(init_node, "initial", m.loc)
                names = [s.name for s in states]
                if init not in names:
                    raise SpecError(init_node.loc, f"initial state '{init}' is not one of the states of '{name}': {names}")
                self.machines[name] = ir.Machine(
                    name, i, states, names.index(init), [], {}, _doc(m), k.loc
                )
                self.deps[name] = set()
                shells.append((name, k, m))
            except SpecError as exc:
                self.errors.append(exc)
        # Pass 2: state outputs and transitions.
        for name, _k, m in shells:
            try:
                self._machine_body(self.machines[name], m)
            except SpecError as exc:
                self.errors.append(exc)

    def _states(self, machine: str, m: Map, loc: Loc) -> list[ir.State]:
        node = m.get("states")
        if node is None:
            raise SpecError(loc, f"machine '{machine}' has no 'states'")
        out: list[ir.State] = []
        seen: dict[str, Loc] = {}
        if isinstance(node, Seq):
            items = [(_text(it, "state name", node.loc), it.loc) for it in node.items]
        elif isinstance(node, Map):
            items = [(n, k.loc) for n, (k, _) in node.entries.items()]
        else:
            raise SpecError(node.loc, "states must be a list of names or a mapping of name to details")
        for n, sloc in items:
            _ident(n, sloc, "state")
            if n in seen:
                raise SpecError(sloc, f"duplicate state '{n}' (first at line {seen[n].line})")
            seen[n] = sloc
            out.append(ir.State(n, len(out), {}, None, "", sloc))
        if len(out) < 1:
            raise SpecError(node.loc, "a machine needs at least one state")
        return out

    def _machine_body(self, mach: ir.Machine, m: Map) -> None:
        details = {s.name: None for s in mach.states}
        snode = m.get("states")
        if isinstance(snode, Map):
            details = {n: v for n, (_, v) in snode.entries.items()}  # type: ignore[misc]
        scope = _Scope("stateout", signals=len(self.signals), outputs=0, machine=mach.name)
        defaults: dict[str, Typed] = {}
        if (onode := m.get("out")) is not None:
            om = _want_map(onode, "out", m.loc)
            for key, (k, v) in om.entries.items():
                _ident(key, k.loc, "output key")
                defaults[key] = self.real_expr(v, scope, k.loc)
        keys: dict[str, Unit | None] = {k: u for k, (_, u) in defaults.items()}
        per_state: list[dict[str, Typed]] = []
        for st in mach.states:
            d = details.get(st.name)
            outs: dict[str, Typed] = {}
            if d is not None and not (isinstance(d, Scalar) and d.value is None):
                dm = _want_map(d, f"state '{st.name}'", st.loc)
                _check_keys(dm, {"out", "min_ms", "doc"}, f"state '{st.name}'")
                st.doc = _doc(dm)
                if (mn := dm.get("min_ms")) is not None:
                    st.min_ms = self._duration(mn, dm.loc)
                if (so := dm.get("out")) is not None:
                    sm = _want_map(so, "out", dm.loc)
                    for key, (k, v) in sm.entries.items():
                        _ident(key, k.loc, "output key")
                        outs[key] = self.real_expr(v, scope, k.loc)
                        keys.setdefault(key, None)
            per_state.append(outs)
        # Every state defines every key, directly or through the machine's 'out' defaults.
        for st, outs in zip(mach.states, per_state, strict=True):
            for key in keys:
                if key not in outs:
                    if key not in defaults:
                        raise SpecError(st.loc, f"state '{st.name}' gives no value for output key '{key}' and machine '{mach.name}' has no default for it under 'out'")
                    outs[key] = defaults[key]
            for key, (e, u) in outs.items():
                prior = keys.get(key)
                if u is not None and prior is not None and prior != u:
                    raise SpecError(e.loc, f"output key '{key}' is in {fmt(u)} here but {fmt(prior)} in another state")
                if u is not None:
                    keys[key] = u
            st.outs = {k: e for k, (e, _) in outs.items()}
        mach.out_units = {k: (u if u is not None else DIMENSIONLESS) for k, u in keys.items()}
        self._transitions(mach, m)

    def _transitions(self, mach: ir.Machine, m: Map) -> None:
        node = m.get("transitions")
        if node is None:
            if len(mach.states) > 1:
                raise SpecError(m.loc, f"machine '{mach.name}' has several states but no 'transitions'")
            return
        if not isinstance(node, Seq):
            raise SpecError(node.loc, "transitions must be a list")
        names = [s.name for s in mach.states]
        order = 0
        for item in node.items:
            tm = _want_map(item, "a transition", node.loc)
            _check_keys(tm, {"from", "to", "when", "priority", "after_ms", "urgent", "except", "doc"}, "a transition")
            to_node = tm.get("to")
            if to_node is None:
                raise SpecError(tm.loc, "transition needs 'to'")
            dst = _text(to_node, "to", tm.loc)
            if dst not in names:
                raise SpecError(to_node.loc, f"unknown state '{dst}' in machine '{mach.name}' (states: {', '.join(names)})")
            src_node = tm.get("from")
            if src_node is None:
                raise SpecError(tm.loc, "transition needs 'from' (a state, a list of states, or \"*\")")
            srcs = self._sources(src_node, tm, names, dst, mach.name)
            when = tm.get("when")
            if when is None:
                raise SpecError(tm.loc, "transition needs 'when' (its guard)")
            scope = _Scope("guard", signals=len(self.signals), outputs=0, machine=mach.name)
            guard = self.bool_expr(when, scope, tm.loc)
            text = str(when.value) if isinstance(when, Scalar) else ""
            prio = 1
            if (p := tm.get("priority")) is not None:
                pv = _number(p, "priority", tm.loc)
                if pv != int(pv) or not (0 <= pv <= 255):
                    raise SpecError(p.loc, "priority must be an integer from 0 (first) to 255")
                prio = int(pv)
            after = self._duration(a, tm.loc) if (a := tm.get("after_ms")) is not None else None
            urgent = False
            if (u := tm.get("urgent")) is not None:
                us = _scalar(u, "urgent", tm.loc)
                if not isinstance(us.value, bool):
                    raise SpecError(us.loc, "urgent must be true or false")
                urgent = us.value
            for src in srcs:
                st = mach.states[src]
                wait = after
                if wait is None and st.min_ms is not None and not urgent:
                    wait = st.min_ms
                mach.transitions.append(
                    ir.Transition(src, names.index(dst), guard, prio, order, wait, text, tm.loc)
                )
                order += 1

    def _sources(self, node: Node, tm: Map, names: list[str], dst: str, mname: str) -> list[int]:
        def one(n: Node) -> int:
            s = _text(n, "state", tm.loc)
            if s not in names:
                raise SpecError(n.loc, f"unknown state '{s}' in machine '{mname}' (states: {', '.join(names)})")
            return names.index(s)

        excluded: set[int] = set()
        if (ex := tm.get("except")) is not None:
            items = ex.items if isinstance(ex, Seq) else [ex]
            excluded = {one(i) for i in items}
        if isinstance(node, Scalar) and node.value == "*":
            return [i for i, n in enumerate(names) if n != dst and i not in excluded]
        if tm.get("except") is not None:
            raise SpecError(tm.key_loc("except"), "'except' only goes with from: \"*\"")
        if isinstance(node, Seq):
            out = [one(i) for i in node.items]
            if len(set(out)) != len(out):
                raise SpecError(node.loc, "a state is listed twice in 'from'")
            return out
        return [one(node)]

    def _output(self, name: str, key: Scalar, node: Node, index: int) -> None:
        m = _want_map(node, f"output '{name}'", key.loc)
        _check_keys(m, {"expr", "unit", "range", "safe", "ramp", "doc"}, f"output '{name}'")
        enode = m.get("expr")
        if enode is None:
            raise SpecError(key.loc, f"output '{name}' needs 'expr'")
        scope = _Scope("output", signals=len(self.signals), outputs=len(self.outputs))
        e, u = self.real_expr(enode, scope, key.loc)
        declared = _unit(m, m.loc)
        if u is not None and u != declared:
            raise SpecError(self._start(enode), f"output '{name}' is declared in {fmt(declared)} but its expression is in {fmt(u)}")
        rng = _range(m, key.loc, required=True)
        assert rng is not None
        safe = 0.0 if rng[0] <= 0.0 <= rng[1] else rng[0]
        if (sn := m.get("safe")) is not None:
            safe = _number(sn, "safe", m.loc)
            if not (rng[0] <= safe <= rng[1]):
                raise SpecError(sn.loc, f"safe value {safe:g} is outside the range [{rng[0]:g}, {rng[1]:g}]")
        ramp = None
        slot = -1
        if (rn := m.get("ramp")) is not None:
            ramp = self._ramp(rn, m.loc)
            slot = sum(1 for o in self.outputs.values() if o.ramp)
        self.outputs[name] = ir.Output(name, index, e, declared, rng[0], rng[1], safe, ramp, slot, _doc(m), key.loc)

    def _ramp(self, node: Node, loc: Loc) -> ir.Ramp:
        rm = _want_map(node, "ramp", loc)
        _check_keys(rm, {"shape", "on_ms", "off_ms"}, "ramp")
        snode = rm.get("shape")
        if snode is None:
            raise SpecError(rm.loc, f"ramp needs 'shape' ({', '.join(ir.SHAPES)} or an enum parameter of them)")
        shape = _text(snode, "shape", rm.loc)
        shape_param = None
        lit: str | None = shape
        if shape not in ir.SHAPES:
            p = self.params.get(shape)
            if p is None:
                raise SpecError(snode.loc, f"unknown ramp shape '{shape}' (expected {', '.join(ir.SHAPES)} or an enum parameter)")
            if p.kind is not Ty.ENUM or any(mm not in ir.SHAPES for mm in p.members):
                raise SpecError(snode.loc, f"parameter '{shape}' chooses a ramp shape, so it must be an enum of {', '.join(ir.SHAPES)}")
            shape_param, lit = p, None
        on = rm.get("on_ms")
        off = rm.get("off_ms")
        if on is None or off is None:
            raise SpecError(rm.loc, "ramp needs both 'on_ms' and 'off_ms'")
        return ir.Ramp(lit, shape_param, self._duration(on, rm.loc), self._duration(off, rm.loc), rm.loc)

    def _invariants(self, node: Node | None) -> list[ir.Invariant]:
        if node is None:
            return []
        if not isinstance(node, Seq):
            self.errors.append(SpecError(node.loc, "invariants must be a list"))
            return []
        out: list[ir.Invariant] = []
        scope = _Scope("invariant", signals=len(self.signals), outputs=len(self.outputs))
        for i, item in enumerate(node.items):
            try:
                name = f"inv{i + 1}"
                enode: Node = item
                if isinstance(item, Map):
                    _check_keys(item, {"name", "expr"}, "an invariant")
                    if (nn := item.get("name")) is not None:
                        name = _ident(_text(nn, "name", item.loc), nn.loc, "invariant name")
                    en = item.get("expr")
                    if en is None:
                        raise SpecError(item.loc, "invariant needs 'expr'")
                    enode = en
                e = self.bool_expr(enode, scope, item.loc)
                text = str(enode.value) if isinstance(enode, Scalar) else ""
                out.append(ir.Invariant(name, e, text, enode.loc))
            except SpecError as exc:
                self.errors.append(exc)
        return out

    def _safety(self, node: Node | None, loc: Loc) -> tuple[float | None, dict[str, float]]:
        if node is None:
            return None, {}
        m = _want_map(node, "safety", loc)
        _check_keys(m, {"fault_bound_ms", "max_rate"}, "safety")
        bound = None
        if (b := m.get("fault_bound_ms")) is not None:
            bound = _number(b, "fault_bound_ms", m.loc)
        rates: dict[str, float] = {}
        if (r := m.get("max_rate")) is not None:
            rm = _want_map(r, "max_rate", m.loc)
            for name, (k, v) in rm.entries.items():
                if name not in self.outputs:
                    raise SpecError(k.loc, f"max_rate names unknown output '{name}'")
                rates[name] = _number(v, "max_rate", rm.loc)
        return bound, rates

    def _step_order(self) -> list[ir.Machine]:
        """Machines in dependency order (a machine reads the states of those before it)."""
        decl = list(self.machines)
        done: list[str] = []
        visiting: list[str] = []

        def visit(n: str) -> None:
            if n in done:
                return
            if n in visiting:
                cycle = [*visiting[visiting.index(n):], n]
                raise SpecError(self.machines[n].loc, "causality cycle between machines: " + " -> ".join(cycle))
            visiting.append(n)
            for d in sorted(self.deps[n], key=decl.index):
                visit(d)
            visiting.pop()
            done.append(n)

        for n in decl:
            visit(n)
        ordered = [self.machines[n] for n in done]
        for i, mach in enumerate(ordered):
            mach.index = i
        return ordered

    # -------------------------------------------------------------- expressions

    def _parse(self, node: Node, where: Loc) -> tuple[Ast, Callable[[int], Loc]]:
        s = _scalar(node, "an expression", where)
        if isinstance(s.value, bool):
            text = "true" if s.value else "false"
        elif s.value is None:
            raise SpecError(s.loc, "empty expression")
        else:
            text = str(s.value)

        def at(offset: int) -> Loc:
            return s.loc if s.text_offset is None else s.loc.shifted(s.text_offset + offset)

        try:
            return parse_expr(text), at
        except ParseError as exc:
            raise SpecError(at(exc.offset), f"syntax error in expression: {exc.message}") from None

    def expr(self, node: Node, scope: _Scope, where: Loc) -> Typed:
        ast, at = self._parse(node, where)
        return _Checker(self, scope, at).check(ast)

    @staticmethod
    def _start(node: Node) -> Loc:
        """Where the text of an expression starts (after an opening quote)."""
        if isinstance(node, Scalar) and node.text_offset:
            return node.loc.shifted(node.text_offset)
        return node.loc

    def real_expr(self, node: Node, scope: _Scope, where: Loc) -> Typed:
        e, u = self.expr(node, scope, where)
        if e.ty is not Ty.REAL:
            raise SpecError(self._start(node), f"expected a number here, but the expression is {e.ty.value}")
        return e, u

    def bool_expr(self, node: Node, scope: _Scope, where: Loc) -> ir.Expr:
        e, _ = self.expr(node, scope, where)
        if e.ty is not Ty.BOOL:
            raise SpecError(self._start(node), f"expected a condition (bool) here, but the expression is {e.ty.value}")
        return e

    def prev_slot(self, arg: ir.Expr) -> int:
        if arg not in self.prev_slots:
            self.prev_slots[arg] = len(self.prev_slots)
            self.prev_types.append(arg.ty)
        return self.prev_slots[arg]

    def lp_slot(self, arg: ir.Expr, key: str) -> int:
        return self.lp_slots.setdefault((arg, key), len(self.lp_slots))


def _override(p: ir.Param, value: str) -> ir.Param:
    from dataclasses import replace

    where = f"--set {p.name}={value}"
    if p.kind is Ty.ENUM:
        if value not in p.members:
            raise SpecError(None, f"{where}: expected one of {', '.join(p.members)}")
        return replace(p, default=float(p.members.index(value)))
    if p.kind is Ty.BOOL:
        if value.lower() not in ("true", "false", "1", "0"):
            raise SpecError(None, f"{where}: expected true or false")
        return replace(p, default=1.0 if value.lower() in ("true", "1") else 0.0)
    try:
        v = float(value)
    except ValueError:
        raise SpecError(None, f"{where}: not a number") from None
    if not (p.lo <= v <= p.hi):
        raise SpecError(None, f"{where}: outside the range [{p.lo:g}, {p.hi:g}]")
    return replace(p, default=v)


_ARITY = {
    "min": (2, 99), "max": (2, 99), "clamp": (3, 3), "abs": (1, 1), "sum": (1, 1),
    "prev": (1, 1), "lowpass": (2, 2), "crosses_up": (2, 2), "crosses_down": (2, 2),
    "peak": (2, 2), "rising": (1, 1), "falling": (1, 1), "valid": (1, 99), "settled": (1, 1),
}
_STATEFUL = {"prev", "lowpass", "crosses_up", "crosses_down", "peak", "rising", "falling"}


class _Checker:
    """Type, unit and scope checking of one expression's syntax tree."""

    def __init__(self, b: _Builder, scope: _Scope, at: Callable[[int], Loc]) -> None:
        self.b = b
        self.scope = scope
        self.at = at

    def err(self, node: Ast, msg: str) -> SpecError:
        return SpecError(self.at(node.pos), msg)

    def check(self, node: Ast) -> Typed:
        loc = self.at(node.pos)
        if isinstance(node, Num):
            return ir.Const(Ty.REAL, loc, node.value), None
        if isinstance(node, Bool):
            return ir.Const(Ty.BOOL, loc, 1.0 if node.value else 0.0), None
        if isinstance(node, Name):
            return self.name(node)
        if isinstance(node, Index):
            return self.index(node)
        if isinstance(node, Unary):
            arg, u = self.check(node.arg)
            if node.op == "not":
                self.want(node.arg, arg, Ty.BOOL, "'not'")
                return ir.Unary(Ty.BOOL, loc, "not", arg), None
            self.want(node.arg, arg, Ty.REAL, "'-'")
            if isinstance(arg, ir.Const):
                return ir.Const(Ty.REAL, loc, -arg.value), u
            return ir.Unary(Ty.REAL, loc, "neg", arg), u
        if isinstance(node, AstBinary):
            return self.binary(node)
        if isinstance(node, IfElse):
            c, _ = self.check(node.cond)
            self.want(node.cond, c, Ty.BOOL, "an if condition")
            t, tu = self.check(node.then)
            o, ou = self.check(node.other)
            if t.ty is not o.ty:
                raise self.err(node, f"the two branches of 'if' differ in type ({t.ty.value} and {o.ty.value})")
            if t.ty is Ty.ENUM:
                raise self.err(node, "'if' cannot choose between enum values")
            return ir.Cond(t.ty, loc, c, t, o), self.same_unit(node, tu, ou, "the branches of 'if'")
        if isinstance(node, Call):
            return self.call(node)
        raise self.err(node, "unsupported expression")

    def want(self, node: Ast, e: ir.Expr, ty: Ty, what: str) -> None:
        if e.ty is not ty:
            raise self.err(node, f"{what} needs a {'number' if ty is Ty.REAL else 'condition'}, but got {e.ty.value}")

    def same_unit(self, node: Ast, a: Unit | None, b: Unit | None, what: str) -> Unit | None:
        if a is not None and b is not None and a != b:
            raise self.err(node, f"unit mismatch in {what}: {fmt(a)} vs {fmt(b)}")
        return a if a is not None else b

    # names -----------------------------------------------------------

    def name(self, node: Name) -> Typed:
        b, sc, loc = self.b, self.scope, self.at(node.pos)
        n = node.name
        if node.attr is not None:
            return self.dotted(node)
        if n == "inputs_valid":
            return self.all_valid(loc), None
        if n in b.inputs:
            inp = b.inputs[n]
            if inp.size is not None:
                raise self.err(node, f"'{n}' is an array of {inp.size}: index it ({n}[0]) or sum a slice (sum({n}[0:{inp.size}]))")
            return ir.InputElem(inp.kind, loc, inp, None), inp.unit
        if n in b.params:
            p = b.params[n]
            if p.kind is Ty.ENUM:
                raise self.err(node, f"enum parameter '{n}' can only be compared with one of its members ({', '.join(p.members)})")
            return ir.ParamRef(p.kind, loc, p), p.unit
        if n in b.signals:
            s = b.signals[n]
            if s.index >= sc.signals:
                raise self.err(node, f"signal '{n}' is defined later: a signal may only use those above it")
            return ir.SignalRef(s.ty, loc, s), s.unit
        if n in b.outputs:
            o = b.outputs[n]
            if sc.where not in ("output", "invariant"):
                raise self.err(node, f"output '{n}' is computed after the machines step: only outputs and invariants may read it")
            if o.index >= sc.outputs:
                raise self.err(node, f"output '{n}' is defined later: an output may only use those above it")
            return ir.OutputRef(Ty.REAL, loc, o), o.unit
        if n in b.machines:
            raise self.err(node, f"'{n}' is a machine: write {n}.<state> or {n}.<output key>")
        kind = b.declared.get(n)
        if kind == "signal":
            raise self.err(node, f"signal '{n}' is defined later: a signal may only use those above it")
        if kind == "output":
            if sc.where in ("output", "invariant"):
                raise self.err(node, f"output '{n}' is defined later: an output may only use those above it")
            raise self.err(node, f"output '{n}' is computed after the machines step: only outputs and invariants may read it")
        raise self.err(node, f"unknown name '{n}'")

    def all_valid(self, loc: Loc) -> ir.Expr:
        checks: list[ir.Expr] = [ir.Valid(Ty.BOOL, loc, i) for i in self.b.inputs.values()]
        if not checks:
            return ir.Const(Ty.BOOL, loc, 1.0)
        out = checks[0]
        for c in checks[1:]:
            out = ir.Binary(Ty.BOOL, loc, "and", out, c)
        return out

    def dotted(self, node: Name) -> Typed:
        b, sc, loc = self.b, self.scope, self.at(node.pos)
        mach = b.machines.get(node.name)
        if mach is None:
            raise self.err(node, f"unknown machine '{node.name}'")
        if sc.where == "signal":
            raise self.err(node, f"signals are computed before the machines step, so they cannot read '{node.name}'")
        if sc.machine is not None and sc.machine != mach.name:
            b.deps[sc.machine].add(mach.name)
        attr = node.attr
        assert attr is not None
        for st in mach.states:
            if st.name == attr:
                return ir.InState(Ty.BOOL, loc, mach, st.index), None
        is_key = attr in mach.out_units or attr in _state_out_keys(mach)
        if is_key and sc.machine == mach.name:
            raise self.err(node, f"'{node.name}.{attr}' is the value in the state after this machine's transition: "
                                 "its own guards and state outputs cannot read it")
        if is_key:
            return ir.StateOut(Ty.REAL, loc, mach, attr), mach.out_units.get(attr, DIMENSIONLESS)
        names = [s.name for s in mach.states] + list(mach.out_units)
        raise self.err(node, f"'{attr}' is neither a state nor an output key of machine '{mach.name}' (has: {', '.join(names)})")

    def index(self, node: Index) -> Typed:
        base = node.base
        if not isinstance(base, Name) or base.attr is not None or base.name not in self.b.inputs:
            raise self.err(node, "only array inputs can be indexed")
        inp = self.b.inputs[base.name]
        if inp.size is None:
            raise self.err(node, f"input '{inp.name}' is a scalar and cannot be indexed")
        if node.hi is not None:
            raise self.err(node, f"a slice of '{inp.name}' is only allowed inside sum()")
        if node.lo >= inp.size:
            raise self.err(node, f"index {node.lo} is out of bounds for '{inp.name}' of shape [{inp.size}]")
        return ir.InputElem(inp.kind, self.at(node.pos), inp, node.lo), inp.unit

    # operators -------------------------------------------------------

    def binary(self, node: AstBinary) -> Typed:
        loc = self.at(node.pos)
        op = node.op
        if op in ("==", "!=") and (enum := self.enum_compare(node)) is not None:
            return enum, None
        left, lu = self.check(node.left)
        right, ru = self.check(node.right)
        if op in ("and", "or", "->"):
            self.want(node.left, left, Ty.BOOL, f"'{op}'")
            self.want(node.right, right, Ty.BOOL, f"'{op}'")
            if op == "->":
                return ir.Binary(Ty.BOOL, loc, "or", ir.Unary(Ty.BOOL, loc, "not", left), right), None
            return ir.Binary(Ty.BOOL, loc, op, left, right), None
        if op in ("<", "<=", ">", ">=", "==", "!="):
            if left.ty is Ty.BOOL and right.ty is Ty.BOOL and op in ("==", "!="):
                return ir.Binary(Ty.BOOL, loc, op, left, right), None
            self.want(node.left, left, Ty.REAL, f"comparison '{op}'")
            self.want(node.right, right, Ty.REAL, f"comparison '{op}'")
            self.same_unit(node, lu, ru, f"comparison '{op}'")
            return ir.Binary(Ty.BOOL, loc, op, left, right), None
        self.want(node.left, left, Ty.REAL, f"'{op}'")
        self.want(node.right, right, Ty.REAL, f"'{op}'")
        if op in ("+", "-"):
            unit = self.same_unit(node, lu, ru, f"'{op}'")
        elif lu is None and ru is None:
            unit = None
        elif op == "*":
            unit = mul(lu or DIMENSIONLESS, ru or DIMENSIONLESS)
        else:
            unit = div(lu or DIMENSIONLESS, ru or DIMENSIONLESS)
        if op == "/" and isinstance(right, ir.Const) and right.value == 0:
            raise self.err(node.right, "division by the constant zero")
        return ir.Binary(Ty.REAL, loc, op, left, right), unit

    def enum_compare(self, node: AstBinary) -> ir.Expr | None:
        sides = (node.left, node.right)
        for this, other in (sides, sides[::-1]):
            if isinstance(this, Name) and this.attr is None and this.name in self.b.params:
                p = self.b.params[this.name]
                if p.kind is not Ty.ENUM:
                    continue
                if not isinstance(other, Name) or other.attr is not None or other.name not in p.members:
                    raise self.err(other, f"compare enum parameter '{p.name}' with one of its members: {', '.join(p.members)}")
                e: ir.Expr = ir.EnumIs(Ty.BOOL, self.at(node.pos), p, p.members.index(other.name))
                if node.op == "!=":
                    e = ir.Unary(Ty.BOOL, self.at(node.pos), "not", e)
                return e
        return None

    # calls -----------------------------------------------------------

    def call(self, node: Call) -> Typed:
        f = node.func
        loc = self.at(node.pos)
        if f not in _ARITY:
            raise self.err(node, f"unknown function '{f}' (have: {', '.join(sorted(_ARITY))})")
        lo, hi = _ARITY[f]
        if not (lo <= len(node.args) <= hi):
            want = str(lo) if lo == hi else f"{lo} or more"
            raise self.err(node, f"{f}() takes {want} arguments, got {len(node.args)}")
        if f in _STATEFUL and not self.scope.stateful:
            raise self.err(node, f"{f}() keeps state between ticks and is only allowed in signals: define a signal for it")
        if f == "sum":
            return self.sum(node)
        if f == "valid":
            return self.valid(node), None
        if f == "settled":
            return self.settled(node), None
        args = [self.check(a) for a in node.args]
        if f in ("rising", "falling"):
            (a, _), = args
            self.want(node.args[0], a, Ty.BOOL, f"{f}()")
            p = self.prev(a, loc)
            if f == "rising":
                return ir.Binary(Ty.BOOL, loc, "and", a, ir.Unary(Ty.BOOL, loc, "not", p)), None
            return ir.Binary(Ty.BOOL, loc, "and", ir.Unary(Ty.BOOL, loc, "not", a), p), None
        if f == "prev":
            (a, u), = args
            if a.ty is Ty.ENUM:
                raise self.err(node, "prev() of an enum value")
            return self.prev(a, loc), u
        for (e, _), an in zip(args, node.args, strict=True):
            self.want(an, e, Ty.REAL, f"{f}()")
        if f == "abs":
            (a, u), = args
            return ir.Unary(Ty.REAL, loc, "abs", a), u
        if f in ("min", "max"):
            unit = args[0][1]
            out = args[0][0]
            for (e, u), an in zip(args[1:], node.args[1:], strict=True):
                unit = self.same_unit(an, unit, u, f"{f}()")
                out = ir.Binary(Ty.REAL, loc, f, out, e)
            return out, unit
        if f == "clamp":
            (x, xu), (a, au), (c, cu) = args
            unit = self.same_unit(node, self.same_unit(node, xu, au, "clamp()"), cu, "clamp()")
            return ir.Clamp(Ty.REAL, loc, x, a, c), unit
        if f == "lowpass":
            (x, xu), _ = args
            tau = self._tau(node.args[1])
            slot = self.b.lp_slot(x, tau.key)
            return ir.LowPass(Ty.REAL, loc, slot, x, ir.Alpha(tau)), xu
        # crossing and peak detectors, expanded to prev()
        (x, xu), (level, lu) = args
        self.same_unit(node, xu, lu, f"{f}()")
        px = self.prev(x, loc)

        def b2(op: str, a: ir.Expr, c: ir.Expr) -> ir.Expr:
            return ir.Binary(Ty.BOOL, loc, op, a, c)

        if f == "crosses_up":
            return b2("and", b2("<", px, level), b2(">=", x, level)), None
        if f == "crosses_down":
            return b2("and", b2(">", px, level), b2("<=", x, level)), None
        # peak: the previous sample was a local maximum at least `level` high
        ppx = self.prev(px, loc)
        return b2("and", b2("and", b2(">=", px, level), b2(">", px, ppx)), b2("<=", x, px)), None

    def prev(self, arg: ir.Expr, loc: Loc) -> ir.Expr:
        return ir.Prev(arg.ty, loc, self.b.prev_slot(arg), arg)

    def _tau(self, node: Ast) -> ir.Duration:
        loc = self.at(node.pos)
        if isinstance(node, Num):
            return ir.Duration(node.value, None, loc)
        if isinstance(node, Name) and node.attr is None and node.name in self.b.params:
            p = self.b.params[node.name]
            if p.kind is Ty.REAL and p.unit == (("ms", 1),) and p.lo >= 0:
                return ir.Duration(None, p, loc)
        raise self.err(node, "the time constant of lowpass() must be a number of ms or a parameter in ms with range >= 0")

    def sum(self, node: Call) -> Typed:
        arg = node.args[0]
        loc = self.at(node.pos)
        if isinstance(arg, Name) and arg.attr is None and arg.name in self.b.inputs:
            inp = self.b.inputs[arg.name]
            lo, hi = 0, inp.size
        elif isinstance(arg, Index) and isinstance(arg.base, Name) and arg.base.name in self.b.inputs:
            inp = self.b.inputs[arg.base.name]
            lo, hi = arg.lo, (arg.hi if arg.hi is not None else arg.lo + 1)
        else:
            raise self.err(arg, "sum() takes an array input or a slice of one, such as sum(fsr_l[0:4])")
        if inp.size is None:
            raise self.err(arg, f"sum() needs an array, but '{inp.name}' is a scalar")
        if inp.kind is not Ty.REAL:
            raise self.err(arg, "sum() needs a real array")
        assert hi is not None
        if not (0 <= lo < hi <= inp.size):
            raise self.err(arg, f"slice [{lo}:{hi}] is out of bounds or empty for '{inp.name}' of shape [{inp.size}]")
        out: ir.Expr = ir.InputElem(Ty.REAL, loc, inp, lo)
        for k in range(lo + 1, hi):
            out = ir.Binary(Ty.REAL, loc, "+", out, ir.InputElem(Ty.REAL, loc, inp, k))
        return out, inp.unit

    def valid(self, node: Call) -> ir.Expr:
        loc = self.at(node.pos)
        out: ir.Expr | None = None
        for a in node.args:
            if not isinstance(a, Name) or a.attr is not None or a.name not in self.b.inputs:
                raise self.err(a, "valid() takes input names")
            v = ir.Valid(Ty.BOOL, loc, self.b.inputs[a.name])
            out = v if out is None else ir.Binary(Ty.BOOL, loc, "and", out, v)
        assert out is not None
        return out

    def settled(self, node: Call) -> ir.Expr:
        a = node.args[0]
        if not isinstance(a, Name) or a.attr is not None or a.name not in self.b.outputs:
            raise self.err(a, "settled() takes the name of a ramped output")
        o = self.b.outputs[a.name]
        if o.ramp is None:
            raise self.err(a, f"output '{o.name}' has no ramp, so settled() does not apply")
        if self.scope.where not in ("output", "invariant") or (self.scope.where == "output" and o.index >= self.scope.outputs):
            raise self.err(a, f"settled({o.name}) is only known after output '{o.name}' is computed")
        return ir.Settled(Ty.BOOL, self.at(node.pos), o)


def _state_out_keys(m: ir.Machine) -> set[str]:
    keys: set[str] = set()
    for s in m.states:
        keys |= set(s.outs)
    return keys


def parse_overrides(pairs: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for pair in pairs:
        if "=" not in pair:
            raise SpecError(None, f"--set {pair}: expected NAME=VALUE")
        k, v = pair.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def load_spec(path: str | Path, overrides: dict[str, str] | None = None) -> ir.Spec:
    """Read and check a spec file. Raises SpecError or SpecErrors."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(None, f"{path}: cannot read the spec: {exc}") from None
    return _Builder(text, str(path), overrides or {}).build()


def parse_spec(text: str, file: str = "<spec>", overrides: dict[str, str] | None = None) -> ir.Spec:
    return _Builder(text, file, overrides or {}).build()
