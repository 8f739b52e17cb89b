"""Generated C text within 120 columns: long statements break at their outermost operators,
long trailing comments move above the code they describe."""

from __future__ import annotations

from dataclasses import dataclass, field

WIDTH = 120
_BREAKS = (" && ", " || ", " ? ", " : ", ", ", " + ", " - ", " * ", " / ", " == ", " != ", " <= ", " >= ", " < ",
           " > ", " = ")


@dataclass
class Out:
    """Lines of one generated file, with indentation."""

    lines: list[str] = field(default_factory=list)
    ind: int = 0

    def w(self, text: str = "") -> None:
        self.lines.append(("    " * self.ind + text) if text else "")

    def text(self) -> str:
        return "\n".join(fit(self.lines)) + "\n"


def fit(lines: list[str]) -> list[str]:
    out: list[str] = []
    for line in lines:
        out += _fit(line) if len(line) > WIDTH else [line]
    return out


def _indent(line: str) -> str:
    return line[: len(line) - len(line.lstrip())]


def _comment_lines(indent: str, text: str) -> list[str]:
    """A block comment's words, wrapped: `/* ...`, ` * ...`, ` */`."""
    words = text.split()
    lines: list[str] = []
    cur = f"{indent}/*"
    for word in words:
        if len(cur) + 1 + len(word) > WIDTH - 3 and cur.strip() not in ("/*", "*"):
            lines.append(cur)
            cur = f"{indent} *"
        cur += " " + word
    if len(lines) == 0 and len(cur) + 3 <= WIDTH:
        return [cur + " */"]
    lines.append(cur)
    lines.append(f"{indent} */")
    return lines


def _fit(line: str) -> list[str]:
    if len(line) <= WIDTH:
        return [line]
    indent = _indent(line)
    body = line.strip()
    if body.startswith("#"):
        return [line]  # preprocessor lines are written short where they are made
    if body.startswith("/*") and body.endswith("*/") and body.count("/*") == 1:
        return _comment_lines(indent, body[2:-2])
    code, note = _split_comment(body)
    if note is not None:
        return [*_comment_lines(indent, note), *_fit(indent + code)]
    return _break(indent, body)


def _split_comment(body: str) -> tuple[str, str | None]:
    """`code /* note */` -> (code, note); a comment inside the code is left alone."""
    if not body.endswith("*/"):
        return body, None
    start = body.rfind("/*")
    if start <= 0 or "*/" in body[start + 2:-2]:
        return body, None
    code = body[:start].rstrip()
    if code.endswith("{") or "/*" in code:
        return body, None
    return code, body[start + 2:-2].strip()


def _depths(body: str) -> list[int]:
    depth, out, quote = 0, [], False
    for ch in body:
        if ch == '"':
            quote = not quote
        if not quote and ch in "([":
            depth += 1
        out.append(depth)
        if not quote and ch in ")]":
            depth -= 1
    return out


def _break(indent: str, body: str, base: str | None = None) -> list[str]:
    """Break a statement before the operators of the lowest nesting depth that has any;
    continuation lines indent from the statement's own indentation (`base`), within bounds."""
    base = indent if base is None else base
    depth = _depths(body)
    cands: dict[int, list[int]] = {}
    for tok in _BREAKS:
        start = 0
        while (k := body.find(tok, start)) >= 0:
            start = k + 1
            if tok == ", ":
                cands.setdefault(depth[k], []).append(k + 1)  # break after the comma
            elif tok != " = ":
                cands.setdefault(depth[k], []).append(k)
    if not cands:
        return [indent + body]
    level = min(cands)
    cuts = sorted(set(cands[level]))
    pieces, last = [], 0
    for c in cuts:
        pieces.append(body[last:c].strip())
        last = c
    pieces.append(body[last:].strip())
    cont = base + " " * min(len(indent) - len(base) + 8 + 2 * level, 48)
    lines: list[str] = []
    cur = indent + pieces[0]
    for piece in pieces[1:]:
        if len(cur) + 1 + len(piece) <= WIDTH:
            cur += " " + piece
        else:
            lines.append(cur)
            cur = cont + piece
    lines.append(cur)
    out: list[str] = []
    for k, ln in enumerate(lines):
        if len(ln) > WIDTH and len(ln.strip()) < len(body):
            sub = _break(_indent(ln) if k else indent, ln.strip(), base)
            out += sub
        else:
            out.append(ln)
    return out
