"""Checking of one expression's syntax tree: names resolved by scope and declaration order,
types, units, and the depth of what it lowers to. A use of a poisoned name (one whose
declaration failed) raises Poisoned: it was reported already."""

from __future__ import annotations

from collections.abc import Callable

from .. import ir
from ..errors import Loc, SpecError
from ..exprparse import Ast, Bool, Call, IfElse, Index, Name, Num, Unary
from ..exprparse import Binary as AstBinary
from ..ir import Ty
from ..units import DIMENSIONLESS, Unit, div, fmt, mul
from . import lowering
from .context import Context, Poisoned, Scope
from .limits import FLOAT32_MAX, finite_in

# A checked expression: its IR node and its unit (None for a bare numeric literal, whose unit
# adapts to the other operand, as in `force > 100`).
Typed = tuple[ir.Expr, Unit | None]

ARITY = {
    "min": (2, 99), "max": (2, 99), "clamp": (3, 3), "abs": (1, 1), "sum": (1, 1),
    "prev": (1, 1), "lowpass": (2, 2), "crosses_up": (2, 2), "crosses_down": (2, 2),
    "peak": (2, 2), "rising": (1, 1), "falling": (1, 1), "valid": (1, 99), "settled": (1, 1),
    "held": (2, 2),
}
STATEFUL = {"prev", "lowpass", "crosses_up", "crosses_down", "peak", "rising", "falling", "held"}


def state_out_keys(m: ir.Machine) -> set[str]:
    keys: set[str] = set()
    for s in m.states:
        keys |= set(s.outs)
    return keys


class Checker:
    """Type, unit and scope checking of one expression's syntax tree."""

    def __init__(self, b: Context, scope: Scope, at: Callable[[int], Loc]) -> None:
        self.b = b
        self.scope = scope
        self.at = at
        self.depths: dict[int, tuple[ir.Expr, int]] = {}  # id -> (node, depth) of lowered nodes

    def err(self, node: Ast, msg: str) -> SpecError:
        return SpecError(self.at(node.pos), msg)

    def depth(self, e: ir.Expr) -> int:
        """The depth of a lowered expression, remembering that of every node (no recursion)."""
        memo = self.depths

        def known(n: ir.Expr) -> int | None:
            hit = memo.get(id(n))
            return hit[1] if hit is not None and hit[0] is n else None

        stack = [e]
        while stack:
            n = stack[-1]
            if known(n) is not None:
                stack.pop()
                continue
            kids = ir.children(n)
            missing = [c for c in kids if known(c) is None]
            if missing:
                stack.extend(missing)
                continue
            memo[id(n)] = (n, 1 + max((known(c) or 0 for c in kids), default=0))
            stack.pop()
        return known(e) or 0

    def check(self, node: Ast) -> Typed:
        """Check `node` and refuse it as soon as what it lowers to nests too deeply: the
        children of every node are checked (and measured) before it, so this never recurses
        far below the limit."""
        e, u = self._check(node)
        limit = self.b.limits.depth
        if self.depth(e) > limit:
            raise self.err(node, f"this expression nests more than {limit} levels deep once sum() and the "
                                 "detectors are expanded (the limit): define signals for parts of it")
        return e, u

    def _check(self, node: Ast) -> Typed:
        loc = self.at(node.pos)
        if isinstance(node, Num):
            if not finite_in(self.b.real, node.value):
                what = "a 64-bit float" if self.b.real == "float64" or node.value == float("inf") else "float32"
                hint = f" (largest magnitude {FLOAT32_MAX:.7g}; or give 'real: float64')" if what == "float32" else ""
                raise self.err(node, f"the number {node.text} is beyond the range of {what}{hint}")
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
        if n in b.poisoned:
            raise Poisoned(n)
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
        if n in b.machines:
            raise self.err(node, f"'{n}' is a machine: write {n}.<state> or {n}.<output key>")
        section, index = b.declared.get(n, ("", -1))
        if section in ("signal", "output") and sc.where == section and index == getattr(sc, f"{section}s"):
            article = "an" if section == "output" else "a"
            raise self.err(node, f"{section} '{n}' refers to itself: {article} {section} may only use those above it")
        if section == "signal":
            if index >= sc.signals:
                raise self.err(node, f"signal '{n}' is defined later: a signal may only use those above it")
            s = b.signals[n]
            return ir.SignalRef(s.ty, loc, s), s.unit
        if section == "output":
            if sc.where not in ("output", "invariant"):
                raise self.err(node, f"output '{n}' is computed after the machines step: only outputs and invariants may read it")
            if index >= sc.outputs:
                raise self.err(node, f"output '{n}' is defined later: an output may only use those above it")
            o = b.outputs[n]
            return ir.OutputRef(Ty.REAL, loc, o), o.unit
        raise self.err(node, f"unknown name '{n}'")

    def all_valid(self, loc: Loc) -> ir.Expr:
        if self.b.inputs_failed:
            raise Poisoned("inputs_valid")  # it would check fewer inputs than the spec declares
        return lowering.conjunction(loc, [ir.Valid(Ty.BOOL, loc, i) for i in self.b.inputs.values()])

    def dotted(self, node: Name) -> Typed:
        b, sc, loc = self.b, self.scope, self.at(node.pos)
        mach = b.machines.get(node.name)
        if node.name in b.poisoned:
            raise Poisoned(node.name)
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
        is_key = attr in mach.out_units or attr in state_out_keys(mach)
        if is_key and sc.machine == mach.name:
            raise self.err(node, f"'{node.name}.{attr}' is the value in the state after this machine's transition: "
                                 "its own guards and state outputs cannot read it")
        if is_key:
            return ir.StateOut(Ty.REAL, loc, mach, attr), mach.out_units.get(attr, DIMENSIONLESS)
        if mach.name in b.incomplete:
            raise Poisoned(f"{mach.name}.{attr}")  # a key whose definition failed
        names = [s.name for s in mach.states] + list(mach.out_units)
        raise self.err(node, f"'{attr}' is neither a state nor an output key of machine '{mach.name}' (has: {', '.join(names)})")

    def poisoned(self, node: Ast) -> None:
        """Stay silent about a use of a name whose declaration failed."""
        if isinstance(node, Index):
            node = node.base
        if isinstance(node, Name) and node.attr is None and node.name in self.b.poisoned:
            raise Poisoned(node.name)

    def index(self, node: Index) -> Typed:
        base = node.base
        self.poisoned(base)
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
                return lowering.implies(loc, left, right), None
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
            self.poisoned(this)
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
        if f not in ARITY:
            raise self.err(node, f"unknown function '{f}' (have: {', '.join(sorted(ARITY))})")
        lo, hi = ARITY[f]
        if not (lo <= len(node.args) <= hi):
            want = str(lo) if lo == hi else f"{lo} or more"
            raise self.err(node, f"{f}() takes {want} arguments, got {len(node.args)}")
        if f in STATEFUL and not self.scope.stateful:
            raise self.err(node, f"{f}() keeps state between ticks and is only allowed in signals: define a signal for it")
        if f == "sum":
            return self.sum(node)
        if f == "valid":
            return self.valid(node), None
        if f == "settled":
            return self.settled(node), None
        if f == "held":
            return self.held(node), None
        args = [self.check(a) for a in node.args]
        if f in ("rising", "falling"):
            (a, _), = args
            self.want(node.args[0], a, Ty.BOOL, f"{f}()")
            return lowering.edge(self.b, f, a, loc), None
        if f == "prev":
            (a, u), = args
            if a.ty is Ty.ENUM:
                raise self.err(node, "prev() of an enum value")
            return lowering.prev(self.b, a, loc), u
        for (e, _), an in zip(args, node.args, strict=True):
            self.want(an, e, Ty.REAL, f"{f}()")
        if f == "abs":
            (a, u), = args
            return ir.Unary(Ty.REAL, loc, "abs", a), u
        if f in ("min", "max"):
            unit = args[0][1]
            for (_, u), an in zip(args[1:], node.args[1:], strict=True):
                unit = self.same_unit(an, unit, u, f"{f}()")
            return lowering.chain(loc, f, [e for e, _ in args]), unit
        if f == "clamp":
            (x, xu), (a, au), (c, cu) = args
            unit = self.same_unit(node, self.same_unit(node, xu, au, "clamp()"), cu, "clamp()")
            return ir.Clamp(Ty.REAL, loc, x, a, c), unit
        if f == "lowpass":
            (x, xu), _ = args
            return lowering.lowpass(self.b, x, self._tau(node.args[1]), loc), xu
        (x, xu), (level, lu) = args  # crossing and peak detectors
        self.same_unit(node, xu, lu, f"{f}()")
        return lowering.detector(self.b, f, x, level, loc), None

    def _tau(self, node: Ast) -> ir.Duration:
        loc = self.at(node.pos)
        self.poisoned(node)
        if isinstance(node, Num):
            return ir.Duration(node.value, None, loc)
        if isinstance(node, Name) and node.attr is None and node.name in self.b.params:
            p = self.b.params[node.name]
            if p.kind is Ty.REAL and p.unit == (("ms", 1),) and p.lo >= 0:
                return ir.Duration(None, p, loc)
        raise self.err(node, "the time constant of lowpass() must be a number of ms or a parameter in ms with range >= 0")

    def held(self, node: Call) -> ir.Expr:
        b, _ = self.check(node.args[0])
        self.want(node.args[0], b, Ty.BOOL, "the first argument of held()")
        d = node.args[1]
        self.poisoned(d)
        loc = self.at(d.pos)
        if isinstance(d, Num):
            if not (0 <= d.value <= 600000):
                raise self.err(d, "the duration of held() must be within [0, 600000] ms")
            return lowering.held(self.b, b, ir.Duration(d.value, None, loc), self.at(node.pos))
        if isinstance(d, Name) and d.attr is None and d.name in self.b.params:
            p = self.b.params[d.name]
            if p.kind is not Ty.REAL or p.unit != (("ms", 1),):
                raise self.err(d, f"parameter '{p.name}' used as the duration of held() must be real with unit ms")
            if p.lo < 0:
                raise self.err(d, f"parameter '{p.name}' used as the duration of held() must have a range >= 0")
            return lowering.held(self.b, b, ir.Duration(None, p, loc), self.at(node.pos))
        raise self.err(d, "the duration of held() must be a number of ms or a parameter in ms")

    def sum(self, node: Call) -> Typed:
        arg = node.args[0]
        loc = self.at(node.pos)
        self.poisoned(arg)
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
        return lowering.array_sum(loc, inp, lo, hi), inp.unit

    def valid(self, node: Call) -> ir.Expr:
        loc = self.at(node.pos)
        checks: list[ir.Expr] = []
        for a in node.args:
            self.poisoned(a)
            if not isinstance(a, Name) or a.attr is not None or a.name not in self.b.inputs:
                raise self.err(a, "valid() takes input names")
            checks.append(ir.Valid(Ty.BOOL, loc, self.b.inputs[a.name]))
        return lowering.conjunction(loc, checks)

    def settled(self, node: Call) -> ir.Expr:
        a = node.args[0]
        self.poisoned(a)
        if isinstance(a, Name) and a.attr is None and self.b.declared.get(a.name, ("",))[0] == "output" \
                and a.name not in self.b.outputs:
            raise self.err(a, f"settled({a.name}) is only known after output '{a.name}' is computed")
        if not isinstance(a, Name) or a.attr is not None or a.name not in self.b.outputs:
            raise self.err(a, "settled() takes the name of a ramped output")
        o = self.b.outputs[a.name]
        if o.ramp is None:
            raise self.err(a, f"output '{o.name}' has no ramp, so settled() does not apply")
        if self.scope.where not in ("output", "invariant") or (self.scope.where == "output" and o.index >= self.scope.outputs):
            raise self.err(a, f"settled({o.name}) is only known after output '{o.name}' is computed")
        return ir.Settled(Ty.BOOL, self.at(node.pos), o)


