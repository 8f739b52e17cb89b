"""What the frontend accepts: the nesting and sizes of expressions and arrays, and the range
of numbers. A real spec stays far below these; beyond them the frontend refuses with a located
error, so that a spec that validates always compiles in both backends (the generated Python
nests one parenthesis per operator and CPython's parser stops at 200; clang stops at 256)."""

from __future__ import annotations

from dataclasses import dataclass

from ..exprparse import ParseLimits

FLOAT32_MAX = 3.4028234663852886e38
# Values from here on round to infinity in float32 (FLOAT32_MAX plus half an ulp).
FLOAT32_OVERFLOW = 2.0**128 - 2.0**103


@dataclass(frozen=True)
class Limits:
    nesting: int = 32  # parentheses and calls nested in one another
    ifs: int = 16  # `if` nested in `if`
    prefix: int = 16  # unary `-` (or `not`) in a row
    terms: int = 100  # operands in one chain of binary operators (a + b + ...)
    array: int = 100  # elements of an array input (sum() of it adds them one by one)
    depth: int = 120  # depth of a checked expression, after sum() and detectors are expanded
    yaml_depth: int = 64  # nesting of YAML collections
    name: int = 63  # characters of a name: C99's significant length, and the spec name names files

    def parse_limits(self) -> ParseLimits:
        return ParseLimits(nesting=self.nesting, ifs=self.ifs, prefix=self.prefix, terms=self.terms)


LIMITS = Limits()


def finite_in(real: str, value: float) -> bool:
    """Whether `value` is a finite number in the spec's arithmetic (float32 or float64)."""
    bound = FLOAT32_OVERFLOW if real == "float32" else float("inf")
    return abs(value) < bound
