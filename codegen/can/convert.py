"""Unit conversions a CAN binding may declare, such as `convert: "rad/s -> deg/s"`.

Only conversions between units of one dimension with a fixed factor (no offset): the DBC
unit's value times the factor is the spec unit's value.
"""

from __future__ import annotations

import math

from gaitspec.units import Unit, parse_unit

# symbol -> (dimension, size in the dimension's base unit)
_SYMBOLS: dict[str, tuple[str, float]] = {
    "rad": ("angle", 1.0),
    "deg": ("angle", math.pi / 180.0),
    "rev": ("angle", 2.0 * math.pi),
    "s": ("time", 1.0),
    "ms": ("time", 1e-3),
    "min": ("time", 60.0),
    "N": ("force", 1.0),
    "kN": ("force", 1e3),
    "Nm": ("torque", 1.0),
    "mNm": ("torque", 1e-3),
    "V": ("voltage", 1.0),
    "mV": ("voltage", 1e-3),
    "uV": ("voltage", 1e-6),
}


def _dims(u: Unit) -> tuple[dict[str, int], float]:
    dims: dict[str, int] = {}
    size = 1.0
    for symbol, exp in u:
        if symbol not in _SYMBOLS:
            raise ValueError(f"no conversion is known for '{symbol}' (known: {', '.join(sorted(_SYMBOLS))})")
        dim, s = _SYMBOLS[symbol]
        dims[dim] = dims.get(dim, 0) + exp
        size *= s**exp
    return {d: e for d, e in dims.items() if e}, size


def conversion_factor(src: str, dst: str) -> float:
    """The factor f with value_in_dst = f * value_in_src; ValueError if the units do not convert."""
    a, b = parse_unit(src), parse_unit(dst)
    if a == b:
        return 1.0
    da, sa = _dims(a)
    db_, sb = _dims(b)
    if da != db_:
        raise ValueError(f"'{src}' and '{dst}' measure different things")
    return sa / sb


def parse_conversion(text: str) -> tuple[str, str]:
    """`"FROM -> TO"` as its two unit strings; ValueError if it is not of that form."""
    parts = text.split("->")
    if len(parts) != 2 or not parts[0].strip() or not parts[1].strip():
        raise ValueError("a conversion is written \"FROM -> TO\", e.g. \"rad/s -> deg/s\"")
    return parts[0].strip(), parts[1].strip()
