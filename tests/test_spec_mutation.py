"""No false messages: one token of the default spec is mutated (an identifier renamed, an
operator changed, a key deleted, a value retyped, a line deleted) and every message the
frontend then gives must name a line the mutation touched (the line, or a mapping that
encloses it) or a line that uses what it broke (the old or new name, or a name declared on
the touched lines). A use of a poisoned name must stay silent, so messages elsewhere are false.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gaitspec.errors import SpecErrors
from gaitspec.frontend import parse_spec

TEXT = (Path(__file__).resolve().parent.parent / "spec" / "carry_assist.yaml").read_text(encoding="utf-8")
LINES = TEXT.split("\n")
WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
KEY = re.compile(r"^\s*(?:-\s*)?\{?\s*([A-Za-z_][A-Za-z0-9_]*):")
OPS = ["==", "!=", "<=", ">=", "<", ">", "+", "-", "*", "/", "->", "and", "or"]
OP_IN_EXPR = re.compile(r"==|!=|<=|>=|->|[<>+*/-]|\band\b|\bor\b")


def _declared() -> set[str]:
    spec = parse_spec(TEXT)
    names = {x.name for group in (spec.inputs, spec.params, spec.signals, spec.machines, spec.outputs) for x in group}
    for m in spec.machines:
        names |= {s.name for s in m.states} | set(m.out_units)
    for p in spec.params:
        names |= set(p.members)
    return names


DECLARED = _declared()


@dataclass(frozen=True)
class Mutation:
    text: str
    line: int  # 1-based line of the original text that changed
    old: str
    new: str
    deleted_line: bool = False


def _code(i: int) -> str:
    """Line i (0-based) without its comment; '' for comments and blank lines."""
    line = LINES[i]
    return "" if line.lstrip().startswith("#") or not line.strip() else line


def _doc_spans(line: str) -> list[tuple[int, int]]:
    return [m.span() for m in re.finditer(r'doc: ("[^"]*"|[^,}\n]*)', line)]


def _quoted(line: str) -> list[tuple[int, int]]:
    return [(m.start() + 1, m.end() - 1) for m in re.finditer(r'"[^"]*"', line)]


def _outside(spans: list[tuple[int, int]], a: int) -> bool:
    return not any(s <= a < e for s, e in spans)


def _inside(spans: list[tuple[int, int]], a: int) -> bool:
    return any(s <= a < e for s, e in spans)


def _replace(i: int, a: int, b: int, new: str, kind_old: str | None = None) -> Mutation:
    line = LINES[i]
    lines = list(LINES)
    lines[i] = line[:a] + new + line[b:]
    return Mutation("\n".join(lines), i + 1, kind_old if kind_old is not None else line[a:b], new)


# Candidate sites, found once: (line index, start, end) of each kind of token.
IDENTS: list[tuple[int, int, int]] = []
OPERATORS: list[tuple[int, int, int]] = []
NUMBERS: list[tuple[int, int, int]] = []
ENTRIES: list[tuple[int, int, int]] = []  # `key: value` entries of flow mappings
LEAVES: list[int] = []  # lines without children


def _flow_entries(line: str) -> list[tuple[int, int]]:
    """Spans of `key: value` entries (with the following ', ') in the flow mappings of a line."""
    out: list[tuple[int, int]] = []
    depth, quoted, start = 0, False, -1
    for j, ch in enumerate(line):
        if ch == '"':
            quoted = not quoted
        if quoted:
            continue
        if ch in "{[":
            depth += 1
            if ch == "{":
                start = j + 1
        elif ch in "}]":
            if ch == "}" and start >= 0 and line[start:j].strip():
                out.append((start, j))
            depth -= 1
            start = -1
        elif ch == "," and start >= 0:
            out.append((start, j + 1))
            start = j + 1
    return [(a + len(line[a:b]) - len(line[a:b].lstrip()), b) for a, b in out if ":" in line[a:b]]


for _i in range(len(LINES)):
    _line = _code(_i)
    if not _line:
        continue
    _docs = _doc_spans(_line)
    _q = _quoted(_line)
    for _m in WORD.finditer(_line):
        if _outside(_docs, _m.start()):
            IDENTS.append((_i, *_m.span()))
    for _m in OP_IN_EXPR.finditer(_line):
        if _inside(_q, _m.start()) and _outside(_docs, _m.start()) and not (_m.group() == "-" and _line[_m.end():_m.end() + 1] == ">"):
            OPERATORS.append((_i, *_m.span()))
    for _m in re.finditer(r"(?<![\w.])\d+(?:\.\d+)?(?![\w.])", _line):
        if _outside(_q, _m.start()) and _outside(_docs, _m.start()):
            NUMBERS.append((_i, *_m.span()))
    ENTRIES.extend((_i, a, b) for a, b in _flow_entries(_line))
    _ind = len(_line) - len(_line.lstrip())
    _next = next((k for k in range(_i + 1, len(LINES)) if _code(k)), None)
    if _next is None or len(LINES[_next]) - len(LINES[_next].lstrip()) <= _ind:
        LEAVES.append(_i)

RETYPES = ["abc", "true", "no", "1e2", "-5", "1.0e+39", "[1, 2]", "{}", "\"\"", "0.5"]
RENAMES = ["zz", "and", "if", "true", "1x", "Fsr", "enable", "fault", "k_l", "gait", "fsr_l", "hv_l"]


@st.composite
def mutations(draw: st.DrawFn) -> Mutation:
    kind = draw(st.sampled_from(["rename", "operator", "delete_entry", "retype", "delete_line", "delete_token"]))
    if kind == "rename":
        i, a, b = draw(st.sampled_from(IDENTS))
        new = draw(st.sampled_from([*RENAMES, "zz_" + LINES[i][a:b], LINES[i][a:b] + "2"]))
        return _replace(i, a, b, new)
    if kind == "operator":
        i, a, b = draw(st.sampled_from(OPERATORS))
        return _replace(i, a, b, draw(st.sampled_from([o for o in OPS if o != LINES[i][a:b]])))
    if kind == "delete_entry":
        i, a, b = draw(st.sampled_from(ENTRIES))
        key = LINES[i][a:b].split(":", 1)[0].strip()
        return _replace(i, a, b, "", key)
    if kind == "retype":
        i, a, b = draw(st.sampled_from(NUMBERS + IDENTS))
        return _replace(i, a, b, draw(st.sampled_from(RETYPES)))
    if kind == "delete_token":
        i, a, b = draw(st.sampled_from(OPERATORS + [s for s in IDENTS if _inside(_quoted(LINES[s[0]]), s[1])]))
        return _replace(i, a, b, "")
    i = draw(st.sampled_from(LEAVES))
    key = KEY.match(LINES[i])
    lines = LINES[:i] + LINES[i + 1:]
    return Mutation("\n".join(lines), i + 1, key.group(1) if key else "", "", deleted_line=True)


FIRST = next(k for k in range(len(LINES)) if _code(k))  # where the document's mapping starts


def _parents(i: int) -> list[int]:
    """0-based indices of the lines that enclose line i (by indentation; the document's
    mapping, which starts at its first key, encloses every line)."""
    out: list[int] = [FIRST]
    ind = len(LINES[i]) - len(LINES[i].lstrip())
    for k in range(i - 1, -1, -1):
        line = _code(k)
        if line and len(line) - len(line.lstrip()) < ind:
            out.append(k)
            ind = len(line) - len(line.lstrip())
    return out


def allowed_lines(mut: Mutation) -> set[int]:
    i = mut.line - 1
    touched = {mut.line} | {k + 1 for k in _parents(i)}
    broken = {w for w in (mut.old, mut.new) if WORD.fullmatch(w)}
    for k in [i, *_parents(i)]:
        if (key := KEY.match(LINES[k])) and key.group(1) in DECLARED:
            broken.add(key.group(1))
    if not mut.deleted_line:
        broken |= {w for w in WORD.findall(LINES[i]) if w in DECLARED and w == mut.old}
    # What uses a broken name is broken in turn (a signal over an input whose unit changed
    # changes its own unit): follow the uses to a fixed point.
    new_lines = mut.text.split("\n")
    uses: set[int] = set()
    while True:
        words = [re.compile(rf"(?<![\w]){re.escape(w)}(?![\w])") for w in broken]
        uses = {n + 1 for n, line in enumerate(new_lines) if any(w.search(line) for w in words)}
        more = {key.group(1) for n in uses if (key := KEY.match(new_lines[n - 1])) and key.group(1) in DECLARED}
        if more <= broken:
            return touched | uses
        broken |= more


def check(mut: Mutation) -> None:
    try:
        parse_spec(mut.text, "spec.yaml")
    except SpecErrors as exc:
        allowed = allowed_lines(mut)
        seen = set()
        for e in exc.errors:
            assert e.loc is not None, e
            assert e.loc.line in allowed, (
                f"false message {e} after changing line {mut.line} ('{mut.old}' -> '{mut.new}'): "
                f"{LINES[mut.line - 1].strip()!r}; allowed lines {sorted(allowed)}")
            assert str(e) not in seen, f"repeated message {e}"
            seen.add(str(e))


@settings(max_examples=int(os.environ.get("GAITSPEC_MUTATIONS", "100")), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(mutations())
def test_a_one_token_mutation_gives_no_false_message(mut: Mutation) -> None:
    check(mut)


def test_sites_cover_every_kind() -> None:
    # the mutation sites are found in the default spec, not an empty list that would test nothing
    assert len(IDENTS) > 300 and len(OPERATORS) > 40 and len(NUMBERS) > 50 and len(ENTRIES) > 100 and len(LEAVES) > 80


def test_the_no_such_mutation_is_one_message() -> None:
    i = next(n for n, line in enumerate(LINES) if '"framework == foot_sensors"' in line)
    a = LINES[i].index("framework")
    mut = _replace(i, a, a + len("framework"), "no_such")
    try:
        parse_spec(mut.text, "spec.yaml")
    except SpecErrors as exc:
        assert [str(e) for e in exc.errors] == [f"spec.yaml:{i + 1}:{a + 1}: unknown name 'no_such'"]
    else:
        raise AssertionError("the mutation was accepted")
