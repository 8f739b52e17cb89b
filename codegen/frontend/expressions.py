"""Expression strings in the spec: parsed within the limits, located, then checked."""

from __future__ import annotations

from collections.abc import Callable

from .. import ir
from ..errors import Loc, SpecError
from ..exprparse import Ast, ParseError, depth, parse_expr
from ..ir import Ty
from ..yamlsrc import Node, Scalar
from .checking import Checker, Typed
from .context import Context, Scope
from .nodes import scalar


def parse(ctx: Context, node: Node, where: Loc) -> tuple[Ast, Callable[[int], Loc]]:
    s = scalar(node, "an expression", where)
    if isinstance(s.value, bool):
        if s.plain and s.raw.lower() not in ("true", "false"):
            raise SpecError(s.loc, f"YAML 1.1 reads unquoted {s.raw} as the boolean {str(s.value).lower()}: "
                                   "in an expression, write true or false")
        text = "true" if s.value else "false"
    elif s.value is None:
        raise SpecError(s.loc, "empty expression")
    else:
        text = s.raw if s.plain and not isinstance(s.value, str) else str(s.value)

    def at(offset: int) -> Loc:
        return s.loc if s.text_offset is None else s.loc.shifted(s.text_offset + offset)

    try:
        ast = parse_expr(text, ctx.limits.parse_limits())
    except ParseError as exc:
        raise SpecError(at(exc.offset), f"syntax error in expression: {exc.message}") from None
    levels, deepest = depth(ast)
    if levels > ctx.limits.depth:
        raise SpecError(at(deepest.pos), f"this expression nests more than {ctx.limits.depth} levels deep "
                                         "(the limit): define signals for parts of it")
    return ast, at


def expr(ctx: Context, node: Node, scope: Scope, where: Loc) -> Typed:
    ast, at = parse(ctx, node, where)
    return Checker(ctx, scope, at).check(ast)


def start(node: Node) -> Loc:
    """Where the text of an expression starts (after an opening quote)."""
    if isinstance(node, Scalar) and node.text_offset:
        return node.loc.shifted(node.text_offset)
    return node.loc


def real_expr(ctx: Context, node: Node, scope: Scope, where: Loc) -> Typed:
    e, u = expr(ctx, node, scope, where)
    if e.ty is not Ty.REAL:
        raise SpecError(start(node), f"expected a number here, but the expression is {e.ty.value}")
    return e, u


def bool_expr(ctx: Context, node: Node, scope: Scope, where: Loc) -> ir.Expr:
    e, _ = expr(ctx, node, scope, where)
    if e.ty is not Ty.BOOL:
        raise SpecError(start(node), f"expected a condition (bool) here, but the expression is {e.ty.value}")
    return e
