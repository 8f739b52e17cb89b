"""IR expressions -> C expressions, flat: parentheses only where C's precedence needs them.

A left-associative chain (`sum(fsr[0:300])`, `a and b and c`) prints as one flat chain, an
else-if chain of `if` as a flat `?:` chain, and pairs of negations cancel (`-(-x)` is `x` bit
for bit), so that no spec the frontend accepts reaches a compiler's nesting limit (clang's
bracket depth of 256). The printer walks chains with loops, not recursion, for the same reason.
Where C's precedence is right but a compiler warns (`a && b || c`, `a < b == c`, `!a == b`) the
operand keeps its parentheses.
"""

from __future__ import annotations

from collections.abc import Callable

from ... import ir
from ...ir import Ty
from ...semantics import STATEFUL_NODES, real_repr
from .names import Names

# C precedence, higher binds tighter.
PRIMARY, UNARY, MUL, ADD, REL, EQ, AND, OR, COND = 16, 14, 13, 12, 10, 9, 5, 4, 3
_PREC = {"*": MUL, "/": MUL, "+": ADD, "-": ADD, "<": REL, "<=": REL, ">": REL, ">=": REL, "==": EQ, "!=": EQ,
         "and": AND, "or": OR}
_TOKEN = {"and": "&&", "or": "||"}
Printed = tuple[str, int]


class CExpr:
    """Prints expressions of one spec; `inline` maps the pure locals written as functions."""

    def __init__(self, spec: ir.Spec, names: Names, helper: Callable[[str], str]) -> None:
        self.spec = spec
        self.names = names
        self.helper = helper
        self.f32 = spec.real == "float32"
        self.inline: dict[str, str] = {}

    def lit(self, value: float) -> str:
        """A real literal with exactly the value the Python model's constant has."""
        return real_repr(value, self.spec.real) + ("f" if self.f32 else "")

    def __call__(self, e: ir.Expr) -> str:
        return self.p(e)[0]

    def at(self, e: ir.Expr, prec: int) -> str:
        """`e` as an operand that must bind at least as tightly as `prec`."""
        text, q = self.p(e)
        return text if q >= prec else f"({text})"

    def p(self, e: ir.Expr) -> Printed:
        if isinstance(e, ir.Const):
            if e.ty is Ty.BOOL:
                return ("true" if e.value else "false"), PRIMARY
            text = self.lit(e.value)
            return text, UNARY if text.startswith("-") else PRIMARY
        if isinstance(e, ir.InputElem):
            text = f"in->{e.input.name}" if e.elem is None else f"in->{e.input.name}[{e.elem}]"
            return text, PRIMARY
        if isinstance(e, ir.ParamRef):
            return f"p->{e.param.name}", PRIMARY
        if isinstance(e, ir.EnumIs):
            return f"p->{e.param.name} == {self.names.member_const(e.param, e.member)}", EQ
        if isinstance(e, ir.SignalRef):
            if f"sig__{e.signal.name}" in self.inline:
                return f"gs_sig_{e.signal.name}({', '.join(self.free(e.signal.expr))})", PRIMARY
            return f"sig__{e.signal.name}", PRIMARY
        if isinstance(e, ir.InState):
            return f"st__{e.machine.name} == {self.names.state_const(e.machine, e.state)}", EQ
        if isinstance(e, ir.StateOut):
            return f"so__{e.machine.name}__{e.key}", PRIMARY
        if isinstance(e, ir.OutputRef):
            return f"o__{e.output.name}", PRIMARY
        if isinstance(e, ir.Settled):
            r = f"s->{self.names.ramp_field(e.output)}"
            return f"{r}.k >= {r}.n", REL
        if isinstance(e, ir.Valid):
            if f"ok__{e.input.name}" in self.inline:
                return f"gs_valid_{e.input.name}(in)", PRIMARY
            return f"ok__{e.input.name}", PRIMARY
        if isinstance(e, ir.Prev):
            return self.names.prev[e.slot], PRIMARY
        if isinstance(e, ir.LowPass):
            return self.names.lp[e.slot], PRIMARY
        if isinstance(e, ir.Held):
            return self.names.held[e.slot], PRIMARY
        if isinstance(e, ir.Unary):
            return self.unary(e)
        if isinstance(e, ir.Binary):
            return self.binary(e)
        if isinstance(e, ir.Cond):
            return self.cond(e)
        if isinstance(e, ir.Clamp):
            return f"{self.helper('clamp')}({self(e.arg)}, {self(e.lo)}, {self(e.hi)})", PRIMARY
        raise TypeError(f"unhandled IR node {type(e).__name__}")

    def unary(self, e: ir.Unary) -> Printed:
        if e.op == "abs":
            return f"{self.helper('abs')}({self(e.arg)})", PRIMARY
        count, arg = 0, e
        while isinstance(arg, ir.Unary) and arg.op == e.op:  # -(-x) is x, !!b is b
            count, arg = count + 1, arg.arg  # type: ignore[assignment]
        inner: ir.Expr = arg
        if count % 2 == 0:
            return self.p(inner)
        text, q = self.p(inner)
        if q < UNARY or (e.op == "neg" and text.startswith("-")):
            text = f"({text})"
        return (f"!{text}" if e.op == "not" else f"-{text}"), UNARY

    def binary(self, e: ir.Binary) -> Printed:
        if e.op in ("min", "max"):
            return f"{self.helper(e.op)}({self(e.left)}, {self(e.right)})", PRIMARY
        prec = _PREC[e.op]
        # the left spine of a chain of operators of this precedence, printed flat
        right_parts: list[tuple[str, ir.Expr]] = []
        node: ir.Expr = e
        while isinstance(node, ir.Binary) and node.op in _PREC and _PREC[node.op] == prec and prec not in (REL, EQ):
            right_parts.append((node.op, node.right))
            node = node.left
        if not right_parts:  # a comparison: one operator, no chain
            right_parts.append((e.op, e.right))
            node = e.left
        if e.op in ("and", "or"):
            # terms are pure and total (no stateful call is evaluated here, no operation traps), so
            # the dear ones (a signal function, 16 sensor checks) go after the cheap ones, which keep
            # their written order, and the short circuit skips them when it can
            terms = sorted([node, *(right for _, right in reversed(right_parts))], key=self.dear)
            node, right_parts = terms[0], [(e.op, right) for right in reversed(terms[1:])]
        text = self.operand(node, prec, e.op, left=True)
        for op, right in reversed(right_parts):
            text += f" {_TOKEN.get(op, op)} {self.operand(right, prec, op, left=False)}"
        return text, prec

    def dear(self, e: ir.Expr) -> int:
        """What the signal functions and validity checks that `e` calls evaluate (0: none)."""
        total = 0
        stack = [e]
        while stack:
            node = stack.pop()
            if isinstance(node, ir.SignalRef) and f"sig__{node.signal.name}" in self.inline:
                total += len(ir.walk(node.signal.expr)) + self.dear(node.signal.expr)
            elif isinstance(node, ir.Valid) and f"ok__{node.input.name}" in self.inline:
                total += 2 * (node.input.size or 1) + 1
            elif not isinstance(node, STATEFUL_NODES):
                stack.extend(ir.children(node))
        return total

    def operand(self, e: ir.Expr, prec: int, op: str, left: bool) -> str:
        text, q = self.p(e)
        if prec == EQ and isinstance(e, ir.InputElem) and e.input.kind is Ty.BOOL:
            text, q = f"{text} != 0u", EQ  # a bool input is a byte where any nonzero value is true
        need = q < prec or (not left and q == prec)
        if op == "or" and q == AND:
            need = True  # gcc -Wparentheses
        if prec in (REL, EQ) and q in (REL, EQ):
            need = True  # `a < b == c` is legal and misleading
        if prec in (REL, EQ) and left and text.startswith("!"):
            need = True  # -Wlogical-not-parentheses
        return f"({text})" if need else text

    def cond(self, e: ir.Cond) -> Printed:
        parts: list[str] = []
        node: ir.Expr = e
        while isinstance(node, ir.Cond):  # else-if chains stay flat: `a ? x : b ? y : z`
            parts.append(f"{self.at(node.cond, OR)} ? {self.at(node.then, OR)} : ")
            node = node.other
        return "".join(parts) + self.at(node, COND), COND

    def free(self, e: ir.Expr) -> list[str]:
        """What a signal function needs passed: `in`, `p` and the step locals it reads."""
        names: set[str] = set()
        stack = [e]
        while stack:
            node = stack.pop()
            if isinstance(node, ir.SignalRef):
                name = f"sig__{node.signal.name}"
                if name in self.inline:
                    stack.append(node.signal.expr)
                else:
                    names.add(name)
            elif isinstance(node, ir.Valid):
                names.add("in" if f"ok__{node.input.name}" in self.inline else f"ok__{node.input.name}")
            elif isinstance(node, ir.Prev):
                names.add(self.names.prev[node.slot])
            elif isinstance(node, ir.LowPass):
                names.add(self.names.lp[node.slot])
            elif isinstance(node, ir.Held):
                names.add(self.names.held[node.slot])
            else:
                if isinstance(node, ir.InputElem):
                    names.add("in")
                elif isinstance(node, (ir.ParamRef, ir.EnumIs)):
                    names.add("p")
                stack.extend(ir.children(node))
        first = [n for n in ("in", "p") if n in names]
        return first + sorted(names - {"in", "p"})
