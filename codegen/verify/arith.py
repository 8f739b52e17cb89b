"""The two number models a property can be checked in: IEEE binary floating point or reals.

The generated models compute with float32 (or float64) and round every operation; the z3 FP
sort rounds the same way (round-to-nearest-even), so a proof in `FloatArith` is a proof about
the code. `RealArith` is the idealised model (no rounding, no NaN or infinity); a report always
says which of the two a verdict used.

Counters (timers, ramp progress) are uint32 in C and Python; they are bit-vectors here in both
models so that saturation at 2^32-1 is exact.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
import z3

U32_MAX = 4294967295
Term = Any  # a z3 expression (z3 has no type stubs)


class Arith:
    """Operations on real-typed spec values; subclasses fix the number model."""

    label = ""
    rounding = False  # True when results are rounded as in the generated code

    def __init__(self, real: str) -> None:
        self.real = real  # the spec's real type, 'float32' or 'float64'

    # -- values
    def const(self, v: float) -> Term:
        raise NotImplementedError

    def var(self, name: str) -> Term:
        raise NotImplementedError

    def value(self, model: Any, t: Term) -> float:
        raise NotImplementedError

    # -- operations, each exactly as the generated model writes it
    def add(self, a: Term, b: Term) -> Term:
        raise NotImplementedError

    def sub(self, a: Term, b: Term) -> Term:
        raise NotImplementedError

    def mul(self, a: Term, b: Term) -> Term:
        raise NotImplementedError

    def div(self, a: Term, b: Term) -> Term:
        raise NotImplementedError

    def neg(self, a: Term) -> Term:
        raise NotImplementedError

    def lt(self, a: Term, b: Term) -> Term:
        raise NotImplementedError

    def le(self, a: Term, b: Term) -> Term:
        raise NotImplementedError

    def eq(self, a: Term, b: Term) -> Term:
        raise NotImplementedError

    def is_finite(self, a: Term) -> Term:
        """`v - v == 0` in the model: false for NaN and the infinities."""
        raise NotImplementedError

    def is_nan(self, a: Term) -> Term:
        raise NotImplementedError

    def from_counter(self, c: Term) -> Term:
        """`R(k)` for a uint32 counter: rounded to the real type."""
        raise NotImplementedError

    def take_pending(self) -> list[Term]:
        """Facts about operations created since the last call (lazy arithmetic only)."""
        return []

    def refine(self, model: Any) -> list[Term]:
        """Constraints that rule out `model` if it relies on a wrong abstract result."""
        return []

    def gt(self, a: Term, b: Term) -> Term:
        return self.lt(b, a)

    def ge(self, a: Term, b: Term) -> Term:
        return self.le(b, a)

    def ne(self, a: Term, b: Term) -> Term:
        # Python's `!=` on floats is the negation of IEEE equality (true for NaN).
        return z3.Not(self.eq(a, b))


def round_to(v: float, real: str) -> float:
    if real == "float32":
        return float(struct.unpack("<f", struct.pack("<f", v))[0])
    return float(v)


class FloatArith(Arith):
    """IEEE binary32/binary64 with round-to-nearest-even, as numpy and C (no FMA) compute."""

    rounding = True

    def __init__(self, real: str) -> None:
        super().__init__(real)
        self.sort = z3.Float32() if real == "float32" else z3.Float64()
        self.rm = z3.RNE()
        self.label = "IEEE " + real

    def const(self, v: float) -> Term:
        r = round_to(v, self.real)
        if math.isnan(r):
            return z3.fpNaN(self.sort)
        if math.isinf(r):
            return z3.fpPlusInfinity(self.sort) if r > 0 else z3.fpMinusInfinity(self.sort)
        return z3.FPVal(r, None, self.sort)

    def var(self, name: str) -> Term:
        return z3.FP(name, self.sort)

    def value(self, model: Any, t: Term) -> float:
        # NaN first: z3 leaves the bit pattern of a NaN unspecified.
        if z3.is_true(model.eval(z3.fpIsNaN(t), model_completion=True)):
            return math.nan
        # Then through the bit pattern: exact for every value, signed zero included.
        bits = model.eval(z3.fpToIEEEBV(t), model_completion=True).as_long()
        if self.real == "float32":
            return float(struct.unpack("<f", struct.pack("<I", bits))[0])
        return float(struct.unpack("<d", struct.pack("<Q", bits))[0])

    def add(self, a: Term, b: Term) -> Term:
        return z3.fpAdd(self.rm, a, b)

    def sub(self, a: Term, b: Term) -> Term:
        return z3.fpSub(self.rm, a, b)

    def mul(self, a: Term, b: Term) -> Term:
        return z3.fpMul(self.rm, a, b)

    def div(self, a: Term, b: Term) -> Term:
        return z3.fpDiv(self.rm, a, b)

    def neg(self, a: Term) -> Term:
        return z3.fpNeg(a)

    def lt(self, a: Term, b: Term) -> Term:
        return z3.fpLT(a, b)

    def le(self, a: Term, b: Term) -> Term:
        return z3.fpLEQ(a, b)

    def eq(self, a: Term, b: Term) -> Term:
        return z3.fpEQ(a, b)

    def is_finite(self, a: Term) -> Term:
        # v - v is exactly +0 for every finite v and NaN otherwise: the same as this test.
        return z3.Not(z3.Or(z3.fpIsNaN(a), z3.fpIsInf(a)))

    def is_nan(self, a: Term) -> Term:
        return z3.fpIsNaN(a)

    def from_counter(self, c: Term) -> Term:
        return z3.fpToFPUnsigned(self.rm, c, self.sort)


@dataclass
class LazyOp:
    """An operation the solver first sees only through facts true of IEEE rounding."""

    result: Term
    op: str  # '+', '-', '*', '/', or 'u2f' (uint32 -> float)
    a: Term
    b: Term | None
    refined: bool = False


class LazyFloatArith(FloatArith):
    """`FloatArith` whose arithmetic starts abstract and is made exact on demand (CEGAR).

    Bit-blasting float32 adders, multipliers and dividers is what makes a query slow, and
    proving a multiplier fact (a * b <= b for a in [0, 1]) by SAT is hopeless. So each
    operation on non-constant operands is a fresh value constrained by facts that IEEE
    arithmetic with round-to-nearest-even guarantees (`_axioms`; each is a theorem about exact
    rounding, tested against numpy in tests/test_verify.py). A query unsatisfiable under these
    facts is unsatisfiable for the exact operations, so proofs are sound. When the solver finds
    a model, `refine` checks every abstract operation against the exact IEEE result and pins the
    wrong ones to their bit-precise definition; a model that survives is a true counterexample.
    """

    def __init__(self, real: str) -> None:
        super().__init__(real)
        self.ops: list[LazyOp] = []
        self.pending: list[Term] = []
        self._last_u2f: tuple[Term, Term] | None = None

    def _exact(self, op: str, a: Term, b: Term | None) -> Term:
        if op == "u2f":
            return z3.fpToFPUnsigned(self.rm, a, self.sort)
        fn = {"+": z3.fpAdd, "-": z3.fpSub, "*": z3.fpMul, "/": z3.fpDiv}[op]
        return fn(self.rm, a, b)

    def _lazy(self, op: str, a: Term, b: Term | None) -> Term:
        if (z3.is_fp_value(a) or z3.is_bv_value(a)) and (b is None or z3.is_fp_value(b)):
            return z3.simplify(self._exact(op, a, b))
        r = z3.FP(f"lazy{len(self.ops)}", self.sort)
        self.ops.append(LazyOp(r, op, a, b))
        self.pending += self._axioms(op, r, a, b)
        return r

    def add(self, a: Term, b: Term) -> Term:
        return self._lazy("+", a, b)

    def sub(self, a: Term, b: Term) -> Term:
        return self._lazy("-", a, b)

    def mul(self, a: Term, b: Term) -> Term:
        return self._lazy("*", a, b)

    def div(self, a: Term, b: Term) -> Term:
        return self._lazy("/", a, b)

    def from_counter(self, c: Term) -> Term:
        r = self._lazy("u2f", c, None)
        if self._last_u2f is not None and not z3.is_fp_value(r):
            # Conversion is monotone: k <= n gives R(k) <= R(n) (ramp progress k / n <= 1).
            c0, r0 = self._last_u2f
            self.pending += [z3.Implies(z3.ULE(c0, c), z3.fpLEQ(r0, r)), z3.Implies(z3.ULE(c, c0), z3.fpLEQ(r, r0))]
        self._last_u2f = (c, r)
        return r

    def _axioms(self, op: str, r: Term, a: Term, b: Term | None) -> list[Term]:
        nan, fin, zero = z3.fpIsNaN, self.is_finite, z3.fpIsZero
        c0, c1 = self.const(0.0), self.const(1.0)
        le, ge = z3.fpLEQ, z3.fpGEQ
        if op == "u2f":
            return [fin(r), ge(r, c0), (a == 0) == zero(r), z3.Implies(a != 0, ge(r, c1)),
                    z3.Implies(a == 1, r == c1)]
        assert b is not None
        out = [z3.Implies(z3.Or(nan(a), nan(b)), nan(r))]
        if op in ("+", "-"):
            nb = b if op == "+" else z3.fpNeg(b)  # a - b is a + (-b), bit for bit
            out.append(z3.Implies(z3.And(fin(a), fin(b)), z3.Not(nan(r))))
            # Adding zero keeps the value (up to the sign of a zero result).
            out.append(z3.Implies(z3.And(zero(nb), z3.Not(nan(a))), z3.fpEQ(r, a)))
            out.append(z3.Implies(z3.And(zero(a), z3.Not(nan(nb))), z3.fpEQ(r, nb)))
            for x, y in ((a, nb), (nb, a)):
                # x + y >= x for y >= 0 (and <= for y <= 0): x is representable and rounding
                # is monotone; NaN only from inf - inf.
                out.append(z3.Implies(z3.And(ge(y, c0), z3.Not(nan(r))), ge(r, x)))
                out.append(z3.Implies(z3.And(le(y, c0), z3.Not(nan(r))), le(r, x)))
            out.append(z3.Implies(z3.And(ge(a, c0), ge(nb, c0)), ge(r, c0)))
            out.append(z3.Implies(z3.And(le(a, c0), le(nb, c0)), le(r, c0)))
            return out
        if op == "*":
            out.append(z3.Implies(z3.Or(z3.And(zero(a), fin(b)), z3.And(zero(b), fin(a))), zero(r)))
            for x, y in ((a, b), (b, a)):
                # x * 1 and x * -1 are exact.
                out.append(z3.Implies(z3.fpEQ(x, c1), r == y))
                out.append(z3.Implies(z3.fpEQ(x, self.const(-1.0)), r == z3.fpNeg(y)))
                # For x in [0, 1] the exact product lies between 0 and y, both representable,
                # so the rounded one does too.
                contract = z3.And(le(c0, x), le(x, c1), fin(y))
                out.append(z3.Implies(z3.And(contract, ge(y, c0)), z3.And(le(c0, r), le(r, y))))
                out.append(z3.Implies(z3.And(contract, le(y, c0)), z3.And(le(y, r), le(r, c0))))
            # Signs of a product of non-NaN operands (NaN only from 0 * inf).
            same = z3.Or(z3.And(ge(a, c0), ge(b, c0)), z3.And(le(a, c0), le(b, c0)))
            diff = z3.Or(z3.And(ge(a, c0), le(b, c0)), z3.And(le(a, c0), ge(b, c0)))
            out.append(z3.Implies(same, z3.Or(ge(r, c0), nan(r))))
            out.append(z3.Implies(diff, z3.Or(le(r, c0), nan(r))))
            out.append(z3.Implies(z3.And(fin(a), fin(b)), z3.Not(nan(r))))
            return out
        out.append(z3.Implies(z3.fpEQ(b, c1), r == a))
        out.append(z3.Implies(z3.And(zero(a), z3.Not(zero(b)), z3.Not(nan(b))), zero(r)))
        # 0 <= a <= b with b > 0: the exact quotient is in [0, 1], so is the rounded one.
        out.append(z3.Implies(z3.And(le(c0, a), le(a, b), z3.fpGT(b, c0), fin(b)), z3.And(le(c0, r), le(r, c1))))
        # (Not finite: a quotient of finite numbers can overflow.)
        out.append(z3.Implies(z3.And(fin(a), fin(b), z3.Not(zero(b))), z3.Not(nan(r))))
        return out

    def take_pending(self) -> list[Term]:
        out, self.pending = self.pending, []
        return out

    def exact_value(self, o: LazyOp, model: Any) -> float:
        np_t = np.float32 if self.real == "float32" else np.float64
        if o.op == "u2f":
            return float(np_t(model.eval(o.a, model_completion=True).as_long()))
        assert o.b is not None
        x, y = np_t(self.value(model, o.a)), np_t(self.value(model, o.b))
        with np.errstate(all="ignore"):
            return float({"+": x + y, "-": x - y, "*": x * y, "/": x / y}[o.op])

    def refine(self, model: Any) -> list[Term]:
        """Exact definitions of the abstract operations that `model` gets wrong."""
        fixes: list[Term] = []
        for o in self.ops:
            if o.refined:
                continue
            if not _same(self.value(model, o.result), self.exact_value(o, model)):
                o.refined = True
                fixes.append(o.result == self._exact(o.op, o.a, o.b))
        return fixes


def _same(x: float, y: float) -> bool:
    if math.isnan(x) or math.isnan(y):
        return math.isnan(x) and math.isnan(y)
    return x == y and math.copysign(1.0, x) == math.copysign(1.0, y)


class RealArith(Arith):
    """Exact rationals: no rounding, every value finite; constants are the real type's values."""

    label = "real"

    def const(self, v: float) -> Term:
        r = round_to(v, self.real)
        if not math.isfinite(r):
            raise ValueError(f"non-finite constant {r} has no real value")
        return z3.RealVal(Fraction(r))

    def var(self, name: str) -> Term:
        return z3.Real(name)

    def value(self, model: Any, t: Term) -> float:
        v = model.eval(t, model_completion=True)
        if z3.is_rational_value(v):
            return float(Fraction(v.numerator_as_long(), v.denominator_as_long()))
        return float(v.approx(20).as_fraction())

    def add(self, a: Term, b: Term) -> Term:
        return a + b

    def sub(self, a: Term, b: Term) -> Term:
        return a - b

    def mul(self, a: Term, b: Term) -> Term:
        return a * b

    def div(self, a: Term, b: Term) -> Term:
        return a / b  # z3 leaves x/0 unconstrained: a superset of any rounding model

    def neg(self, a: Term) -> Term:
        return -a

    def lt(self, a: Term, b: Term) -> Term:
        return a < b

    def le(self, a: Term, b: Term) -> Term:
        return a <= b

    def eq(self, a: Term, b: Term) -> Term:
        return a == b

    def is_finite(self, a: Term) -> Term:
        return z3.BoolVal(True)

    def is_nan(self, a: Term) -> Term:
        return z3.BoolVal(False)

    def from_counter(self, c: Term) -> Term:
        return z3.ToReal(z3.BV2Int(c, is_signed=False))


def make_arith(kind: str, real: str) -> Arith:
    """`kind` is 'float' (the spec's IEEE type, products and quotients refined lazily),
    'float-exact' (every operation bit-blasted at once) or 'real'."""
    if kind == "float":
        return LazyFloatArith(real)
    return FloatArith(real) if kind == "float-exact" else RealArith(real)


# ------------------------------------------------------------------ uint32 counters

def counter_const(n: int) -> Term:
    return z3.BitVecVal(n, 32)


def counter_inc_sat(c: Term) -> Term:
    """`t + 1 if t < U32_MAX else t`."""
    return z3.If(c == z3.BitVecVal(U32_MAX, 32), c, c + 1)
