"""Lowering of sugar into the IR's core forms, and the slots of stateful calls.

`a -> b` becomes `not a or b`; `rising`, `falling`, `crosses_up`, `crosses_down` and `peak`
become comparisons over `prev`; `sum(a[i:j])` unrolls left to right; `valid(x, y)` and
`inputs_valid` become a conjunction. Each distinct `prev()` argument (by structure) and each
distinct (`lowpass()` argument, time constant) and (`held()` condition, duration) owns a
numbered slot.
"""

from __future__ import annotations

from .. import ir
from ..errors import Loc
from ..ir import Ty
from .context import Context


def prev(ctx: Context, arg: ir.Expr, loc: Loc) -> ir.Expr:
    if arg not in ctx.prev_slots:
        ctx.prev_slots[arg] = len(ctx.prev_slots)
        ctx.prev_types.append(arg.ty)
    return ir.Prev(arg.ty, loc, ctx.prev_slots[arg], arg)


def lowpass(ctx: Context, x: ir.Expr, tau: ir.Duration, loc: Loc) -> ir.Expr:
    slot = ctx.lp_slots.setdefault((x, tau.key), len(ctx.lp_slots))
    return ir.LowPass(Ty.REAL, loc, slot, x, ir.Alpha(tau))


def held(ctx: Context, b: ir.Expr, duration: ir.Duration, loc: Loc) -> ir.Expr:
    slot = ctx.held_slots.setdefault((b, duration.key), len(ctx.held_slots))
    return ir.Held(Ty.BOOL, loc, slot, b, duration)


def _b(loc: Loc, op: str, a: ir.Expr, c: ir.Expr) -> ir.Expr:
    return ir.Binary(Ty.BOOL, loc, op, a, c)


def _not(loc: Loc, a: ir.Expr) -> ir.Expr:
    return ir.Unary(Ty.BOOL, loc, "not", a)


def implies(loc: Loc, a: ir.Expr, c: ir.Expr) -> ir.Expr:
    return _b(loc, "or", _not(loc, a), c)


def conjunction(loc: Loc, checks: list[ir.Expr]) -> ir.Expr:
    """`c0 and c1 and ...`, left to right; true when there is nothing to check."""
    if not checks:
        return ir.Const(Ty.BOOL, loc, 1.0)
    out = checks[0]
    for c in checks[1:]:
        out = _b(loc, "and", out, c)
    return out


def chain(loc: Loc, op: str, args: list[ir.Expr]) -> ir.Expr:
    """`min`/`max` of several arguments, folded left to right."""
    out = args[0]
    for e in args[1:]:
        out = ir.Binary(Ty.REAL, loc, op, out, e)
    return out


def array_sum(loc: Loc, inp: ir.Input, lo: int, hi: int) -> ir.Expr:
    out: ir.Expr = ir.InputElem(Ty.REAL, loc, inp, lo)
    for k in range(lo + 1, hi):
        out = ir.Binary(Ty.REAL, loc, "+", out, ir.InputElem(Ty.REAL, loc, inp, k))
    return out


def edge(ctx: Context, f: str, a: ir.Expr, loc: Loc) -> ir.Expr:
    """rising(a): a and not prev(a); falling(a): not a and prev(a)."""
    p = prev(ctx, a, loc)
    if f == "rising":
        return _b(loc, "and", a, _not(loc, p))
    return _b(loc, "and", _not(loc, a), p)


def detector(ctx: Context, f: str, x: ir.Expr, level: ir.Expr, loc: Loc) -> ir.Expr:
    """Crossings of `level`, and `peak`: the previous sample was a local maximum at least
    `level` high (so a peak is found one tick late)."""
    px = prev(ctx, x, loc)
    if f == "crosses_up":
        return _b(loc, "and", _b(loc, "<", px, level), _b(loc, ">=", x, level))
    if f == "crosses_down":
        return _b(loc, "and", _b(loc, ">", px, level), _b(loc, "<=", x, level))
    ppx = prev(ctx, px, loc)
    return _b(loc, "and", _b(loc, "and", _b(loc, ">=", px, level), _b(loc, ">", px, ppx)), _b(loc, "<=", x, px))


def depth(e: ir.Expr) -> int:
    """The nesting depth of a lowered expression (a leaf is 1), without recursion."""
    best = 0
    stack = [(e, 1)]
    while stack:
        node, d = stack.pop()
        best = max(best, d)
        stack.extend((c, d + 1) for c in ir.children(node))
    return best
