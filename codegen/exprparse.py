"""The expression grammar of guards, signals, outputs and invariants.

A hand-written recursive-descent parser; nothing is ever passed to `eval`. Precedence, lowest
first:

    expr    := if_expr | implies
    if_expr := 'if' expr 'then' expr 'else' expr
    implies := or ('->' implies)?
    or      := and ('or' and)*
    and     := not ('and' not)*
    not     := 'not' not | compare
    compare := sum (('<' | '<=' | '>' | '>=' | '==' | '!=') sum)?
    sum     := product (('+' | '-') product)*
    product := unary (('*' | '/') unary)*
    unary   := '-' unary | postfix
    postfix := atom ('[' INT (':' INT)? ']')?
    atom    := NUMBER | 'true' | 'false' | NAME ('.' NAME)? | NAME '(' args ')' | '(' expr ')'
"""

from __future__ import annotations

import re
from dataclasses import dataclass

KEYWORDS = {"and", "or", "not", "if", "then", "else", "true", "false"}


class ParseError(Exception):
    def __init__(self, offset: int, message: str) -> None:
        super().__init__(message)
        self.offset = offset
        self.message = message


@dataclass(frozen=True)
class Tok:
    kind: str  # 'num', 'name', 'op', 'end'
    text: str
    pos: int


_TOKEN = re.compile(
    r"\s*(?:(?P<num>(?:\d+\.\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<op>->|<=|>=|==|!=|[-+*/<>()\[\],.:]))"
)


def tokenize(text: str) -> list[Tok]:
    toks: list[Tok] = []
    pos = 0
    while True:
        while pos < len(text) and text[pos].isspace():
            pos += 1
        if pos >= len(text):
            toks.append(Tok("end", "", pos))
            return toks
        m = _TOKEN.match(text, pos)
        if not m or m.lastgroup is None:
            raise ParseError(pos, f"unexpected character '{text[pos]}'")
        kind = m.lastgroup
        start = m.start(kind)
        toks.append(Tok(kind, m.group(kind), start))
        pos = m.end()


# ---- syntax tree (positions are offsets into the expression text) ----


@dataclass(frozen=True)
class Ast:
    pos: int


@dataclass(frozen=True)
class Num(Ast):
    value: float
    text: str


@dataclass(frozen=True)
class Bool(Ast):
    value: bool


@dataclass(frozen=True)
class Name(Ast):
    name: str
    attr: str | None = None  # machine.state or machine.key


@dataclass(frozen=True)
class Index(Ast):
    base: Ast
    lo: int
    hi: int | None  # None: a single element; else the slice [lo:hi]


@dataclass(frozen=True)
class Call(Ast):
    func: str
    args: tuple[Ast, ...]


@dataclass(frozen=True)
class Unary(Ast):
    op: str  # '-' or 'not'
    arg: Ast


@dataclass(frozen=True)
class Binary(Ast):
    op: str
    left: Ast
    right: Ast


@dataclass(frozen=True)
class IfElse(Ast):
    cond: Ast
    then: Ast
    other: Ast


@dataclass(frozen=True)
class ParseLimits:
    """How much nesting the parser accepts; beyond it, a located ParseError (never recursion)."""

    nesting: int = 32  # parentheses and calls inside one another
    ifs: int = 16  # `if` inside `if`
    prefix: int = 16  # `-` and `not` in a row
    terms: int = 100  # operands in one chain of binary operators


_BINARY = {"->": 1, "or": 2, "and": 3, "<": 5, "<=": 5, ">": 5, ">=": 5, "==": 5, "!=": 5,
           "+": 6, "-": 6, "*": 7, "/": 7}
_COMPARE = 5
_NOT = 4  # `not` binds looser than comparisons: `not a < b` is `not (a < b)`


class _Parser:
    """Precedence climbing. Operator chains and prefix runs are loops; only parentheses, calls
    and `if` recurse, and each of those is counted against the limits."""

    def __init__(self, text: str, limits: ParseLimits) -> None:
        self.toks = tokenize(text)
        self.i = 0
        self.limits = limits
        self.nesting = 0
        self.ifs = 0

    @property
    def tok(self) -> Tok:
        return self.toks[self.i]

    def take(self) -> Tok:
        t = self.toks[self.i]
        self.i += 1
        return t

    def at(self, text: str) -> bool:
        t = self.tok
        return t.kind in ("op", "name") and t.text == text

    def expect(self, text: str) -> Tok:
        if not self.at(text):
            raise ParseError(self.tok.pos, f"expected '{text}' but found {self._describe()}")
        return self.take()

    def _describe(self) -> str:
        t = self.tok
        return "the end of the expression" if t.kind == "end" else f"'{t.text}'"

    def _binop(self) -> int:
        """The precedence of the binary operator at the cursor, or 0."""
        t = self.tok
        if t.kind == "op" or (t.kind == "name" and t.text in ("and", "or")):
            return _BINARY.get(t.text, 0)
        return 0

    def parse(self) -> Ast:
        node = self.expr()
        if self.tok.kind != "end":
            raise ParseError(self.tok.pos, f"unexpected {self._describe()}")
        return node

    def expr(self) -> Ast:
        if self.at("if"):
            pos = self.take().pos
            self.ifs += 1
            if self.ifs > self.limits.ifs:
                raise ParseError(pos, f"more than {self.limits.ifs} nested 'if' (the limit): "
                                      "define signals for the inner choices")
            cond = self.expr()
            self.expect("then")
            then = self.expr()
            self.expect("else")
            other = self.expr()
            self.ifs -= 1
            return IfElse(pos, cond, then, other)
        return self.binary(1)

    def binary(self, min_prec: int) -> Ast:
        """Operators of precedence >= min_prec, left to right; `->` (the lowest) associates to
        the right, so its operands are gathered and folded at the end."""
        left = self.prefixed(min_prec)
        terms = 1
        implied: list[tuple[int, Ast]] = []  # (position of '->', the operand after it)
        while (prec := self._binop()) >= min_prec and prec > 0:
            t = self.take()
            terms += 1
            if terms > self.limits.terms:
                raise ParseError(t.pos, f"more than {self.limits.terms} operands in one chain of operators "
                                        "(the limit): define signals for parts of it")
            right = self.binary(prec + 1)
            if t.text == "->":
                implied.append((t.pos, right))
                continue
            if prec == _COMPARE and self._binop() == _COMPARE:
                raise ParseError(self.tok.pos, "comparisons do not chain: use 'and'")
            left = Binary(t.pos, t.text, left, right)
        if implied:
            out = implied[-1][1]
            for k in range(len(implied) - 1, 0, -1):
                out = Binary(implied[k][0], "->", implied[k - 1][1], out)
            left = Binary(implied[0][0], "->", left, out)
        return left

    def _run(self, text: str) -> list[Tok]:
        """Consecutive prefix operators `text`, within the limit."""
        ops: list[Tok] = []
        while self.at(text):
            ops.append(self.take())
            if len(ops) > self.limits.prefix:
                raise ParseError(ops[-1].pos, f"more than {self.limits.prefix} '{text}' in a row (the limit)")
        return ops

    def prefixed(self, min_prec: int) -> Ast:
        """`not` (over a comparison) or unary `-` (over a postfix expression), repeated."""
        if self.at("not"):
            if min_prec > _NOT:
                raise ParseError(self.tok.pos, "unexpected keyword 'not': put the negated condition in parentheses")
            ops = self._run("not")
            node = self.binary(_NOT + 1)
        else:
            ops = self._run("-")
            node = self.postfix()
        for t in reversed(ops):
            node = Unary(t.pos, t.text, node)
        return node

    def _int(self) -> int:
        t = self.tok
        if t.kind != "num" or not t.text.isdigit():
            raise ParseError(t.pos, "array indices must be non-negative integer literals")
        self.take()
        return int(t.text)

    def postfix(self) -> Ast:
        node = self.atom()
        if self.at("["):
            self.take()
            lo = self._int()
            hi: int | None = None
            if self.at(":"):
                self.take()
                hi = self._int()
            self.expect("]")
            node = Index(node.pos, node, lo, hi)
        return node

    def _nested(self, pos: int) -> None:
        self.nesting += 1
        if self.nesting > self.limits.nesting:
            raise ParseError(pos, f"more than {self.limits.nesting} nested parentheses and calls (the limit): "
                                  "define signals for the inner parts")

    def atom(self) -> Ast:
        t = self.tok
        if t.kind == "num":
            self.take()
            return Num(t.pos, float(t.text), t.text)
        if t.kind == "name":
            if t.text in ("true", "false"):
                self.take()
                return Bool(t.pos, t.text == "true")
            if t.text in KEYWORDS:
                raise ParseError(t.pos, f"unexpected keyword '{t.text}'")
            self.take()
            if self.at("("):
                self._nested(self.take().pos)
                args: list[Ast] = []
                if not self.at(")"):
                    args.append(self.expr())
                    while self.at(","):
                        self.take()
                        args.append(self.expr())
                self.expect(")")
                self.nesting -= 1
                return Call(t.pos, t.text, tuple(args))
            if self.at("."):
                self.take()
                attr = self.tok
                if attr.kind != "name":
                    raise ParseError(attr.pos, "expected a name after '.'")
                self.take()
                return Name(t.pos, t.text, attr.text)
            return Name(t.pos, t.text)
        if self.at("("):
            self._nested(self.take().pos)
            node = self.expr()
            self.expect(")")
            self.nesting -= 1
            return node
        raise ParseError(t.pos, f"expected a value but found {self._describe()}")


def children(node: Ast) -> tuple[Ast, ...]:
    if isinstance(node, Index):
        return (node.base,)
    if isinstance(node, Call):
        return node.args
    if isinstance(node, Unary):
        return (node.arg,)
    if isinstance(node, Binary):
        return (node.left, node.right)
    if isinstance(node, IfElse):
        return (node.cond, node.then, node.other)
    return ()


def depth(node: Ast) -> tuple[int, Ast]:
    """The depth of a syntax tree (a leaf is 1) and its deepest node, without recursion."""
    best, deepest = 0, node
    stack = [(node, 1)]
    while stack:
        n, d = stack.pop()
        if d > best:
            best, deepest = d, n
        stack.extend((c, d + 1) for c in children(n))
    return best, deepest


def parse_expr(text: str, limits: ParseLimits | None = None) -> Ast:
    """Parse an expression string; raises ParseError with the offset of the problem."""
    try:
        return _Parser(text, limits or ParseLimits()).parse()
    except RecursionError:  # not reached within the limits; a located error all the same
        raise ParseError(0, "the expression nests too deeply") from None
