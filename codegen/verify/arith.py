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
from fractions import Fraction
from typing import Any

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
        # Through the bit pattern: exact for every value, NaN and signed zero included.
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
    """`kind` is 'float' (the spec's IEEE type) or 'real'."""
    return FloatArith(real) if kind == "float" else RealArith(real)


# ------------------------------------------------------------------ uint32 counters

def counter_const(n: int) -> Term:
    return z3.BitVecVal(n, 32)


def counter_inc_sat(c: Term) -> Term:
    """`t + 1 if t < U32_MAX else t`."""
    return z3.If(c == z3.BitVecVal(U32_MAX, 32), c, c + 1)
