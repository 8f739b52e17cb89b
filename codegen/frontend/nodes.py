"""Reading values out of located YAML nodes: mappings, keys, numbers, text, names, units and
ranges, each refused with a located message that says how YAML read the value."""

from __future__ import annotations

import math
import re

from ..errors import Loc, SpecError
from ..units import DIMENSIONLESS, Unit, parse_unit
from ..yamlsrc import Map, Node, Scalar, Seq
from .limits import FLOAT32_MAX, LIMITS, finite_in

IDENT = re.compile(r"^[a-z][a-z0-9_]*\Z")  # \Z: `$` would let a trailing newline through
# Names that would collide with C, Python or the expression language.
RESERVED = {
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else",
    "enum", "extern", "float", "for", "goto", "if", "inline", "int", "long", "register",
    "restrict", "return", "short", "signed", "sizeof", "static", "struct", "switch", "typedef",
    "union", "unsigned", "void", "volatile", "while", "bool", "true", "false", "and", "or",
    "not", "then", "in", "is", "def", "class", "from", "import", "pass", "lambda", "with",
    "yield", "assert", "del", "global", "nonlocal", "raise", "try", "except", "finally",
    "elif", "none", "self", "min", "max", "abs", "sum", "clamp", "prev", "lowpass", "valid",
    "settled", "peak", "crosses_up", "crosses_down", "rising", "falling", "inputs_valid", "held",
    "np", "math", "state", "params", "inputs", "outputs",
}


def want_map(node: Node | None, what: str, loc: Loc) -> Map:
    if not isinstance(node, Map):
        raise SpecError(node.loc if node else loc, f"{what} must be a mapping")
    return node


def check_keys(m: Map, allowed: set[str], what: str) -> None:
    for key, (k, _) in m.entries.items():
        if key not in allowed:
            raise SpecError(
                k.loc, f"unknown key '{key}' in {what} (expected one of: {', '.join(sorted(allowed))})"
            )


def scalar(node: Node | None, what: str, loc: Loc) -> Scalar:
    if not isinstance(node, Scalar):
        raise SpecError(node.loc if node else loc, f"{what} must be a single value")
    return node


def number(node: Node | None, what: str, loc: Loc, real: str = "float64") -> float:
    """A finite number, representable in the spec's arithmetic `real`."""
    s = scalar(node, what, loc)
    reading = s.yaml_reading()
    if isinstance(s.value, bool) or not isinstance(s.value, (int, float)):
        if reading is None:
            raise SpecError(s.loc, f"{what} must be a number, not '{s.raw if s.plain else s.value}'")
        if isinstance(s.value, str) and _in_range(float(s.value), real):
            raise SpecError(s.loc, f"{what} must be a number: {reading}")
        if isinstance(s.value, bool):
            raise SpecError(s.loc, f"{what} must be a number, but YAML 1.1 reads unquoted {s.raw} as the boolean "
                                   f"{str(s.value).lower()}")
        v = float(str(s.value))  # too large as well as read as text: the range is the message
    else:
        try:
            v = float(s.value)
        except OverflowError:  # an integer beyond any float: the range message below
            v = math.inf
    if math.isnan(v):
        raise SpecError(s.loc, f"{what} must not be NaN")
    if math.isinf(v) and s.raw.lower().lstrip("+-") == ".inf":
        raise SpecError(s.loc, f"{what} must be finite")
    if math.isinf(v):
        raise SpecError(s.loc, f"{what} {s.raw} is beyond the range of a 64-bit float")
    if not finite_in(real, v):
        raise SpecError(s.loc, f"{what} {s.raw} is beyond the float32 range of this spec "
                               f"(largest magnitude {FLOAT32_MAX:.7g}; or give 'real: float64')")
    return v


def _in_range(v: float, real: str) -> bool:
    return not math.isinf(v) and finite_in(real, v)


def flag(node: Node | None, what: str, loc: Loc) -> bool:
    """A YAML boolean (`true` / `false`)."""
    s = scalar(node, what, loc)
    if not isinstance(s.value, bool):
        raise SpecError(s.loc, f"{what} must be true or false")
    return s.value


def text(node: Node | None, what: str, loc: Loc) -> str:
    s = scalar(node, what, loc)
    if isinstance(s.value, bool):
        raise SpecError(s.loc, f"{what} must be text, but YAML 1.1 reads unquoted {s.raw} as the boolean "
                               f"{str(s.value).lower()}: quote it (\"{s.raw}\")")
    if s.value is None:
        raise SpecError(s.loc, f"{what} must be text")
    return s.raw if s.plain and not isinstance(s.value, str) else str(s.value)


def ident(name: str, loc: Loc, what: str) -> str:
    if not IDENT.match(name):
        raise SpecError(loc, f"{what} '{name}' must be lower_case letters, digits and '_'")
    check_length(name, loc, what)
    if name in RESERVED:
        raise SpecError(loc, f"{what} '{name}' is a reserved word")
    if "__" in name:
        raise SpecError(loc, f"{what} '{name}' must not contain '__' (reserved for generated names)")
    return name


def check_length(name: str, loc: Loc, what: str) -> None:
    if len(name) > LIMITS.name:
        raise SpecError(loc, f"{what} '{name[:20]}...' has {len(name)} characters, more than {LIMITS.name}")


def unit_of(m: Map, loc: Loc) -> Unit:
    node = m.get("unit")
    if node is None:
        return DIMENSIONLESS
    t = text(node, "unit", loc)
    try:
        return parse_unit(t)
    except ValueError as exc:
        raise SpecError(node.loc, f"bad unit '{t}': {exc}") from None


def value_range(m: Map, loc: Loc, required: bool, real: str) -> tuple[float, float] | None:
    node = m.get("range")
    if node is None:
        if required:
            raise SpecError(loc, "missing 'range: [lo, hi]'")
        return None
    if not isinstance(node, Seq) or len(node.items) != 2:
        raise SpecError(node.loc, "range must be a list of two numbers [lo, hi]")
    lo = number(node.items[0], "range lower bound", node.loc, real)
    hi = number(node.items[1], "range upper bound", node.loc, real)
    if lo > hi:
        raise SpecError(node.loc, f"range lower bound {lo:g} is above the upper bound {hi:g}")
    return lo, hi


def doc(m: Map) -> str:
    node = m.get("doc")
    return str(node.value) if isinstance(node, Scalar) and node.value is not None else ""
