"""The safety section: the fault bound, torque-rate bounds (each optionally limited to the
parameter configurations a condition selects) and the groups of redundant detection sources."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial

from .. import ir
from ..errors import Loc, SpecError
from ..ir import Ty
from ..yamlsrc import Map, Node, Seq
from .context import ALL, Context, Poisoned, Scope
from .expressions import bool_expr
from .nodes import check_keys, ident, number, text, want_map


@dataclass
class Safety:
    fault_bound_ms: float | None = None
    max_rate: dict[str, float] = field(default_factory=dict)
    max_rate_when: dict[str, ir.Expr] = field(default_factory=dict)
    sources: list[ir.SourceGroup] = field(default_factory=list)


def safety(ctx: Context, node: Node | None, loc: Loc) -> Safety:
    out = Safety()
    if node is None:
        return out
    m = want_map(node, "safety", loc)
    check_keys(m, {"fault_bound_ms", "max_rate", "sources"}, "safety")
    if (b := m.get("fault_bound_ms")) is not None:
        out.fault_bound_ms = number(b, "fault_bound_ms", m.loc, ctx.real)
    if (r := m.get("max_rate")) is not None:
        rm = want_map(r, "max_rate", m.loc)
        for name, (k, v) in rm.entries.items():
            ctx.attempt(None, partial(_max_rate, ctx, out, name, k.loc, v, rm.loc))
    if (s := m.get("sources")) is not None:
        sm = want_map(s, "sources", m.loc)
        for name, (k, v) in sm.entries.items():
            ctx.attempt(None, partial(_group, ctx, out, name, k.loc, v))
    return out


def _max_rate(ctx: Context, out: Safety, name: str, key: Loc, node: Node, where: Loc) -> None:
    if name in ctx.poisoned:
        return
    if name not in ctx.outputs:
        raise SpecError(key, f"max_rate names unknown output '{name}'")
    limit_node: Node = node
    if isinstance(node, Map):
        check_keys(node, {"limit", "when"}, f"max_rate of '{name}'")
        if (ln := node.get("limit")) is None:
            raise SpecError(node.loc, f"max_rate of '{name}' needs 'limit' (and optionally 'when')")
        limit_node = ln
        if (w := node.get("when")) is not None:
            out.max_rate_when[name] = _when(ctx, w, node.loc)
    limit = number(limit_node, "max_rate", where, ctx.real)
    if limit < 0:
        raise SpecError(limit_node.loc, f"max_rate of '{name}' must not be negative")
    out.max_rate[name] = limit


# What a `when` may be built of: it chooses configurations, so it reads parameters that select
# behaviour (enum and bool), never a value that changes while the controller runs.
_WHEN_NODES = (ir.Const, ir.EnumIs, ir.Unary, ir.Binary, ir.Cond)


def _when(ctx: Context, node: Node, where: Loc) -> ir.Expr:
    e = bool_expr(ctx, node, Scope("invariant", signals=ALL, outputs=ALL), where)
    for sub in ir.walk(e):
        if isinstance(sub, _WHEN_NODES) or (isinstance(sub, ir.ParamRef) and sub.param.kind is Ty.BOOL):
            continue
        raise SpecError(sub.loc, f"a max_rate 'when' reads only enum and bool parameters (it selects the "
                                 f"configurations the bound holds in), not {_what(sub)}")
    return e


def _what(e: ir.Expr) -> str:
    if isinstance(e, ir.InputElem):
        return f"input '{e.input.name}'"
    if isinstance(e, ir.ParamRef):
        return f"the real parameter '{e.param.name}'"
    if isinstance(e, ir.SignalRef):
        return f"signal '{e.signal.name}' (write the parameter comparison itself)"
    if isinstance(e, (ir.InState, ir.StateOut)):
        return f"machine '{e.machine.name}'"
    if isinstance(e, (ir.OutputRef, ir.Settled)):
        return f"output '{e.output.name}'"
    if isinstance(e, ir.Valid):
        return f"the validity of input '{e.input.name}'"
    return "a value computed while running"


def _group(ctx: Context, out: Safety, name: str, key: Loc, node: Node) -> None:
    ident(name, key, "source group")
    if not isinstance(node, Seq):
        raise SpecError(node.loc, f"source group '{name}' must be a list of alternatives "
                                  "(each an input or a list of inputs)")
    if not node.items:
        raise SpecError(node.loc, f"source group '{name}' is an empty list: give at least two alternatives")
    seen: dict[str, Loc] = {}
    alternatives: list[tuple[ir.Input, ...]] = []
    for alt in node.items:
        names = alt.items if isinstance(alt, Seq) else [alt]
        if not names:
            raise SpecError(alt.loc, f"an alternative of source group '{name}' is an empty list: "
                                     "give an input or a list of inputs")
        inputs: list[ir.Input] = []
        for n in names:
            iname = text(n, f"an input of source group '{name}'", alt.loc)
            if iname in ctx.poisoned:
                raise Poisoned(iname)
            inp = ctx.inputs.get(iname)
            if inp is None:
                raise SpecError(n.loc, f"source group '{name}' names unknown input '{iname}'")
            if iname in seen:
                first = seen[iname]
                at = f"column {first.col}" if first.line == n.loc.line else f"line {first.line}"
                raise SpecError(n.loc, f"input '{iname}' is twice in source group '{name}' (first at {at})")
            seen[iname] = n.loc
            inputs.append(inp)
        alternatives.append(tuple(inputs))
    if len(alternatives) < 2:
        raise SpecError(node.loc, f"source group '{name}' has one alternative: a group needs at least two")
    out.sources.append(ir.SourceGroup(name, tuple(alternatives), key))
