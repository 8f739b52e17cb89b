"""Spec file -> typed IR: parse, validate, resolve names, check types, units and causality.

The passes, one module each: `nodes` (values out of located YAML), `declarations` (inputs,
parameters, overrides, signals), `machines`, `outputs` (with invariants), `safety` (bounds and
source groups),
`expressions` and `checking` (names, types, units of an expression), `lowering` (sugar into
core IR forms, and the slots of stateful calls), `limits` (what the frontend accepts) and
`driver` (the order of the passes). Every error names the file, line and column of the
offending key or expression; a declaration that fails poisons its name, so that its uses
stay silent and one mistake gives one message.
"""

from __future__ import annotations

from .declarations import parse_overrides
from .driver import FORMAT, TOP_KEYS, load_spec, parse_spec
from .limits import FLOAT32_MAX, LIMITS, Limits
from .nodes import RESERVED

__all__ = [
    "FLOAT32_MAX", "FORMAT", "LIMITS", "RESERVED", "TOP_KEYS", "Limits", "load_spec", "parse_overrides",
    "parse_spec",
]
