"""Outputs (expression, unit, saturation range, safe value, ramp) and invariants."""

from __future__ import annotations

from .. import ir
from ..errors import Loc, SpecError
from ..ir import Ty
from ..units import fmt
from ..yamlsrc import Map, Node, Scalar, Seq
from .context import ALL, Context, Poisoned, Scope
from .declarations import duration
from .expressions import bool_expr, real_expr, start
from .nodes import check_keys, doc, ident, number, text, unit_of, value_range, want_map


def output_decl(ctx: Context, name: str, key: Scalar, node: Node, index: int) -> None:
    m = want_map(node, f"output '{name}'", key.loc)
    check_keys(m, {"expr", "unit", "range", "safe", "ramp", "doc"}, f"output '{name}'")
    enode = m.get("expr")
    if enode is None:
        raise SpecError(key.loc, f"output '{name}' needs 'expr'")
    scope = Scope("output", signals=ALL, outputs=index)
    e, u = real_expr(ctx, enode, scope, key.loc)
    declared = unit_of(m, m.loc)
    if u is not None and u != declared:
        raise SpecError(start(enode), f"output '{name}' is declared in {fmt(declared)} but its expression is in {fmt(u)}")
    rng = value_range(m, key.loc, required=True, real=ctx.real)
    assert rng is not None
    safe = 0.0 if rng[0] <= 0.0 <= rng[1] else rng[0]
    if (sn := m.get("safe")) is not None:
        safe = number(sn, "safe", m.loc, ctx.real)
        if not (rng[0] <= safe <= rng[1]):
            raise SpecError(sn.loc, f"safe value {safe:g} is outside the range [{rng[0]:g}, {rng[1]:g}]")
    ramp = None
    slot = -1
    if (rn := m.get("ramp")) is not None:
        ramp = ramp_of(ctx, rn, m.loc)
        slot = sum(1 for o in ctx.outputs.values() if o.ramp)
    ctx.outputs[name] = ir.Output(name, index, e, declared, rng[0], rng[1], safe, ramp, slot, doc(m), key.loc)


def ramp_of(ctx: Context, node: Node, loc: Loc) -> ir.Ramp:
    rm = want_map(node, "ramp", loc)
    check_keys(rm, {"shape", "on_ms", "off_ms"}, "ramp")
    snode = rm.get("shape")
    if snode is None:
        raise SpecError(rm.loc, f"ramp needs 'shape' ({', '.join(ir.SHAPES)} or an enum parameter of them)")
    shape = text(snode, "shape", rm.loc)
    shape_param = None
    lit: str | None = shape
    if shape not in ir.SHAPES:
        if shape in ctx.poisoned:
            raise Poisoned(shape)
        p = ctx.params.get(shape)
        if p is None:
            raise SpecError(snode.loc, f"unknown ramp shape '{shape}' (expected {', '.join(ir.SHAPES)} or an enum parameter)")
        if p.kind is not Ty.ENUM or any(mm not in ir.SHAPES for mm in p.members):
            raise SpecError(snode.loc, f"parameter '{shape}' chooses a ramp shape, so it must be an enum of {', '.join(ir.SHAPES)}")
        shape_param, lit = p, None
    on = rm.get("on_ms")
    off = rm.get("off_ms")
    if on is None or off is None:
        raise SpecError(rm.loc, "ramp needs both 'on_ms' and 'off_ms'")
    return ir.Ramp(lit, shape_param, duration(ctx, on, rm.loc), duration(ctx, off, rm.loc), rm.loc)


def invariants(ctx: Context, node: Node | None) -> list[ir.Invariant]:
    if node is None:
        return []
    if not isinstance(node, Seq):
        ctx.errors.append(SpecError(node.loc, "invariants must be a list"))
        return []
    out: list[ir.Invariant] = []
    scope = Scope("invariant", signals=ALL, outputs=ALL)
    for i, item in enumerate(node.items):

        def one(i: int = i, item: Node = item) -> None:
            name = f"inv{i + 1}"
            enode: Node = item
            if isinstance(item, Map):
                check_keys(item, {"name", "expr"}, "an invariant")
                if (nn := item.get("name")) is not None:
                    name = ident(text(nn, "name", item.loc), nn.loc, "invariant name")
                en = item.get("expr")
                if en is None:
                    raise SpecError(item.loc, "invariant needs 'expr'")
                enode = en
            e = bool_expr(ctx, enode, scope, item.loc)
            inv_text = str(enode.value) if isinstance(enode, Scalar) else ""
            out.append(ir.Invariant(name, e, inv_text, enode.loc))

        ctx.attempt(None, one)
    return out

