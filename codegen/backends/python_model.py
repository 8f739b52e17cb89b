"""IR -> a readable Python reference model.

The generated module needs only numpy. In float32 mode every value is a numpy.float32 scalar,
so each operation rounds exactly as C's float arithmetic does (with FP contraction off); in
float64 mode numpy.float64 plays the part of C's double. Operations are emitted in the same
order and association as the C backend.
"""

from __future__ import annotations

import math

from .. import GENERATOR_FORMAT, ir
from ..ir import Ty
from ..semantics import (
    PI,
    SIN_COEFFS,
    const_name,
    live_held,
    live_signals,
    live_slots,
    lowpass_alpha,
    ms_to_ticks,
    real_repr,
    round_real,
    shape_members,
    signal_stateful,
    timed,
)
from .reserved import check_python_names

_CMP = {"<", "<=", ">", ">=", "==", "!="}
# Python precedence, higher binds tighter.
_IF, _OR, _AND, _NOT, _CMP_P, _ADD, _MUL, _NEG, _ATOM = 1, 2, 3, 4, 5, 7, 8, 9, 11
_PREC = {"or": _OR, "and": _AND, "+": _ADD, "-": _ADD, "*": _MUL, "/": _MUL, **{op: _CMP_P for op in _CMP}}


def _safe_text(text: str) -> str:
    """A spec path made safe in a generated docstring or comment: one line, no closing quotes."""
    return " ".join(text.replace("\\", "/").replace('"', "'").split())


class _Emitter:
    def __init__(self, spec: ir.Spec, rel_file: str) -> None:
        self.spec = spec
        self.file = _safe_text(rel_file)
        self.consts: dict[str, str] = {}  # name -> literal text
        self.lines: list[str] = []
        self.ind = 0
        # What no guard, output or invariant reads is not computed (as in the C backend).
        self.live = live_signals(spec)
        self.live_prev, self.live_lp = live_slots(spec)
        self.live_held = live_held(spec)

    # ------------------------------------------------------------- output helpers

    def w(self, text: str = "") -> None:
        self.lines.append(("    " * self.ind + text) if text else "")

    def cite(self, loc: object) -> str:
        line = getattr(loc, "line", 0)
        return f"{self.file}:{line}"

    def const(self, value: float) -> str:
        text = real_repr(value, self.spec.real)
        name = const_name(float(text))
        self.consts.setdefault(name, text)
        return name

    # ------------------------------------------------------------- expressions

    def expr(self, e: ir.Expr) -> str:
        return self.p(e)[0]

    def at(self, e: ir.Expr, prec: int) -> str:
        """`e` as an operand that must bind at least as tightly as `prec`."""
        text, q = self.p(e)
        return text if q >= prec else f"({text})"

    def p(self, e: ir.Expr) -> tuple[str, int]:
        """The expression's text and its precedence: flat, parentheses only where Python needs
        them (a chain of 300 additions nests none), with the C backend's association."""
        if isinstance(e, ir.Const):
            if e.ty is Ty.BOOL:
                return ("True" if e.value else "False"), _ATOM
            return self.const(e.value), _ATOM
        if isinstance(e, ir.InputElem):
            if e.elem is None:
                return f"in_{e.input.name}", _ATOM
            return f"in_{e.input.name}[{e.elem}]", _ATOM
        if isinstance(e, ir.ParamRef):
            return f"p.{e.param.name}", _ATOM
        if isinstance(e, ir.EnumIs):
            return f"p.{e.param.name} == {e.member}", _CMP_P
        if isinstance(e, ir.SignalRef):
            return f"sig_{e.signal.name}", _ATOM
        if isinstance(e, ir.InState):
            return f"st_{e.machine.name} == {e.state}", _CMP_P
        if isinstance(e, ir.StateOut):
            return f"out_{e.machine.name}_{e.key}", _ATOM
        if isinstance(e, ir.OutputRef):
            return f"o_{e.output.name}", _ATOM
        if isinstance(e, ir.Settled):
            j = e.output.ramp_slot
            return f"s._ramp_k[{j}] >= s._ramp_n[{j}]", _CMP_P
        if isinstance(e, ir.Valid):
            return f"ok_{e.input.name}", _ATOM
        if isinstance(e, ir.Prev):
            return f"prev{e.slot}", _ATOM
        if isinstance(e, ir.LowPass):
            return f"lp{e.slot}", _ATOM
        if isinstance(e, ir.Held):
            return f"held{e.slot}", _ATOM
        if isinstance(e, ir.Unary):
            return self.unary(e)
        if isinstance(e, ir.Binary):
            return self.binary(e)
        if isinstance(e, ir.Cond):
            parts: list[str] = []
            node: ir.Expr = e
            while isinstance(node, ir.Cond):  # else-if chains stay flat
                parts.append(f"{self.at(node.then, _OR)} if {self.at(node.cond, _OR)} else ")
                node = node.other
            return "".join(parts) + self.at(node, _IF), _IF
        if isinstance(e, ir.Clamp):
            return f"_clamp({self.expr(e.arg)}, {self.expr(e.lo)}, {self.expr(e.hi)})", _ATOM
        raise TypeError(f"unhandled IR node {type(e).__name__}")

    def unary(self, e: ir.Unary) -> tuple[str, int]:
        if e.op == "abs":
            return f"_abs({self.expr(e.arg)})", _ATOM
        count, node = 0, e
        while isinstance(node, ir.Unary) and node.op == e.op:  # -(-x) is x bit for bit, as in C
            count, node = count + 1, node.arg  # type: ignore[assignment]
        inner: ir.Expr = node
        if count % 2 == 0:
            return self.p(inner)
        if e.op == "not":
            return f"not {self.at(inner, _NOT)}", _NOT
        return f"-{self.at(inner, _NEG)}", _NEG

    def binary(self, e: ir.Binary) -> tuple[str, int]:
        if e.op in ("min", "max"):
            return f"_{e.op}({self.expr(e.left)}, {self.expr(e.right)})", _ATOM
        prec = _PREC[e.op]
        if e.op in _CMP:  # never chained: `a < b == c` means something else in Python
            return f"{self.at(e.left, _CMP_P + 1)} {e.op} {self.at(e.right, _CMP_P + 1)}", prec
        rights: list[tuple[str, ir.Expr]] = []
        node: ir.Expr = e
        while isinstance(node, ir.Binary) and node.op in _PREC and _PREC[node.op] == prec:
            rights.append((node.op, node.right))
            node = node.left
        text = self.at(node, prec)
        for op, right in reversed(rights):
            text += f" {op} {self.at(right, prec + 1)}"
        return text, prec

    def duration(self, d: ir.Duration) -> str:
        if d.param is not None:
            return f"p.{d.param.name}__ticks"
        assert d.ms is not None
        return str(ms_to_ticks(d.ms, self.spec.rate_hz))

    # ------------------------------------------------------------- module

    def module(self) -> str:
        body = self._step_body()
        tail = self._shape_helpers() + self._params_class() + self._state_class()
        spec = self.spec
        real = "np.float32" if spec.real == "float32" else "np.float64"
        head: list[str] = [
            f'"""Reference model of `{spec.name}`, generated by gaitspec from {self.file}.',
            "",
            "Do not edit: change the spec and run `gaitspec generate`. Each block cites the spec",
            'line it comes from. The semantics of a tick are in docs/semantics.md."""',
            "",
            "# ruff: noqa",
            "# mypy: ignore-errors",
            "from __future__ import annotations",
            "",
            "from typing import Any, Mapping",
            "",
            "import numpy as np",
            "",
            f"GENERATOR_FORMAT = {GENERATOR_FORMAT}",
            f'SPEC_NAME = "{spec.name}"',
            f'SPEC_HASH = "{spec.source_hash}"',
            f"RATE_HZ = {spec.rate_hz!r}",
            f"R = {real}",
            f'REAL = "{spec.real}"',
            "U32_MAX = 4294967295",
            "",
            "# name, size (None for a scalar), kind, lo, hi, fresh_ms",
            "INPUTS = (",
        ]
        for i in spec.inputs:
            head.append(f'    ("{i.name}", {i.size}, "{i.kind.value}", {i.lo!r}, {i.hi!r}, {i.fresh_ms!r}),')
        head += [")", "# name, kind, default, lo, hi, enum members", "PARAMS = ("]
        for p in spec.params:
            head.append(f'    ("{p.name}", "{p.kind.value}", {p.default!r}, {p.lo!r}, {p.hi!r}, {p.members!r}),')
        head += [")", "MACHINES = {"]
        for m in spec.machines:
            head.append(f'    "{m.name}": {tuple(s.name for s in m.states)!r},')
        head += ["}", f"OUTPUTS = {tuple(o.name for o in spec.outputs)!r}", f"INVARIANTS = {tuple(v.name for v in spec.invariants)!r}", ""]
        for name, text in sorted(self.consts.items()):
            head.append(f"{name} = R({text})")
        head += ["", ""]
        head += _HELPERS.splitlines()
        return "\n".join(head + tail + body) + "\n"

    def _shape_helpers(self) -> list[str]:
        c = [self.const(v) for v in SIN_COEFFS]
        half, pi = self.const(0.5), self.const(PI)
        three, two = self.const(3.0), self.const(2.0)
        ten, fifteen, six = self.const(10.0), self.const(15.0), self.const(6.0)
        return [
            "",
            "def _shape(shape: str, x):",
            '    """Ramp shape on [0, 1], a polynomial in Horner form (the same order as in C)."""',
            '    if shape == "none":  # reached only if the shape is switched to none mid-ramp: jump',
            f"        return {self.const(1.0)}",
            '    if shape == "linear":',
            "        return x",
            '    if shape == "smoothstep":',
            f"        return x * x * ({three} - {two} * x)",
            '    if shape == "minjerk":',
            f"        return x * x * x * ({ten} + x * ({six} * x - {fifteen}))",
            "    # cosine: (1 - cos(pi x)) / 2 = 1/2 + sin(pi (x - 1/2)) / 2",
            f"    u = {pi} * (x - {half})",
            "    u2 = u * u",
            f"    sn = u * ({c[0]} + u2 * ({c[1]} + u2 * ({c[2]} + u2 * ({c[3]} + u2 * ({c[4]} + u2 * {c[5]})))))",
            f"    return {half} + {half} * sn",
            "",
            "",
        ]

    def _params_class(self) -> list[str]:
        spec = self.spec
        out = [
            "class Params:",
            '    """Parameter values; `set` checks the declared range and refreshes derived values."""',
            "",
            "    def __init__(self) -> None:",
        ]
        for p in spec.params:
            if p.kind is Ty.REAL:
                out.append(f"        self.{p.name} = R({p.default!r})  # {self.cite(p.loc)}")
            elif p.kind is Ty.BOOL:
                out.append(f"        self.{p.name} = {bool(p.default)!r}  # {self.cite(p.loc)}")
            else:
                out.append(f"        self.{p.name} = {int(p.default)}  # {p.members[int(p.default)]}, {self.cite(p.loc)}")
        out.append("        self._derive()")
        out += ["", "    def _derive(self) -> None:"]
        derived = False
        for d in spec.durations():
            if d.param is not None:
                out.append(f"        self.{d.param.name}__ticks = _ms_to_ticks(float(self.{d.param.name}))")
                derived = True
        for a in spec.alphas():
            if a.tau.param is not None:
                out.append(f"        self.{a.tau.param.name}__alpha = R(_alpha(float(self.{a.tau.param.name})))")
                derived = True
        if not derived:
            out.append("        pass")
        out += [
            "",
            "    def set(self, name: str, value: Any) -> None:",
            '        """Set a parameter by name (an enum by member name or index); ValueError if out of range."""',
            "        for pname, kind, _default, lo, hi, members in PARAMS:",
            "            if pname != name:",
            "                continue",
            '            if kind == "enum":',
            "                idx = members.index(value) if isinstance(value, str) and value in members else value",
            "                if not isinstance(idx, (int, np.integer)) or isinstance(idx, bool) or not 0 <= idx < len(members):",
            '                    raise ValueError(f"{name}: expected one of {members}, not {value!r}")',
            "                setattr(self, name, int(idx))",
            '            elif kind == "bool":',
            "                setattr(self, name, bool(value))",
            "            else:",
            "                v = float(value)",
            "                if not lo <= v <= hi:",
            '                    raise ValueError(f"{name}: {v!r} is outside [{lo!r}, {hi!r}]")',
            "                setattr(self, name, R(v))",
            "            self._derive()",
            "            return",
            '        raise ValueError(f"unknown parameter {name!r}")',
            "",
            "",
        ]
        return out

    def _state_class(self) -> list[str]:
        spec = self.spec
        nr = len(spec.ramped())
        out = ["class State:", '    """Everything the model keeps between ticks."""', "", "    def __init__(self) -> None:", "        self._started = False"]
        for m in spec.machines:
            out.append(f"        self.{m.name} = {m.initial}  # {m.states[m.initial].name}")
            if timed(m):
                out.append(f"        self.{m.name}__ticks = 0")
        zero = self.const(0.0)
        out.append(f"        self._prev = [{', '.join(('False' if t is Ty.BOOL else zero) for t in spec.prev_slots)}]")
        out.append(f"        self._lp = [{', '.join([zero] * spec.lowpass_slots)}]")
        if spec.held_slots:  # consecutive ticks on which each held() condition was true
            out.append(f"        self._held = [{', '.join(['0'] * spec.held_slots)}]")
        out.append(f"        self._ramp_y = [{', '.join([zero] * nr)}]")
        out.append(f"        self._ramp_start = [{', '.join([zero] * nr)}]")
        out.append(f"        self._ramp_target = [{', '.join([zero] * nr)}]")
        out.append(f"        self._ramp_k = [{', '.join(['0'] * nr)}]")
        out.append(f"        self._ramp_n = [{', '.join(['0'] * nr)}]")
        out += ["", ""]
        return out

    # ------------------------------------------------------------- the step

    def _step_body(self) -> list[str]:
        spec = self.spec
        self.lines = []
        self.ind = 0
        w = self.w
        w("def step(s: State, p: Params, inp: Mapping[str, Any]) -> dict[str, Any]:")
        self.ind = 1
        w('"""One tick: sample inputs, signals, machines in order, then outputs (post-transition)."""')
        w("first = not s._started")
        w("# inputs: value, then fresh (age within the deadline), finite and within range")
        for i in spec.inputs:
            age = f'inp["{i.name}_age_ms"] <= {i.fresh_ms!r}'
            if i.kind is Ty.BOOL and i.size is not None:
                w(f'in_{i.name} = np.asarray(inp["{i.name}"], dtype=bool)  # {self.cite(i.loc)}')
                w(f"ok_{i.name} = {age}")
            elif i.kind is Ty.BOOL:  # any nonzero value is true, as the C input's byte
                w(f'in_{i.name} = bool(inp["{i.name}"])  # {self.cite(i.loc)}')
                w(f"ok_{i.name} = {age}")
            elif i.size is None:
                w(f'in_{i.name} = R(inp["{i.name}"])  # {self.cite(i.loc)}')
                w(f"ok_{i.name} = {age} and {self.const(i.lo or 0.0)} <= in_{i.name} <= {self.const(i.hi or 0.0)}")
            else:
                w(f'in_{i.name} = np.asarray(inp["{i.name}"], dtype=R)  # {self.cite(i.loc)}')
                # On Python floats (exact for the array's values and the rounded bounds; NaN fails
                # both tests): a few times cheaper than numpy on a handful of elements.
                lo, hi = (_float_literal(round_real(b or 0.0, self.spec.real)) for b in (i.lo, i.hi))
                w(f"ok_{i.name} = {age} and all({lo} <= x <= {hi} for x in in_{i.name}.tolist())")
        plan = signal_stateful(spec)
        w("# signals, in declared order")
        for sig in spec.signals:
            for node in plan[sig.name]:
                self._stateful(node)
            if sig.name in self.live:
                w(f"sig_{sig.name} = {self.expr(sig.expr)}  # {self.cite(sig.loc)}")
        for m in spec.machines:
            self._machine(m)
        w("# outputs, from the post-transition states")
        for o in spec.outputs:
            self._output(o)
        w("s._started = True")
        if spec.invariants:
            w("violated = []")
            for inv in spec.invariants:
                w(f"if not {self.at(inv.expr, _NOT)}:  # {self.cite(inv.loc)}")
                w(f'    violated.append("{inv.name}")')
        else:
            w("violated = []")
        w("return {")
        for o in spec.outputs:
            w(f'    "{o.name}": o_{o.name},')
        w('    "violated": violated,')
        w("}")
        self.ind = 0
        self.lines += _CONTROLLER.splitlines()
        return self.lines

    def _stateful(self, node: ir.Expr) -> None:
        w = self.w
        if isinstance(node, ir.Prev) and node.slot in self.live_prev:
            k = node.slot
            w(f"new = {self.expr(node.arg)}  # prev(), {self.cite(node.loc)}")
            w(f"prev{k} = new if first else s._prev[{k}]")
            w(f"s._prev[{k}] = new")
        elif isinstance(node, ir.LowPass) and node.slot in self.live_lp:
            k = node.slot
            tau = node.alpha.tau
            alpha = f"p.{tau.param.name}__alpha" if tau.param else self.const(lowpass_alpha(tau.ms or 0.0, self.spec.rate_hz))
            w(f"x = {self.expr(node.arg)}  # lowpass(), {self.cite(node.loc)}")
            w(f"y = s._lp[{k}]")
            w(f"lp{node.slot} = x if (first or not (y - y == 0)) else y + {alpha} * (x - y)")
            w(f"s._lp[{k}] = lp{node.slot}")
        elif isinstance(node, ir.Held) and node.slot in self.live_held:
            k = node.slot
            w(f"c = s._held[{k}]  # held(), {self.cite(node.loc)}: consecutive true ticks, saturating")
            w(f"c = (c + 1 if c < U32_MAX else c) if {self.at(node.arg, _OR)} else 0")
            w(f"s._held[{k}] = c")
            w(f"held{k} = c > {self.duration(node.duration)}")

    def _machine(self, m: ir.Machine) -> None:
        w = self.w
        w(f"# machine {m.name}, {self.cite(m.loc)}")
        w(f"st_{m.name} = s.{m.name}")
        clock = timed(m)  # a machine without `after` never reads its tick counter
        if clock:
            w(f"t = s.{m.name}__ticks")
            w("t = t + 1 if t < U32_MAX else t")
        first_state = True
        for st in m.states:
            trans = m.outgoing(st.index)
            if not trans:
                continue
            w(f"{'if' if first_state else 'elif'} st_{m.name} == {st.index}:  # {st.name}")
            first_state = False
            self.ind += 1
            for j, t in enumerate(trans):
                cond = self.expr(t.guard)
                if t.after is not None:
                    cond = f"t >= {self.duration(t.after)} and {self.at(t.guard, _AND)}"
                w(f"{'if' if j == 0 else 'elif'} {cond}:  # -> {m.states[t.dst].name}, {self.cite(t.loc)}: {t.text}")
                w(f"    st_{m.name} = {t.dst}")
                if clock:
                    w("    t = 0")
            self.ind -= 1
        w(f"s.{m.name} = st_{m.name}")
        if clock:
            w(f"s.{m.name}__ticks = t")
        for key in m.out_units:
            parts = [(st, st.outs[key]) for st in m.states]
            expr = self.expr(parts[-1][1])
            for st, e in reversed(parts[:-1]):
                expr = f"{self.at(e, _OR)} if st_{m.name} == {st.index} else {expr}"
            w(f"out_{m.name}_{key} = {expr}")

    def _output(self, o: ir.Output) -> None:
        w = self.w
        w(f"v = {self.expr(o.expr)}  # {o.name}, {self.cite(o.loc)}")
        if o.ramp is not None:
            r, j = o.ramp, o.ramp_slot
            w(f"# ramp, {self.cite(r.loc)}: a new target starts from the current value")
            w("if first:")
            w(f"    s._ramp_y[{j}] = s._ramp_start[{j}] = s._ramp_target[{j}] = v")
            w(f"elif v != s._ramp_target[{j}]:")
            w(f"    s._ramp_start[{j}] = s._ramp_y[{j}]")
            w(f"    s._ramp_target[{j}] = v")
            w(f"    s._ramp_k[{j}] = 0")
            members = shape_members(r)
            sel = f"p.{r.shape_param.name}" if r.shape_param else "0"
            none_idx = [i for i, sh in enumerate(members) if sh == "none"]
            dur = f"({self.duration(r.on)} if v > s._ramp_start[{j}] else {self.duration(r.off)})"
            if none_idx and len(members) == 1:
                w(f"    s._ramp_n[{j}] = 0")
            elif none_idx:
                w(f"    s._ramp_n[{j}] = 0 if {sel} == {none_idx[0]} else {dur}")
            else:
                w(f"    s._ramp_n[{j}] = {dur}")
            w(f"if s._ramp_k[{j}] < s._ramp_n[{j}]:")
            w(f"    s._ramp_k[{j}] += 1")
            w(f"if s._ramp_k[{j}] >= s._ramp_n[{j}]:")
            w(f"    s._ramp_y[{j}] = v")
            w("else:")
            w(f"    x = R(s._ramp_k[{j}]) / R(s._ramp_n[{j}])")
            if len(members) == 1:
                w(f'    sh = _shape("{members[0]}", x)')
            else:
                w(f"    sh = _shape({tuple(members)!r}[{sel}], x)")
            w(f"    s._ramp_y[{j}] = s._ramp_start[{j}] + (v - s._ramp_start[{j}]) * sh")
            w(f"v = s._ramp_y[{j}]")
        lo, hi, safe = self.const(o.lo), self.const(o.hi), self.const(o.safe)
        w(f"o_{o.name} = {safe} if not (v - v == 0) else ({lo} if v < {lo} else ({hi} if v > {hi} else v))")


_HELPERS = '''
def _ms_to_ticks(ms: float) -> int:
    """ceil(ms * rate / 1000) in double precision, saturated to uint32 (as in C)."""
    t = ms * RATE_HZ / 1000.0
    if not t > 0.0:
        return 0
    if t >= 4294967295.0:
        return U32_MAX
    n = int(t)
    return n + 1 if float(n) < t else n


def _alpha(tau_ms: float) -> float:
    dt_ms = 1000.0 / RATE_HZ
    return dt_ms / (tau_ms + dt_ms)


def _min(a, b):
    return a if a < b else b


def _max(a, b):
    return a if a > b else b


def _clamp(x, lo, hi):
    return lo if x < lo else (hi if x > hi else x)


def _abs(x):
    return -x if x < 0 else x
'''


_CONTROLLER = '''

class Controller:
    """The model with its parameters and state: `step(inputs) -> (outputs, states)`.

    `inputs` maps each input name to its value (a sequence for an array input) and may give
    `<name>_age_ms` (default 0: sampled this tick). States are returned by name.
    """

    def __init__(self, **params: Any) -> None:
        self.params = Params()
        for name, value in params.items():
            self.params.set(name, value)
        self.state = State()

    def reset(self) -> None:
        self.state = State()

    def step(self, inputs: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, str]]:
        inp = dict(inputs)
        for name, *_ in INPUTS:
            inp.setdefault(name + "_age_ms", 0)
        with np.errstate(all="ignore"):
            out = step(self.state, self.params, inp)
        return out, {m: names[getattr(self.state, m)] for m, names in MACHINES.items()}
'''


def generate_python(spec: ir.Spec, rel_file: str) -> str:
    """The reference model module for `spec`; `rel_file` is the spec path cited in comments.

    Raises SpecError (located) for a name that would shadow a module or the model's API."""
    check_python_names(spec)
    em = _Emitter(spec, rel_file)
    return em.module()


def _float_literal(v: float) -> str:
    """A Python float literal, also for the infinities (repr gives the bare name `inf`)."""
    return repr(v) if math.isfinite(v) else f'float("{v!r}")'
