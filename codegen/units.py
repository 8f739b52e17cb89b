"""Physical units as products of named symbols with integer exponents.

A unit string such as "N", "deg/s", "N*m", "m/s^2" or "1" parses to a mapping from symbol to
exponent. Only equality and products/quotients are needed: the checker rejects sums and
comparisons of unlike units and derives the unit of a product.
"""

from __future__ import annotations

import re

Unit = tuple[tuple[str, int], ...]
DIMENSIONLESS: Unit = ()

_SYMBOL = re.compile(r"[A-Za-z%][A-Za-z0-9_%]*")


def _normal(exps: dict[str, int]) -> Unit:
    return tuple(sorted((s, e) for s, e in exps.items() if e != 0))


def parse_unit(text: str) -> Unit:
    """Parse a unit string; raises ValueError with a short reason."""
    text = text.strip()
    if text in ("", "1"):
        return DIMENSIONLESS
    exps: dict[str, int] = {}
    sign = 1
    pos = 0
    expect_symbol = True
    while pos < len(text):
        ch = text[pos]
        if ch.isspace():
            pos += 1
            continue
        if expect_symbol:
            if ch == "1" and sign == 1 and not exps:
                pos += 1
                expect_symbol = False
                continue
            m = _SYMBOL.match(text, pos)
            if not m:
                raise ValueError(f"expected a unit symbol at '{text[pos:]}'")
            symbol = m.group(0)
            pos = m.end()
            power = 1
            if pos < len(text) and text[pos] == "^":
                m2 = re.compile(r"\^(-?\d+)").match(text, pos)
                if not m2:
                    raise ValueError("expected an integer exponent after '^'")
                power = int(m2.group(1))
                pos = m2.end()
            exps[symbol] = exps.get(symbol, 0) + sign * power
            expect_symbol = False
        else:
            if ch == "*":
                sign = 1
            elif ch == "/":
                sign = -1
            else:
                raise ValueError(f"unexpected '{ch}' in unit")
            pos += 1
            expect_symbol = True
    if expect_symbol:
        raise ValueError("unit ends with an operator")
    return _normal(exps)


def mul(a: Unit, b: Unit) -> Unit:
    exps = dict(a)
    for s, e in b:
        exps[s] = exps.get(s, 0) + e
    return _normal(exps)


def div(a: Unit, b: Unit) -> Unit:
    return mul(a, tuple((s, -e) for s, e in b))


def fmt(u: Unit) -> str:
    if not u:
        return "1"
    num = [s if e == 1 else f"{s}^{e}" for s, e in u if e > 0]
    den = [s if e == -1 else f"{s}^{-e}" for s, e in u if e < 0]
    top = "*".join(num) if num else "1"
    return top + "".join("/" + d for d in den)
