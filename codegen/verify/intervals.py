"""Interval bounds of real expressions over the declared ranges (for the torque-rate check).

Coarse but sound in real arithmetic: every value an expression takes, for inputs and
parameters in range, lies in its interval (saturated outputs in their declared range). A
stale or NaN input never reaches a saturated output, so declared input ranges are used.
"""

from __future__ import annotations

import math

from .. import ir
from ..ir import Ty

Iv = tuple[float, float]
TOP: Iv = (-math.inf, math.inf)


def _mul(a: Iv, b: Iv) -> Iv:
    ps = [x * y for x in a for y in b if not (math.isinf(x) and y == 0) and not (math.isinf(y) and x == 0)]
    if len(ps) < 4:
        ps += [0.0]
    return min(ps), max(ps)


def _div(a: Iv, b: Iv) -> Iv:
    if b[0] <= 0.0 <= b[1]:
        return TOP
    return _mul(a, (1.0 / b[1], 1.0 / b[0]))


def hull(a: Iv, b: Iv) -> Iv:
    return min(a[0], b[0]), max(a[1], b[1])


def bound(e: ir.Expr) -> Iv:
    if e.ty is not Ty.REAL:
        return TOP
    if isinstance(e, ir.Const):
        return e.value, e.value
    if isinstance(e, ir.ParamRef):
        return e.param.lo, e.param.hi
    if isinstance(e, ir.InputElem):
        return (e.input.lo, e.input.hi) if e.input.lo is not None and e.input.hi is not None else TOP
    if isinstance(e, ir.SignalRef):
        return bound(e.signal.expr)
    if isinstance(e, ir.OutputRef):
        return e.output.lo, e.output.hi
    if isinstance(e, ir.StateOut):
        iv = bound(e.machine.states[0].outs[e.key])
        for st in e.machine.states[1:]:
            iv = hull(iv, bound(st.outs[e.key]))
        return iv
    if isinstance(e, ir.Cond):
        return hull(bound(e.then), bound(e.other))
    if isinstance(e, ir.Clamp):
        x, lo, hi = bound(e.arg), bound(e.lo), bound(e.hi)
        return max(min(x[0], hi[1]), lo[0]), min(max(x[1], lo[0]), hi[1])
    if isinstance(e, ir.Unary):
        a = bound(e.arg)
        if e.op == "neg":
            return -a[1], -a[0]
        if a[0] >= 0:
            return a
        return (0.0, max(-a[0], a[1])) if a[1] >= 0 else (-a[1], -a[0])
    if isinstance(e, ir.Binary):
        a, b = bound(e.left), bound(e.right)
        if e.op == "+":
            return a[0] + b[0], a[1] + b[1]
        if e.op == "-":
            return a[0] - b[1], a[1] - b[0]
        if e.op == "*":
            return _mul(a, b)
        if e.op == "/":
            return _div(a, b)
        if e.op == "min":
            return min(a[0], b[0]), min(a[1], b[1])
        if e.op == "max":
            return max(a[0], b[0]), max(a[1], b[1])
    return TOP  # prev(), lowpass() and anything else: no bound claimed
