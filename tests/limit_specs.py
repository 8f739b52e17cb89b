"""Specs at and just beyond the frontend's limits (gaitspec.frontend.LIMITS): the deepest a
spec may nest is also what the backends must compile."""

from __future__ import annotations

from gaitspec.frontend import LIMITS

TEMPLATE = """\
gaitspec: 1
name: lim
rate_hz: 100
inputs:
  a: {{range: [0, 1], fresh_ms: 20}}
  f: {{shape: [{n}], range: [0, 1], fresh_ms: 20}}
signals:
  s: "{signal}"
machines:
  m: {{initial: x, states: [x]}}
outputs:
  y: {{expr: "{output}", range: [0, 1]}}
"""


def limit_spec(signal: str, n: int = 8, output: str = "0") -> str:
    """A one-machine spec whose signal `s` (line 8) and output `y` (line 12) are given."""
    return TEMPLATE.format(signal=signal, n=n, output=output)


def _times(k: int) -> str:
    """`a * (a * ( ... sum(f) ... ))`, k factors deep around the sum of the whole array."""
    return "a * (" * k + "sum(f)" + ")" * k


# The deepest expressions the frontend accepts, one per limit (each compiles in both backends).
DEEPEST = {
    "parentheses": limit_spec("(" * LIMITS.nesting + "a" + ")" * LIMITS.nesting + " > 0"),
    "calls": limit_spec("abs(" * LIMITS.nesting + "a" + ")" * LIMITS.nesting + " > 0"),
    "operands": limit_spec(" + ".join(["a"] * (LIMITS.terms - 1)) + " > 0"),
    "ifs": limit_spec("(" + "if a > 0 then " * LIMITS.ifs + "a" + " else a" * LIMITS.ifs + ") > 0"),
    "minus": limit_spec("-" * LIMITS.prefix + "a > 0"),
    "nots": limit_spec("not " * LIMITS.prefix + "a > 0"),
    "array": limit_spec("sum(f) > 0", n=LIMITS.array),
    # sum() of the largest array under factors, as deep as a checked expression may be
    "depth": limit_spec(_times(LIMITS.depth - LIMITS.array - 1) + " > 0", n=LIMITS.array),
    "output_depth": limit_spec("a > 0", n=LIMITS.array, output=_times(LIMITS.depth - LIMITS.array)),
}
