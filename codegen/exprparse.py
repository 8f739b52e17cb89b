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


class _Parser:
    def __init__(self, text: str) -> None:
        self.toks = tokenize(text)
        self.i = 0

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

    def parse(self) -> Ast:
        node = self.expr()
        if self.tok.kind != "end":
            raise ParseError(self.tok.pos, f"unexpected {self._describe()}")
        return node

    def expr(self) -> Ast:
        if self.at("if"):
            pos = self.take().pos
            cond = self.expr()
            self.expect("then")
            then = self.expr()
            self.expect("else")
            other = self.expr()
            return IfElse(pos, cond, then, other)
        return self.implies()

    def implies(self) -> Ast:
        left = self.or_()
        if self.at("->"):
            pos = self.take().pos
            return Binary(pos, "->", left, self.implies())
        return left

    def or_(self) -> Ast:
        left = self.and_()
        while self.at("or"):
            pos = self.take().pos
            left = Binary(pos, "or", left, self.and_())
        return left

    def and_(self) -> Ast:
        left = self.not_()
        while self.at("and"):
            pos = self.take().pos
            left = Binary(pos, "and", left, self.not_())
        return left

    def not_(self) -> Ast:
        if self.at("not"):
            pos = self.take().pos
            return Unary(pos, "not", self.not_())
        return self.compare()

    def compare(self) -> Ast:
        left = self.sum()
        if self.tok.kind == "op" and self.tok.text in ("<", "<=", ">", ">=", "==", "!="):
            t = self.take()
            right = self.sum()
            if self.tok.kind == "op" and self.tok.text in ("<", "<=", ">", ">=", "==", "!="):
                raise ParseError(self.tok.pos, "comparisons do not chain: use 'and'")
            return Binary(t.pos, t.text, left, right)
        return left

    def sum(self) -> Ast:
        left = self.product()
        while self.tok.kind == "op" and self.tok.text in ("+", "-"):
            t = self.take()
            left = Binary(t.pos, t.text, left, self.product())
        return left

    def product(self) -> Ast:
        left = self.unary()
        while self.tok.kind == "op" and self.tok.text in ("*", "/"):
            t = self.take()
            left = Binary(t.pos, t.text, left, self.unary())
        return left

    def unary(self) -> Ast:
        if self.at("-"):
            pos = self.take().pos
            return Unary(pos, "-", self.unary())
        return self.postfix()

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
                self.take()
                args: list[Ast] = []
                if not self.at(")"):
                    args.append(self.expr())
                    while self.at(","):
                        self.take()
                        args.append(self.expr())
                self.expect(")")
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
            self.take()
            node = self.expr()
            self.expect(")")
            return node
        raise ParseError(t.pos, f"expected a value but found {self._describe()}")


def parse_expr(text: str) -> Ast:
    """Parse an expression string; raises ParseError with the offset of the problem."""
    return _Parser(text).parse()
