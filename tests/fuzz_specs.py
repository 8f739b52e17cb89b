"""Hypothesis strategies for fuzzing the spec frontend and the backends with hostile spec files.

Every strategy draws a `Case`: the bytes of one spec file and a short note of how they were
made. The seeds are the committed valid specs (spec/carry_assist.yaml and tests/specs/).

* `mutated_specs()`: a seed's YAML tree with keys deleted, retyped or renamed (a name renamed
  at every use to a C or Python keyword, a shadowing name, unicode, a very long name), huge,
  tiny and non-finite numbers, deep nesting; or the seed's text with lines deleted, duplicated
  (duplicate keys), re-indented, a BOM, control characters, bytes that are not UTF-8, other
  line ends, a truncation.
* `expression_specs()`: a seed with one signal, guard, output or invariant replaced by a random
  expression of the grammar in docs/spec-reference.md, over the seed's own names: well-typed
  ones (most are accepted, and then compiled), and ill-formed ones (a token dropped, added or
  swapped, nesting, prefix runs, operand chains and `if` nesting at and beyond the limits).
* `random_yaml()`: YAML features a spec never needs: anchors and aliases (also recursive and
  exponential ones), merge keys, tags, several documents, directives, flow and block styles
  mixed, complex and non-text keys, and random documents built from spec keys.
"""

from __future__ import annotations

import copy
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from hypothesis import strategies as st

from gaitspec import ir
from gaitspec.frontend import parse_spec

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Case:
    """One spec file to check: its bytes and how it was made (printed on failure)."""

    data: bytes
    how: str

    def __repr__(self) -> str:
        return f"Case({self.how!r}, {self.data!r})"


@dataclass(frozen=True)
class Seed:
    name: str
    text: str
    spec: ir.Spec
    tree: dict[str, Any]


def _seeds() -> list[Seed]:
    paths = [ROOT / "spec" / "carry_assist.yaml", *sorted((ROOT / "tests" / "specs").rglob("*.yaml"))]
    out = []
    for p in paths:
        text = p.read_text(encoding="utf-8")
        if not text.lstrip().startswith(("gaitspec:", "#")) or "\ngaitspec:" not in "\n" + text:
            continue  # a CAN binding, not a spec
        out.append(Seed(p.name, text, parse_spec(text, p.name), yaml.safe_load(text)))
    return out


SEEDS = _seeds()
# The small specs parse and generate in 15 ms, the default spec in 150 (and compiles five times
# slower): nine cases in ten use them.
SMALL = [s for s in SEEDS if len(s.text) < 4000]
LARGE = [s for s in SEEDS if len(s.text) >= 4000]


def seeds() -> st.SearchStrategy[Seed]:
    return st.one_of(*[st.sampled_from(SMALL)] * 9, st.sampled_from(LARGE))


# ---------------------------------------------------------------- hostile atoms

# Numbers as YAML or expression text: float64 and float32 edges, subnormals, signed zero,
# non-finite, YAML 1.1 oddities (sexagesimal, octal, hex, underscores), integers beyond float64.
NUMBER_TEXTS = [
    "1e308", "1.0e+308", "1.7976931348623157e+308", "1.8e+308", "1e309", "1e400", "1e-320", "1.0e-320",
    "4.9e-324", "5e-325", "-0.0", "-0", "0.0", "0", ".nan", ".NaN", ".inf", "-.inf", "nan", "inf", "-inf",
    "1e39", "1.0e+39", "3.4028235e+38", "3.4028236e+38", "3.5e+38", "-3.5e+38", "1.17549435e-38", "1.4e-45",
    "1e-46", "2.2250738585072014e-308", "9007199254740993", "18446744073709551616", "9" * 40, "9" * 400,
    "-" + "9" * 400, "0x1F", "0o17", "017", "0b101", "1_000", "1:30", "190:20:30", "1.", ".5", "-.5", "+1",
    "1e2", "1E+2", "1.0E+2", "100000", "100001", "0.001", "-1", "1", "255", "256", "-5", "1e+5",
]
NUMBERS = [1e308, 1.7976931348623157e308, 1e-320, 5e-324, -0.0, 0.0, float("nan"), float("inf"), -float("inf"),
           1e39, -1e39, 3.4028235e38, 3.4028236e38, 1.4e-45, 2**53 + 1, 2**64, 10**400, -(10**400), -1, 0, 1,
           255, 256, 100001, 0.5, 1e-9]

# Names: keywords and builtins of C and Python, names of headers, modules and of the generated
# code's own identifiers, identifiers that differ only by case or a character YAML or a
# terminal treats specially, and very long ones.
NAMES = [
    "int", "for", "while", "if", "else", "return", "None", "True", "False", "lambda", "def", "class", "import",
    "async", "await", "as", "match", "case", "type", "print", "len", "range", "list", "dict", "object", "self",
    "cls", "stdint", "stdio", "stdlib", "numpy", "np", "math", "sys", "os", "struct", "typing", "main", "printf",
    "malloc", "free", "exit", "errno", "isnan", "isfinite", "isinf", "fabsf", "fabs", "sqrtf", "floorf", "roundf",
    "memcpy", "memset", "size_t", "int32_t", "uint8_t", "uint32_t", "bool", "_Bool", "NULL", "offsetof", "EOF",
    "signal", "time", "abs", "min", "max", "sum", "round", "float32", "float64", "real", "inputs", "outputs", "state",
    "params", "s", "p", "o", "in", "k", "i", "x", "t", "tick", "dt", "unused", "violated", "ok", "step", "init",
    "nan", "inf", "float", "double", "char", "static", "const", "volatile", "register", "restrict", "inline",
    "auto", "goto", "sizeof", "typedef", "union", "enum", "extern", "signed", "unsigned", "default", "switch",
    "break", "continue", "do", "long", "short", "void", "not", "and", "or", "then", "in", "is", "with", "yield",
    "global", "nonlocal", "pass", "raise", "try", "except", "finally", "elif", "del", "assert", "from",
    "a_b", "a__b", "_x", "x_", "x__", "a1", "z9_", "ok_age_ms", "ramp_g", "unused__", "count", "hash", "n_inputs",
    "small_base", "carry_assist", "gait", "fault", "leg", "k_l", "force", "enable",
    "\u00e9t\u00e9", "na\u00efve", "\u017fum", "\ufb01le", "a\u200bb", "\u0430", "\u03b1", "x\u0301",
    "a\n", "a\t", "a ", " a", "a\x00", "a\x1b", "a\r", "A", "Gait", "a" * 64, "a" * 300, "b" * 5000, "1a", "",
    "a-b", "a.b", "a[0]", "a:b", "'a'", '"a"', "*a", "&a", "#a", "a#b", "~", "null", "yes", "on", "off", "y",
]

TEXTS = ["", " ", "x", "\u00e9", "\x00", "\x07", "\x1b[31m", "\ufeff", "\u202e", "\ud7ff", "\U0001f600",
         "line\nbreak", "tab\there", "*/", "/*", "\\", "\"", "'", "%s%n", "{}", "[]", "a" * 3000]


def _nested(draw: st.DrawFn) -> Any:
    depth = draw(st.integers(1, 90))
    leaf: Any = draw(st.sampled_from([0, "x", None, [], {}]))
    for _ in range(depth):
        leaf = [leaf] if draw(st.booleans()) else {"k": leaf}
    return leaf


@st.composite
def hostile_values(draw: st.DrawFn) -> Any:
    """A YAML value of the wrong type, size or range for wherever it lands."""
    kind = draw(st.sampled_from(["number", "number", "text", "name", "bool", "null", "list", "map", "nested"]))
    if kind == "number":
        return draw(st.sampled_from(NUMBERS))
    if kind == "text":
        return draw(st.one_of(st.sampled_from(TEXTS + NUMBER_TEXTS), st.text(max_size=20)))
    if kind == "name":
        return draw(st.sampled_from(NAMES))
    if kind == "bool":
        return draw(st.booleans())
    if kind == "null":
        return None
    if kind == "list":
        return draw(st.lists(st.sampled_from([*NUMBERS, "a", None, True]), max_size=4))
    if kind == "map":
        return {draw(st.sampled_from(["expr", "range", "default", "unit", "x", "type", "shape"])):
                draw(st.sampled_from([*NUMBERS, "a", None]))}
    return _nested(draw)


# ---------------------------------------------------------------- YAML trees


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out: list[tuple[Any, ...]] = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append((*prefix, k))
            out += _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append((*prefix, i))
            out += _paths(v, (*prefix, i))
    return out


def _parent(tree: Any, path: tuple[Any, ...]) -> Any:
    for k in path[:-1]:
        tree = tree[k]
    return tree


def dump(draw: st.DrawFn, tree: Any) -> str:
    """A tree as YAML text, in block, flow or mixed style."""
    style = draw(st.sampled_from([False, False, None, True]))
    return yaml.dump(tree, Dumper=_DUMPER, default_flow_style=style, sort_keys=False,
                     allow_unicode=draw(st.booleans()), width=draw(st.sampled_from([80, 20, 10**6])))


_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml's: ten times faster


def declared_names(spec: ir.Spec) -> list[str]:
    names = [x.name for group in (spec.inputs, spec.params, spec.signals, spec.machines, spec.outputs) for x in group]
    names += [s.name for m in spec.machines for s in m.states]
    names += [k for m in spec.machines for k in m.out_units]
    names += [mem for p in spec.params for mem in p.members]
    return names


def rename_everywhere(tree: Any, old: str, new: str) -> Any:
    """`old` renamed to `new` in every key and every word of every text of the tree."""
    pattern = re.compile(rf"(?<![\w.]){re.escape(old)}(?!\w)|(?<=\.){re.escape(old)}(?!\w)")

    def go(node: Any) -> Any:
        if isinstance(node, dict):
            return {(new if k == old else k): go(v) for k, v in node.items()}
        if isinstance(node, list):
            return [go(v) for v in node]
        if isinstance(node, str):
            return new if node == old else pattern.sub(lambda _: new, node)
        return node

    return go(tree)


@st.composite
def tree_mutation(draw: st.DrawFn) -> Case:
    seed = draw(seeds())
    tree = copy.deepcopy(seed.tree)
    notes = [seed.name]
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["delete", "retype", "retype", "rename", "rename", "number", "nest", "name"]))
        paths = _paths(tree)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = _parent(tree, path)
        if kind == "delete":
            del parent[path[-1]]
        elif kind == "retype":
            parent[path[-1]] = draw(hostile_values())
        elif kind == "number":
            nums = [p for p in paths if isinstance(_parent(tree, p)[p[-1]], (int, float))]
            if nums:
                path = draw(st.sampled_from(nums))
                _parent(tree, path)[path[-1]] = draw(st.sampled_from(NUMBERS))
        elif kind == "nest":
            parent[path[-1]] = _nested(draw)
        elif kind == "name":
            tree["name"] = draw(st.sampled_from(NAMES))
        else:
            old = draw(st.sampled_from(declared_names(seed.spec)))
            tree = rename_everywhere(tree, old, draw(st.sampled_from(NAMES)))
        notes.append(f"{kind} {path!r}")
    return Case(dump(draw, tree).encode("utf-8", errors="surrogatepass"), "tree: " + "; ".join(notes))


_LINE_JUNK = ["\ufeff", "\x00", "\x07", "\x1b", "\x7f", "\u2028", "\u0085", "\t", "\r", "\u00a0", "\ud800",
              "\U0010ffff", "\u202e", "#", "&", "*", ":", "- ", "? ", "{", "}", "[", "]", '"', "'", "|", ">", "%",
              "@", "`", "!", "<<: ", "---", "..."]
_BAD_BYTES = [b"\xff", b"\xfe", b"\xc0\xaf", b"\xe2\x82", b"\xed\xa0\x80", b"\xf4\x90\x80\x80", b"\x80", b"\xc3"]


@st.composite
def text_mutation(draw: st.DrawFn) -> Case:
    seed = draw(seeds())
    lines = seed.text.split("\n")
    notes = [seed.name]
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["delete", "duplicate", "indent", "junk", "number", "rename", "swap"]))
        i = draw(st.integers(0, len(lines) - 1))
        if kind == "delete":
            del lines[i]
        elif kind == "duplicate":  # duplicate keys, or a list item twice
            lines.insert(i, lines[i])
        elif kind == "indent":
            lines[i] = draw(st.sampled_from(["", " ", "  ", "\t", "    "])) + lines[i].lstrip(draw(st.sampled_from([" ", ""])))
        elif kind == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif kind == "junk":
            col = draw(st.integers(0, len(lines[i])))
            lines[i] = lines[i][:col] + draw(st.one_of(st.sampled_from(_LINE_JUNK), st.text(max_size=3))) + lines[i][col:]
        elif kind == "number":
            spots = [(k, m.span()) for k, line in enumerate(lines) for m in re.finditer(r"(?<![\w.])\d+(\.\d+)?", line)]
            if spots:
                k, (a, b) = draw(st.sampled_from(spots))
                lines[k] = lines[k][:a] + draw(st.sampled_from(NUMBER_TEXTS)) + lines[k][b:]
        else:
            old = draw(st.sampled_from(declared_names(seed.spec)))
            new = draw(st.sampled_from(NAMES))
            word = re.compile(rf"(?<!\w){re.escape(old)}(?!\w)")
            lines = [word.sub(new.replace("\\", "\\\\"), line) for line in lines]
        notes.append(f"{kind} {i}")
    text = "\n".join(lines)
    data = text.encode("utf-8", errors="surrogatepass")
    ending = draw(st.sampled_from(["keep", "keep", "keep", "crlf", "cr", "bom", "bad", "truncate", "nul"]))
    if ending == "crlf":
        data = data.replace(b"\n", b"\r\n")
    elif ending == "cr":
        data = data.replace(b"\n", b"\r")
    elif ending == "bom":
        data = draw(st.sampled_from([b"\xef\xbb\xbf", b"\xef\xbb\xbf\xef\xbb\xbf", b"\xff\xfe", b"\xfe\xff"])) + data
    elif ending == "bad":
        at = draw(st.integers(0, len(data)))
        data = data[:at] + draw(st.sampled_from(_BAD_BYTES)) + data[at:]
    elif ending == "truncate":
        data = data[:draw(st.integers(0, len(data)))]
    elif ending == "nul":
        data = data.replace(b"\n", b"\n\x00", 1)
    return Case(data, "text: " + "; ".join(notes) + f"; {ending}")


def mutated_specs() -> st.SearchStrategy[Case]:
    return st.one_of(tree_mutation(), text_mutation())


# ---------------------------------------------------------------- random expressions


@dataclass
class Scope:
    """The names an expression may use where it is placed, by type and unit."""

    reals: dict[str, list[str]]  # unit -> atoms (`x`, `a[2]`, `sum(a)`, `p`, `m.key`)
    bools: list[str]
    ms_params: list[str]
    stateful: bool


def _unit(u: Any) -> str:
    return str(u)


def _scope(spec: ir.Spec, upto_signal: int | None, machines: bool, outputs: bool, stateful: bool) -> Scope:
    reals: dict[str, list[str]] = {}
    bools: list[str] = []

    def real(unit: Any, atom: str) -> None:
        reals.setdefault(_unit(unit), []).append(atom)

    for i in spec.inputs:
        if i.kind is ir.Ty.BOOL:
            bools.append(i.name if i.size is None else f"{i.name}[0]")
        elif i.size is None:
            real(i.unit, i.name)
        else:
            real(i.unit, f"{i.name}[{i.size - 1}]")
            real(i.unit, f"sum({i.name})")
            real(i.unit, f"sum({i.name}[0:{max(1, i.size // 2)}])")
        bools.append(f"valid({i.name})")
    bools.append("inputs_valid")
    for p in spec.params:
        if p.kind is ir.Ty.REAL:
            real(p.unit, p.name)
        elif p.kind is ir.Ty.BOOL:
            bools.append(p.name)
        else:
            bools += [f"{p.name} == {m}" for m in p.members]
    for s in spec.signals[:upto_signal]:
        if s.ty is ir.Ty.BOOL:
            bools.append(s.name)
        else:
            real(s.unit, s.name)
    if machines:
        for m in spec.machines:
            bools += [f"{m.name}.{st_.name}" for st_ in m.states]
            for k, u in m.out_units.items():
                real(u, f"{m.name}.{k}")
    if outputs:
        for o in spec.outputs:
            real(o.unit, o.name)
    ms = [p.name for p in spec.params if p.kind is ir.Ty.REAL and _unit(p.unit) == "ms"]
    return Scope(reals, bools, ms, stateful)


_LITERALS = ["0", "1", "2", "0.5", "10", "100", "0.001", "1e3", "1e-320", "1e308", "1e39", "3.4e38", "-0.0", "1.0e+2"]


def _real_expr(draw: st.DrawFn, sc: Scope, unit: str, depth: int) -> str:
    atoms = sc.reals.get(unit, [])
    choices = ["num"] + ["atom"] * (3 if atoms else 0)
    if depth > 0:
        choices += ["+", "-", "*", "/", "minmax", "abs", "clamp", "if", "neg"]
        if sc.stateful:
            choices += ["prev", "lowpass"]
    kind = draw(st.sampled_from(choices))
    sub = depth - 1
    if kind == "num":
        return draw(st.sampled_from(_LITERALS))
    if kind == "atom":
        return draw(st.sampled_from(atoms))
    if kind in ("+", "-"):
        return f"({_real_expr(draw, sc, unit, sub)} {kind} {_real_expr(draw, sc, unit, sub)})"
    if kind == "*":
        return f"({_real_expr(draw, sc, unit, sub)} * {draw(st.sampled_from(_LITERALS))})"
    if kind == "/":
        return f"({_real_expr(draw, sc, unit, sub)} / {draw(st.sampled_from(['2', '0.5', '3', '1e-30', '0']))})"
    if kind == "minmax":
        args = ", ".join(_real_expr(draw, sc, unit, sub) for _ in range(draw(st.integers(2, 4))))
        return f"{draw(st.sampled_from(['min', 'max']))}({args})"
    if kind == "abs":
        return f"abs({_real_expr(draw, sc, unit, sub)})"
    if kind == "clamp":
        return f"clamp({_real_expr(draw, sc, unit, sub)}, {_real_expr(draw, sc, unit, 0)}, {_real_expr(draw, sc, unit, 0)})"
    if kind == "if":
        return f"(if {_bool_expr(draw, sc, sub)} then {_real_expr(draw, sc, unit, sub)} else {_real_expr(draw, sc, unit, sub)})"
    if kind == "neg":
        return f"(-{_real_expr(draw, sc, unit, sub)})"
    if kind == "prev":
        return f"prev({_real_expr(draw, sc, unit, sub)})"
    tau = draw(st.sampled_from([*sc.ms_params, "0", "5", "100", "1e9"]))
    return f"lowpass({_real_expr(draw, sc, unit, sub)}, {tau})"


def _bool_expr(draw: st.DrawFn, sc: Scope, depth: int) -> str:
    choices = ["const", "cmp", "cmp"] + ["atom"] * (2 if sc.bools else 0)
    if depth > 0:
        choices += ["and", "or", "not", "->", "if"]
        if sc.stateful:
            choices += ["edge", "cross", "held"]
    kind = draw(st.sampled_from(choices))
    sub = depth - 1
    if kind == "const":
        return draw(st.sampled_from(["true", "false"]))
    if kind == "atom":
        return draw(st.sampled_from(sc.bools))
    if kind == "cmp":
        unit = draw(st.sampled_from(sorted(sc.reals) or ["1"]))
        op = draw(st.sampled_from(["<", "<=", ">", ">=", "==", "!="]))
        return f"({_real_expr(draw, sc, unit, min(sub, 1))} {op} {_real_expr(draw, sc, unit, min(sub, 1))})"
    if kind in ("and", "or", "->"):
        return f"({_bool_expr(draw, sc, sub)} {kind} {_bool_expr(draw, sc, sub)})"
    if kind == "not":
        return f"(not {_bool_expr(draw, sc, sub)})"
    if kind == "if":
        return f"(if {_bool_expr(draw, sc, sub)} then {_bool_expr(draw, sc, sub)} else {_bool_expr(draw, sc, sub)})"
    if kind == "edge":
        return f"{draw(st.sampled_from(['rising', 'falling']))}({_bool_expr(draw, sc, sub)})"
    if kind == "held":
        ms = draw(st.sampled_from([*sc.ms_params, "0", "5", "30", "600000", "1e9"]))
        return f"held({_bool_expr(draw, sc, sub)}, {ms})"
    unit = draw(st.sampled_from(sorted(sc.reals) or ["1"]))
    fn = draw(st.sampled_from(["crosses_up", "crosses_down", "peak"]))
    return f"{fn}({_real_expr(draw, sc, unit, sub)}, {draw(st.sampled_from(_LITERALS))})"


_TOKENS = ["(", ")", "[", "]", ",", ":", ".", "+", "-", "*", "/", "<", "<=", "==", "!=", "->", "=", "!", "&&", "||",
           "and", "or", "not", "if", "then", "else", "true", "false", "sum", "min", "max", "clamp", "abs", "prev",
           "lowpass", "valid", "settled", "peak", "0", "1.5", "1e400", "1e39", "9" * 400, "0x10", "1__0", "nan",
           "inf", "$", "@", "#", "'", '"', "\\", "\u00e9", "\u2212", "\u00b7", "\x00", "\t", "\n", "zz", "a.b.c", "[0:]",
           "[-1]", "[1.5]", "[100000000000000000000]", "()", "(,)", "sum()", "min(1)", "clamp(1, 2)"]


@st.composite
def ill_formed(draw: st.DrawFn, good: str, atom: str) -> str:
    """`good` broken in one way, or an expression at or beyond a frontend limit."""
    kind = draw(st.sampled_from(["drop", "add", "swap", "nest", "prefix", "terms", "ifs", "soup", "empty"]))
    toks = re.findall(r"\w+|\S", good)
    if kind == "drop" and toks:
        del toks[draw(st.integers(0, len(toks) - 1))]
        return " ".join(toks)
    if kind == "add":
        toks.insert(draw(st.integers(0, len(toks))), draw(st.sampled_from(_TOKENS)))
        return " ".join(toks)
    if kind == "swap" and len(toks) > 1:
        i, j = draw(st.integers(0, len(toks) - 1)), draw(st.integers(0, len(toks) - 1))
        toks[i], toks[j] = toks[j], toks[i]
        return " ".join(toks)
    n = draw(st.sampled_from([15, 16, 17, 31, 32, 33, 60, 99, 100, 101, 250]))
    if kind == "nest":
        fn = draw(st.sampled_from(["", "abs", "prev", "min"]))
        if fn == "min":
            return "min(" * n + atom + ", 1)" * n
        return f"{fn}(" * n + atom + ")" * n
    if kind == "prefix":
        return draw(st.sampled_from(["-", "- ", "not "])) * n + atom
    if kind == "terms":
        return f" {draw(st.sampled_from(['+', '*', 'and', '-', '<']))} ".join([atom] * n)
    if kind == "ifs":
        return "if true then " * n + atom + " else 0" * n
    if kind == "soup":
        return " ".join(draw(st.lists(st.sampled_from(_TOKENS), max_size=12)))
    return draw(st.sampled_from(["", " ", "()", "\n", "#", "null"]))


def _place(tree: dict[str, Any], spec: ir.Spec, draw: st.DrawFn) -> tuple[str, Scope, str, Any]:
    """Where the expression goes: (kind, scope, unit or 'bool', setter)."""
    places: list[tuple[str, Any, Any]] = []
    for k, s in enumerate(spec.signals):
        places.append(("signal", k, s))
    for m in spec.machines:
        for t in range(len(tree["machines"][m.name].get("transitions", []) or [])):
            places.append(("guard", m.name, t))
    for o in spec.outputs:
        places.append(("output", o.name, o))
    if tree.get("invariants"):
        places.append(("invariant", 0, None))
    where = draw(st.sampled_from(places))
    if where[0] == "signal":
        k, s = where[1], where[2]
        sc = _scope(spec, k, machines=False, outputs=False, stateful=True)
        unit = "bool" if s.ty is ir.Ty.BOOL else _unit(s.unit)

        def set_signal(text: str) -> None:
            v = tree["signals"][s.name]
            if isinstance(v, dict):
                v["expr"] = text
            else:
                tree["signals"][s.name] = text

        return f"signal {s.name}", sc, unit, set_signal
    if where[0] == "guard":
        name, t = where[1], where[2]
        sc = _scope(spec, None, machines=False, outputs=False, stateful=False)

        def set_guard(text: str) -> None:
            tree["machines"][name]["transitions"][t]["when"] = text

        return f"guard {name}[{t}]", sc, "bool", set_guard
    if where[0] == "output":
        o = where[2]
        sc = _scope(spec, None, machines=True, outputs=False, stateful=False)
        sc.reals = {u: [a for a in atoms if a != o.name] for u, atoms in sc.reals.items()}

        def set_output(text: str) -> None:
            tree["outputs"][o.name]["expr"] = text

        return f"output {o.name}", sc, _unit(o.unit), set_output
    sc = _scope(spec, None, machines=True, outputs=True, stateful=False)

    def set_invariant(text: str) -> None:
        tree["invariants"][0] = text

    return "invariant 0", sc, "bool", set_invariant


@st.composite
def expression_specs(draw: st.DrawFn) -> Case:
    seed = draw(seeds())
    tree = copy.deepcopy(seed.tree)
    what, sc, unit, put = _place(tree, seed.spec, draw)
    depth = draw(st.integers(0, 5))
    good = _bool_expr(draw, sc, depth) if unit == "bool" else _real_expr(draw, sc, unit, depth)
    atom = draw(st.sampled_from(sc.bools if unit == "bool" else sc.reals.get(unit, ["1"])))
    text = good if draw(st.integers(0, 2)) else draw(ill_formed(good, atom))
    put(text)
    return Case(dump(draw, tree).encode("utf-8", errors="surrogatepass"), f"expression: {seed.name} {what}")


# ---------------------------------------------------------------- random YAML

_TAGS = ["!!str", "!!int", "!!float", "!!bool", "!!null", "!!binary", "!!timestamp", "!!set", "!!omap", "!!pairs",
         "!!seq", "!!map", "!!merge", "!!value", "!!yaml", "!foo", "!", "!!python/object:os.system",
         "!!python/name:builtins.eval", "!<tag:yaml.org,2002:str>", "!<tag:yaml.org,2002:float>", "!e!x"]
_SCALARS = ["x", "a b", "1", "1.5", "-0.0", ".nan", ".inf", "~", "null", "yes", "no", "on", "2001-12-14",
            "2001-12-14t21:59:43.10-05:00", "1:20", "0x1F", "0o17", "0b11", "1e2", "=", "<<", "'q'", '"d\\u00e9"',
            '"\\x00"', '"\\ud800"', '"\\uffff"', "|\n  block\n", ">-\n  folded\n", "AAAA", "foot_sensors"]


@st.composite
def _yaml_node(draw: st.DrawFn, depth: int, anchors: list[str]) -> str:
    """A YAML value in flow style (one line): scalars, tags, anchors, aliases, collections."""
    kind = draw(st.sampled_from(["scalar", "scalar", "alias", "seq", "map"] if depth > 0 else ["scalar", "alias"]))
    prefix = ""
    if draw(st.integers(0, 4)) == 0:
        prefix += draw(st.sampled_from(_TAGS)) + " "
    if draw(st.integers(0, 3)) == 0:
        name = f"a{len(anchors)}"
        anchors.append(name)
        prefix += f"&{name} "
    if kind == "alias" and anchors:
        return f"*{draw(st.sampled_from(anchors))}"
    if kind in ("scalar", "alias"):
        value = draw(st.sampled_from(_SCALARS + NUMBER_TEXTS))
        return prefix + (f'"{value}"' if "\n" in value else value)
    if kind == "seq":
        items = [draw(_yaml_node(depth - 1, anchors)) for _ in range(draw(st.integers(0, 3)))]
        return prefix + "[" + ", ".join(items) + "]"
    keys = ["expr", "range", "unit", "default", "type", "shape", "initial", "states", "from", "to", "when", "x",
            "<<", "? a", "1", "null", "[a]", "{b: c}", "\u00e9"]
    entries = [f"{draw(st.sampled_from(keys))}: {draw(_yaml_node(depth - 1, anchors))}"
               for _ in range(draw(st.integers(0, 3)))]
    return prefix + "{" + ", ".join(entries) + "}"


@st.composite
def yaml_features(draw: st.DrawFn) -> Case:
    """A seed whose values are replaced by (or given) YAML features the frontend must refuse or read right."""
    seed = draw(seeds())
    lines = seed.text.split("\n")
    spots = [(k, m) for k, line in enumerate(lines) if (m := re.match(r"^(\s*)([a-z_]+):(\s+)(\S.*)$", line))]
    anchors: list[str] = []
    notes = [seed.name]
    for _ in range(draw(st.integers(1, 4))):
        k, m = draw(st.sampled_from(spots))
        head = f"{m.group(1)}{m.group(2)}:{m.group(3)}"
        kind = draw(st.sampled_from(["anchor", "alias", "tag", "value", "merge", "complex"]))
        if kind == "anchor":
            name = f"s{len(anchors)}"
            anchors.append(name)
            lines[k] = f"{head}&{name} {m.group(4)}"
        elif kind == "alias" and anchors:
            lines[k] = f"{head}*{draw(st.sampled_from(anchors))}"
        elif kind == "tag":
            lines[k] = f"{head}{draw(st.sampled_from(_TAGS))} {m.group(4)}"
        elif kind == "merge":
            lines.insert(k + 1, f"{m.group(1)}<<: {draw(_yaml_node(2, anchors))}")
        elif kind == "complex":
            lines.insert(k + 1, f"{m.group(1)}? {draw(_yaml_node(1, anchors))}\n{m.group(1)}: 1")
        else:
            lines[k] = head + draw(_yaml_node(3, anchors))
        notes.append(f"{kind} {k}")
    text = "\n".join(lines)
    docs = draw(st.sampled_from(["one", "one", "start", "end", "two", "directive", "tagdirective"]))
    if docs == "start":
        text = "---\n" + text
    elif docs == "end":
        text += "\n...\n"
    elif docs == "two":
        text += "\n---\n" + draw(st.sampled_from(["", "gaitspec: 1", "x", seed.text]))
    elif docs == "directive":
        text = draw(st.sampled_from(["%YAML 1.1", "%YAML 1.2", "%YAML 2.0", "%FOO bar"])) + "\n---\n" + text
    elif docs == "tagdirective":
        text = "%TAG !e! tag:example.com,2000:\n---\n" + text
    return Case(text.encode("utf-8", errors="surrogatepass"), "yaml: " + "; ".join(notes) + f"; {docs}")


@st.composite
def yaml_documents(draw: st.DrawFn) -> Case:
    """Whole documents: random flow mappings of spec keys, alias bombs, recursive aliases."""
    kind = draw(st.sampled_from(["random", "random", "bomb", "recursive", "deep"]))
    if kind == "bomb":
        width, levels = draw(st.integers(2, 10)), draw(st.integers(2, 12))
        rows = ["gaitspec: 1", "name: bomb", "rate_hz: 100", "x0: &l0 [" + ", ".join(["1"] * width) + "]"]
        rows += [f"x{k}: &l{k} [" + ", ".join([f"*l{k - 1}"] * width) + "]" for k in range(1, levels)]
        return Case("\n".join(rows).encode(), f"yaml: alias bomb {width}^{levels}")
    if kind == "recursive":
        return Case(draw(st.sampled_from([b"a: &a [*a]", b"&a {x: *a}", b"gaitspec: 1\nname: &n [*n]\n",
                                          b"&a [&b [*a, *b]]", b"inputs: &i {x: *i}"])), "yaml: recursive alias")
    if kind == "deep":
        n = draw(st.sampled_from([60, 63, 64, 65, 66, 200, 1000, 5000]))
        open_, close = draw(st.sampled_from([("[", "]"), ("{a: ", "}")]))
        return Case(("gaitspec: 1\nx: " + open_ * n + "1" + close * n).encode(), f"yaml: nesting {n}")
    anchors: list[str] = []
    top = ["gaitspec", "name", "rate_hz", "real", "inputs", "params", "signals", "machines", "outputs",
           "invariants", "safety", "doc"]
    entries = [f"{key}: {draw(_yaml_node(3, anchors))}"
               for key in draw(st.lists(st.sampled_from(top), min_size=1, max_size=9))]
    if draw(st.booleans()):
        return Case(("{" + ", ".join(entries) + "}").encode("utf-8", errors="surrogatepass"), "yaml: random flow")
    return Case("\n".join(entries).encode("utf-8", errors="surrogatepass"), "yaml: random block")


def random_yaml() -> st.SearchStrategy[Case]:
    return st.one_of(yaml_features(), yaml_features(), yaml_documents())
