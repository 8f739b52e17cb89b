"""Declarations: inputs, parameters (and their command-line overrides), signals, durations."""

from __future__ import annotations

import math
import re
from dataclasses import replace

from .. import ir
from ..errors import Loc, SpecError
from ..ir import Ty
from ..units import DIMENSIONLESS, Unit, fmt
from ..yamlsrc import Map, Node, Scalar, Seq
from .context import Context, Poisoned, Scope
from .expressions import expr
from .nodes import IDENT, check_keys, check_length, doc, flag, number, scalar, text, unit_of, value_range, want_map


def input_decl(ctx: Context, name: str, key: Scalar, node: Node, index: int) -> None:
    if name.endswith("_age_ms"):
        raise SpecError(key.loc, f"input name '{name}' ends in '_age_ms', which names the age of an input in traces and C")
    m = want_map(node, f"input '{name}'", key.loc)
    check_keys(m, {"type", "shape", "unit", "range", "fresh_ms", "doc"}, f"input '{name}'")
    kind = Ty.REAL
    if (t := m.get("type")) is not None:
        tname = text(t, "type", m.loc)
        if tname not in ("real", "bool"):
            raise SpecError(t.loc, f"input type must be real or bool, not '{tname}'")
        kind = Ty.BOOL if tname == "bool" else Ty.REAL
    size: int | None = None
    if (sh := m.get("shape")) is not None:
        if not isinstance(sh, Seq) or len(sh.items) != 1:
            raise SpecError(sh.loc, "shape must be a one-element list such as [8]")
        n = number(sh.items[0], "array length", sh.loc, ctx.real)
        if n != int(n) or not (1 <= n <= ctx.limits.array):
            raise SpecError(sh.items[0].loc, f"array length must be an integer from 1 to {ctx.limits.array} (the limit)")
        size = int(n)
    fresh = m.get("fresh_ms")
    if fresh is None:
        raise SpecError(key.loc, f"input '{name}' needs 'fresh_ms' (its freshness deadline)")
    fresh_ms = number(fresh, "fresh_ms", m.loc, ctx.real)
    if not (0 <= fresh_ms <= 60000):
        raise SpecError(fresh.loc, "fresh_ms must be within [0, 60000]")
    rng = value_range(m, key.loc, required=kind is Ty.REAL, real=ctx.real)
    if kind is Ty.BOOL and rng is not None:
        raise SpecError(m.key_loc("range"), "a bool input has no range")
    ctx.inputs[name] = ir.Input(
        name, index, kind, size, unit_of(m, m.loc), rng[0] if rng else None,
        rng[1] if rng else None, fresh_ms, doc(m), key.loc,
    )


def param_decl(ctx: Context, name: str, key: Scalar, node: Node, index: int) -> None:
    m = want_map(node, f"parameter '{name}'", key.loc)
    check_keys(m, {"type", "enum", "default", "range", "unit", "live", "doc"}, f"parameter '{name}'")
    live = flag(ln, "live", m.loc) if (ln := m.get("live")) is not None else False
    dnode = m.get("default")
    if dnode is None:
        raise SpecError(key.loc, f"parameter '{name}' needs a 'default'")
    if (en := m.get("enum")) is not None:
        if not isinstance(en, Seq) or len(en.items) < 2:
            raise SpecError(en.loc, "enum must list at least two members")
        members: list[str] = []
        for item in en.items:
            member = text(item, "enum member", en.loc)
            if not IDENT.match(member):
                raise SpecError(item.loc, f"enum member '{member}' must be lower_case letters, digits and '_'")
            check_length(member, item.loc, "enum member")
            if member in members:
                raise SpecError(item.loc, f"duplicate enum member '{member}'")
            members.append(member)
        default = text(dnode, "default", m.loc)
        if default not in members:
            raise SpecError(dnode.loc, f"default '{default}' is not one of {members}")
        ctx.params[name] = ir.Param(
            name, index, Ty.ENUM, float(members.index(default)), 0, len(members) - 1,
            DIMENSIONLESS, tuple(members), doc(m), key.loc, live,
        )
        return
    tnode = m.get("type")
    if tnode is not None and text(tnode, "type", m.loc) == "bool":
        d = scalar(dnode, "default", m.loc)
        if not isinstance(d.value, bool):
            raise SpecError(d.loc, "a bool parameter's default must be true or false")
        ctx.params[name] = ir.Param(
            name, index, Ty.BOOL, float(d.value), 0, 1, DIMENSIONLESS, (), doc(m), key.loc, live
        )
        return
    if tnode is not None and text(tnode, "type", m.loc) != "real":
        raise SpecError(tnode.loc, "parameter type must be real or bool (or give 'enum')")
    rng = value_range(m, key.loc, required=True, real=ctx.real)
    assert rng is not None
    default_v = number(dnode, "default", m.loc, ctx.real)
    if not (rng[0] <= default_v <= rng[1]):
        raise SpecError(dnode.loc, f"default {default_v:g} is outside the range [{rng[0]:g}, {rng[1]:g}]")
    ctx.params[name] = ir.Param(
        name, index, Ty.REAL, default_v, rng[0], rng[1], unit_of(m, m.loc), (), doc(m), key.loc, live
    )


def apply_overrides(ctx: Context, overrides: dict[str, str]) -> None:
    for name, value in overrides.items():
        if name in ctx.poisoned:
            continue  # its declaration's error is reported
        p = ctx.params.get(name)
        if p is None:
            raise SpecError(None, f"--set {name}: no such parameter (have: {', '.join(ctx.params)})")
        ctx.params[name] = override(p, value)


def signal_decl(ctx: Context, name: str, key: Scalar, node: Node, index: int) -> None:
    doc_text = ""
    unit_decl: Unit | None = None
    if isinstance(node, Map):
        check_keys(node, {"expr", "unit", "doc"}, f"signal '{name}'")
        expr_node = node.get("expr")
        if expr_node is None:
            raise SpecError(key.loc, f"signal '{name}' needs 'expr'")
        doc_text = doc(node)
        if node.get("unit") is not None:
            unit_decl = unit_of(node, node.loc)
    else:
        expr_node = node
    scope = Scope("signal", signals=index, outputs=0, stateful=True)
    e, u = expr(ctx, expr_node, scope, key.loc)
    unit = u if u is not None else (unit_decl or DIMENSIONLESS)
    if unit_decl is not None and e.ty is Ty.REAL and unit != unit_decl:
        raise SpecError(expr_node.loc, f"signal '{name}' is declared in {fmt(unit_decl)} but its expression is in {fmt(unit)}")
    if e.ty is Ty.ENUM:
        raise SpecError(expr_node.loc, "a signal cannot hold an enum value")
    ctx.signals[name] = ir.Signal(name, index, e.ty, unit, e, doc_text, key.loc)


def duration(ctx: Context, node: Node, where: Loc) -> ir.Duration:
    """A time in ms: a literal or a real parameter with unit ms."""
    s = scalar(node, "duration", where)
    if isinstance(s.value, (int, float)) and not isinstance(s.value, bool):
        v = float(s.value) if not isinstance(s.value, int) or abs(s.value) <= 600001 else math.inf
        if not (0 <= v <= 600000) or math.isnan(v):
            raise SpecError(s.loc, "durations must be within [0, 600000] ms")
        return ir.Duration(v, None, s.loc)
    if isinstance(s.value, str):
        if (reading := s.yaml_reading()) is not None:
            raise SpecError(s.loc, f"a duration must be a number of ms or a parameter: {reading}")
        if s.value in ctx.poisoned:
            raise Poisoned(s.value)
        p = ctx.params.get(s.value)
        if p is None:
            raise SpecError(s.loc, f"unknown parameter '{s.value}' (a duration is a number of ms or a parameter)")
        if p.kind is not Ty.REAL or p.unit != (("ms", 1),):
            raise SpecError(s.loc, f"parameter '{p.name}' used as a duration must be real with unit ms")
        if p.lo < 0:
            raise SpecError(s.loc, f"parameter '{p.name}' used as a duration must have a range >= 0")
        return ir.Duration(None, p, s.loc)
    raise SpecError(s.loc, "a duration is a number of ms or the name of a parameter in ms")


# A `--set` number as a spec writes one: decimal digits, a point, an exponent (ASCII only).
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?", re.ASCII)


def override(p: ir.Param, value: str) -> ir.Param:
    where = f"--set {p.name}={value}"
    if p.kind is Ty.ENUM:
        if value not in p.members:
            raise SpecError(None, f"{where}: expected one of {', '.join(p.members)}")
        return replace(p, default=float(p.members.index(value)))
    if p.kind is Ty.BOOL:
        if value.lower() not in ("true", "false", "1", "0"):
            raise SpecError(None, f"{where}: expected true or false")
        return replace(p, default=1.0 if value.lower() in ("true", "1") else 0.0)
    if not _NUMBER.fullmatch(value):
        # float() would also take '1_0', other scripts' digits, 'infinity': a spec's numbers do not
        finite = value.lower().lstrip("+-") in ("nan", "inf", "infinity")
        raise SpecError(None, f"{where}: {'not a finite number' if finite else 'not a number'} "
                              f"(give one within [{p.lo:g}, {p.hi:g}])")
    v = float(value)
    if math.isinf(v):
        raise SpecError(None, f"{where}: beyond the range of a 64-bit float")
    if not (p.lo <= v <= p.hi):
        raise SpecError(None, f"{where}: outside the range [{p.lo:g}, {p.hi:g}]")
    return replace(p, default=v)


def parse_overrides(pairs: list[str]) -> dict[str, str]:
    """`NAME=VALUE` pairs by name; a name given twice is refused (which one was meant?)."""
    out: dict[str, str] = {}
    for pair in pairs:
        if "=" not in pair:
            raise SpecError(None, f"--set {pair}: expected NAME=VALUE")
        k, v = (x.strip() for x in pair.split("=", 1))
        if not k:
            raise SpecError(None, f"--set {pair}: expected NAME=VALUE (no name before '=')")
        if k in out:
            raise SpecError(None, f"--set {k}: given twice ({k}={out[k]} and {k}={v}): give each parameter once")
        out[k] = v
    return out
