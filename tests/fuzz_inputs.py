"""Hypothesis strategies for what gaitspec reads besides specs: trace CSVs (as bytes), trace
bindings and CAN bindings (as YAML text), and `--set NAME=VALUE` pairs.

Each strategy starts from real material (the bundled recordings, the bundled bindings, the
spec's parameters) and breaks it the way files and command lines break: bad cells, encodings,
separators, line ends, time columns, columns missing or repeated; keys deleted, repeated or
retyped, values of every YAML type, unicode, numbers out of reach; misspelt names, values
out of range. tests/test_fuzz_inputs.py runs them through the command line.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import yaml
from hypothesis import strategies as st

from .conftest import ROOT

DATA = ROOT / "python_sim" / "data"
BINDINGS = ROOT / "spec" / "bindings"
DBC = ROOT / "spec" / "carry_assist.dbc"
RECORDINGS = ("gaitpdb_GaCo01_01.csv", "gaitpdb_GaCo03_01.csv", "gaitprint_healthy_young.csv",
              "gaitprint_healthy_middle.csv")
TRACE_BINDINGS = {"physionet_gaitpdb.yaml": "gaitpdb_GaCo02_01.csv", "gaitprint.yaml": "gaitprint_healthy_middle.csv"}
CAN_BINDINGS = ("can_carry_assist.yaml", "can_carry_assist_ak.yaml")

# ---------------------------------------------------------------- cells and names

BAD_CELLS = (
    "", " ", "abc", "nan", "NaN", "-nan", "inf", "-inf", "+inf", "Infinity", "1e400", "-1e400", "1e-400", "1e39",
    "-0", "0x1A", "0b101", "1_000", "1,5", "0,5", '"0.5"', '"1,5"', '""', '"', " 0.5 ", "\t1", "1.2.3", "1e", "e5",
    ".", "-", "+", "--1", "TRUE", "null", "None", "\u22121", "\u0661\u0662", "\uff11", "\u221e", "\x00", "1\x00",
    "\u00b5", "9" * 400, "0." + "0" * 400 + "1", "1" * 5000, "-1", "1e9", "1e15", "1e300", "5e-324", "0.1e1",
)
NUMBERS = st.one_of(
    st.floats(-1e4, 1e4, allow_nan=False).map(lambda x: f"{x:.6g}"),
    st.integers(-5000, 5000).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)
ODD_TEXT = st.text(st.characters(codec="utf-8"), max_size=8)


@cache
def cell_values() -> st.SearchStrategy[str]:
    return st.one_of(st.sampled_from(BAD_CELLS), NUMBERS, ODD_TEXT)


@cache
def misspelt(name: str) -> st.SearchStrategy[str]:
    """A name with one slip: a letter dropped, doubled or changed, a case change, a space."""
    if not name:
        return st.just("x")
    return st.integers(0, len(name) - 1).flatmap(lambda i: st.sampled_from([
        name[:i] + name[i + 1:], name[:i] + name[i] + name[i:], name[:i] + "x" + name[i + 1:],
        name.upper(), name.capitalize(), name + " ", " " + name, name + "\u00e9", name.replace("_", "-"),
    ]))


# ---------------------------------------------------------------- traces


@dataclass
class Table:
    """A CSV before it is written: header cells and rows of cells (None: an empty line)."""

    header: list[str]
    rows: list[list[str] | None] = field(default_factory=list)


@cache
def recording_lines(name: str) -> tuple[str, ...]:
    return tuple((DATA / name).read_text(encoding="utf-8").splitlines())


@st.composite
def real_excerpt(draw: st.DrawFn) -> Table:
    """Up to 30 consecutive rows of a bundled recording (from anywhere in it)."""
    lines = recording_lines(draw(st.sampled_from(RECORDINGS)))
    n = draw(st.integers(1, 30))
    start = draw(st.one_of(st.just(1), st.integers(1, len(lines) - n)))
    return Table(lines[0].split(","), [line.split(",") for line in lines[start:start + n]])


NATIVE = ["emg", "enable", "hip_vel_l", "hip_vel_r", *[f"fsr_l_{k}" for k in range(8)],
          *[f"fsr_r_{k}" for k in range(8)], "emg_age_ms", "hip_vel_l_age_ms", "contact_l", "contact_r"]


@st.composite
def synthetic_native(draw: st.DrawFn) -> Table:
    """A native-schema trace: time_s and some of the spec's input columns at some rate."""
    cols = draw(st.lists(st.sampled_from(NATIVE), unique=True, max_size=10))
    at = draw(st.integers(0, len(cols)))
    header = [*cols[:at], "time_s", *cols[at:]]
    rate = draw(st.sampled_from([50.0, 100.0, 200.0, 333.3, 1000.0]))
    t0 = draw(st.sampled_from([0.0, 0.0, 12.5, -3.0, 1e6]))
    rows: list[list[str] | None] = []
    for k in range(draw(st.integers(1, 25))):
        row = []
        for c in header:
            if c == "time_s":
                row.append(repr(t0 + k / rate))
            elif c in ("enable", "contact_l", "contact_r"):
                row.append(draw(st.sampled_from(["0", "1", "1"])))
            elif c.endswith("_age_ms"):
                row.append(draw(st.sampled_from(["0", "2", "2.5", "", "40"])))
            else:
                row.append(f"{draw(st.floats(-50, 900, allow_nan=False)):.4g}")
        rows.append(row)
    return Table(header, rows)


def _width(t: Table) -> int:
    return len(t.header)


TIME_EDITS = ("swap", "repeat", "negate", "offset", "gap", "big_gap", "text", "empty", "reverse", "nan", "inf",
              "same", "huge", "hex")


@st.composite
def mutated_table(draw: st.DrawFn, base: st.SearchStrategy[Table]) -> Table:
    """A table with 0 to 4 edits of its cells, time column, columns or rows."""
    t = copy.deepcopy(draw(base))
    for _ in range(draw(st.integers(0, 4))):
        rows = [r for r in t.rows if r is not None]
        op = draw(st.sampled_from(["cell", "cell", "time", "time", "del_col", "dup_col", "extra_col", "rename_col",
                                   "header_cell", "row_cell", "header_only", "blank", "dup_row", "del_row"]))
        if op == "cell" and rows:
            row = draw(st.sampled_from(rows))
            if row:
                row[draw(st.integers(0, len(row) - 1))] = draw(cell_values())
        elif op == "time" and "time_s" in t.header and rows:
            _edit_time(draw, t, t.header.index("time_s"), rows)
        elif op in ("del_col", "dup_col", "rename_col") and t.header:
            c = draw(st.integers(0, _width(t) - 1))
            if op == "del_col":
                del t.header[c]
                for r in rows:
                    del r[c:c + 1]
            elif op == "dup_col":
                t.header.append(t.header[c])
                for r in rows:
                    r.append(r[c] if c < len(r) else "")
            else:
                t.header[c] = draw(misspelt(t.header[c]))
        elif op == "extra_col":
            t.header.append(draw(st.one_of(st.sampled_from([*NATIVE, "time_s", "x", ""]), ODD_TEXT)))
            for r in rows:
                r.append(draw(cell_values()))
        elif op == "header_cell" and t.header:
            del t.header[draw(st.integers(0, _width(t) - 1))]
        elif op == "row_cell" and rows:
            row = draw(st.sampled_from(rows))
            shorter: bool = draw(st.booleans())
            if row and shorter:
                row.pop()
            else:
                row.append(draw(cell_values()))
        elif op == "header_only":
            t.rows = []
        elif op == "blank":
            t.rows.insert(draw(st.integers(0, len(t.rows))), None)
        elif op == "dup_row" and rows:
            t.rows.insert(draw(st.integers(0, len(t.rows))), list(draw(st.sampled_from(rows))))
        elif op == "del_row" and t.rows:
            del t.rows[draw(st.integers(0, len(t.rows) - 1))]
    return t


def _edit_time(draw: st.DrawFn, t: Table, c: int, rows: list[list[str]]) -> None:
    rows = [r for r in rows if c < len(r)]
    if not rows:
        return
    edit = draw(st.sampled_from(TIME_EDITS))
    i = draw(st.integers(0, len(rows) - 1))
    j = draw(st.integers(0, len(rows) - 1))
    if edit == "swap":
        rows[i][c], rows[j][c] = rows[j][c], rows[i][c]
    elif edit == "repeat":
        rows[j][c] = rows[i][c]
    elif edit in ("negate", "offset", "huge", "reverse", "same", "gap", "big_gap"):
        values = []
        for r in rows:
            try:
                values.append(float(r[c]))
            except ValueError:
                return
        if edit == "negate":
            values = [-v for v in values]
        elif edit == "offset":
            values = [v + draw(st.sampled_from([1e9, -1e9, 1e15, 0.001])) for v in values]
        elif edit == "huge":
            values = [v * draw(st.sampled_from([1e300, 1e-300, 1e6])) for v in values]
        elif edit == "reverse":
            values.reverse()
        elif edit == "same":
            values = [values[0]] * len(values)
        else:
            step = draw(st.sampled_from([59.0, 61.0, 1e6])) if edit == "gap" else 1e12
            values = [v + (step if k >= i else 0.0) for k, v in enumerate(values)]
        for r, v in zip(rows, values, strict=True):
            r[c] = repr(v)
    else:
        rows[i][c] = {"text": "t0", "empty": "", "nan": "nan", "inf": "inf", "hex": "0x10"}[edit]


ENCODINGS = ("utf-8", "utf-8", "utf-8", "utf-8", "utf-8-sig", "utf-16", "utf-16-le", "latin-1", "cp1252")


@st.composite
def csv_bytes(draw: st.DrawFn, table: st.SearchStrategy[Table]) -> bytes:
    """A table written with some separator, quoting, line ends and encoding, then maybe bytes broken."""
    t = draw(table)
    sep = draw(st.sampled_from([",", ",", ",", ",", ";", "\t", "mixed"]))
    end = draw(st.sampled_from(["\n", "\n", "\n", "\r\n", "\r", "mixed"]))
    quote = draw(st.sampled_from(["none", "none", "none", "all", "some"]))

    def line(cells: list[str] | None) -> str:
        if cells is None:
            return ""
        s = sep if sep != "mixed" else draw(st.sampled_from([",", ";", "\t"]))
        if quote == "all" or (quote == "some" and draw(st.booleans())):
            cells = [f'"{x}"' for x in cells]
        return s.join(cells)

    lines = [line(t.header)] + [line(r) for r in t.rows]
    ends = [end if end != "mixed" else draw(st.sampled_from(["\n", "\r\n", "\r"])) for _ in lines]
    if not draw(st.booleans()) or len(lines) == 0:
        ends[-1] = ""  # no line end after the last line
    text = "".join(s + e for s, e in zip(lines, ends, strict=True))
    text += draw(st.sampled_from(["", "", "\n", "\n\n", "\r\n", " \n"]))
    encoding = draw(st.sampled_from(ENCODINGS))
    if encoding in ("latin-1", "cp1252") and draw(st.booleans()):
        text = text.replace("_", "\u00b5", 1)  # a character outside ASCII, as a unit would bring
    data = text.encode(encoding, errors="replace")
    edit = draw(st.sampled_from(["none"] * 6 + ["bytes", "truncate", "empty"]))
    if edit == "bytes":
        at = draw(st.integers(0, len(data)))
        data = data[:at] + draw(st.sampled_from([b"\xff", b"\xc3", b"\x80", b"\xed\xa0\x80", b"\xef\xbb\xbf", b"\x00"])) + data[at:]
    elif edit == "truncate":
        data = data[:draw(st.integers(0, len(data)))]
    elif edit == "empty":
        data = b""
    return data


def traces() -> st.SearchStrategy[bytes]:
    return csv_bytes(mutated_table(st.one_of(real_excerpt(), synthetic_native())))


# ---------------------------------------------------------------- bindings (YAML trees)


def tree_paths(node: object, prefix: tuple[object, ...] = ()) -> list[tuple[object, ...]]:
    """Every key and list index of a YAML tree, as a path from the root."""
    out: list[tuple[object, ...]] = []
    items: list[tuple[object, object]] = []
    if isinstance(node, dict):
        items = list(node.items())
    elif isinstance(node, list):
        items = list(enumerate(node))
    for k, v in items:
        out.append((*prefix, k))
        out += tree_paths(v, (*prefix, k))
    return out


HUGE = (10 ** 400, -(10 ** 400), 2 ** 64, 1e308, -1e308, 5e-324, 1e-320, -0.0, float("nan"), float("inf"),
        float("-inf"), 1e39, 0, -1, 1, 2, 127, 128, 1_000_000, 1_000_001, 0.5, 3.75)
WORDS = ("", " ", "x", "time_s", "fsr_l", "emg", "enable", "hip_vel_l", "contact_l", "rate_hz", "column", "columns",
         "constant", "scale", "\u00e9mg", "\u6642\u9593", "\U0001f9b5", "a" * 300, "on", "yes", "null", "~", "1e2",
         "6e-1", ".inf", "0x10", "-", "*", "&a", "!!str", "{", "[", "'", '"', "#", ": ", "a\nb", "\t")


@cache
def odd_values(extra: tuple[str, ...] = ()) -> st.SearchStrategy[Any]:
    """A replacement for any YAML value: another type, another name, a number out of reach."""
    leaf = st.one_of(st.none(), st.booleans(), st.sampled_from(HUGE), st.integers(), st.floats(),
                     st.sampled_from(WORDS + extra), ODD_TEXT)
    return st.one_of(leaf, leaf, st.lists(leaf, max_size=9), st.dictionaries(st.sampled_from(WORDS + extra), leaf,
                                                                               max_size=3))


def _set(tree: Any, path: tuple[object, ...], value: object, op: str) -> None:
    node = tree
    for k in path[:-1]:
        node = node[k]
    last = path[-1]
    if op == "delete":
        del node[last]
    elif op == "rename" and isinstance(node, dict) and isinstance(last, str):
        node[value if isinstance(value, str) else f"{last}_"] = node.pop(last)
    else:
        node[last] = value


@st.composite
def mutated_yaml(draw: st.DrawFn, tree: Any, extra: tuple[str, ...] = ()) -> str:
    """A binding tree with 1 to 3 keys deleted, renamed or given odd values, written as YAML,
    then maybe a line repeated (a duplicate key), dropped, or the text cut or broken."""
    t = copy.deepcopy(tree)
    for _ in range(draw(st.integers(1, 3))):
        paths = tree_paths(t)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        op = draw(st.sampled_from(["value", "value", "value", "delete", "rename", "add"]))
        if op == "add":
            node = t
            for k in path[:-1]:
                node = node[k]
            if isinstance(node, dict):
                node[draw(st.sampled_from(WORDS + extra))] = draw(odd_values(extra))
            continue
        value = draw(misspelt(str(path[-1]))) if op == "rename" else draw(odd_values(extra))
        _set(t, path, value, op)
    text = yaml.dump(t, Dumper=DUMPER, sort_keys=False, allow_unicode=draw(st.booleans()),
                     default_flow_style=draw(st.sampled_from([False, None])), width=10 ** 6)
    lines = text.splitlines(keepends=True)
    edit = draw(st.sampled_from(["none"] * 5 + ["dup", "drop", "cut", "tab", "bytes", "bom"]))
    if lines and edit in ("dup", "drop", "tab"):
        i = draw(st.integers(0, len(lines) - 1))
        if edit == "dup":
            lines.insert(i, lines[i])
        elif edit == "drop":
            del lines[i]
        else:
            lines[i] = "\t" + lines[i].lstrip(" ")
    text = "".join(lines)
    if edit == "cut":
        text = text[:draw(st.integers(0, len(text)))]
    elif edit == "bom":
        text = "\ufeff" + text
    elif edit == "bytes":
        at = draw(st.integers(0, len(text)))
        text = text[:at] + "\udcff" + text[at:]  # written with surrogateescape: a byte that is not UTF-8
    return text


DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml's, when PyYAML has it


@cache
def binding_tree(name: str) -> Any:
    return yaml.safe_load((BINDINGS / name).read_text(encoding="utf-8"))


@cache
def dbc_names() -> tuple[str, ...]:
    """Message and signal names of the DBC, as values a mutated CAN binding can pick."""
    names: set[str] = set()
    for line in DBC.read_text(encoding="utf-8").splitlines():
        parts = line.split()
        if parts[:1] == ["BO_"] and len(parts) > 2:
            names.add(parts[2].rstrip(":"))
        elif parts[:1] == ["SG_"] and len(parts) > 1:
            names.add(parts[1])
    return tuple(sorted(names))


def trace_bindings() -> st.SearchStrategy[tuple[str, str]]:
    """(binding YAML, the recording it is run on): usually its own, sometimes the other one."""
    def one(name: str) -> st.SearchStrategy[tuple[str, str]]:
        header = tuple(recording_lines(TRACE_BINDINGS[name])[0].split(","))
        return st.tuples(mutated_yaml(binding_tree(name), header),
                         st.sampled_from([TRACE_BINDINGS[name]] * 4 + list(TRACE_BINDINGS.values())))
    return st.sampled_from(sorted(TRACE_BINDINGS)).flatmap(one)


def can_bindings() -> st.SearchStrategy[str]:
    """A bundled CAN binding (its dbc given as a path that resolves from anywhere), mutated."""
    def one(name: str) -> st.SearchStrategy[str]:
        tree = copy.deepcopy(binding_tree(name))
        tree["dbc"] = str(DBC)
        return mutated_yaml(tree, (*dbc_names(), str(DBC), "carry_assist.dbc", "ak_mit", "gaitspec", "tau_l", "gait",
                                   "rad/s -> deg/s", "deg/s -> rad/s", "x -> y"))
    return st.sampled_from(CAN_BINDINGS).flatmap(one)


# ---------------------------------------------------------------- --set NAME=VALUE


@dataclass(frozen=True)
class ParamInfo:
    """What the fuzzer knows of a parameter, to say whether a `--set` value is valid."""

    name: str
    kind: str  # real, bool or enum
    lo: float = 0.0
    hi: float = 0.0
    members: tuple[str, ...] = ()


def set_values(p: ParamInfo) -> st.SearchStrategy[str]:
    inside = st.floats(p.lo, p.hi, allow_nan=False) if p.kind == "real" else st.just(0.0)
    outside = st.one_of(st.floats(max_value=p.lo, exclude_max=True), st.floats(min_value=p.hi, exclude_min=True))
    common = st.sampled_from(["", " ", "=", "==", "1=2", "nan", "NaN", "inf", "-inf", "+inf", "infinity", "1e400",
                              "-1e400", "1e-400", "-0", "+0", "0", "1", "0.0", ".5", "5.", "1e3", "1E-2", "0x10",
                              "1_0", "\u0661", "\uff15", "\u22121", "true", "false", "True", "FALSE", "yes", "on",
                              "2", "-1", "1,5", "\x00", "\u00e9", " 1 ", "1 2", "++1", "1e", "e1", "."])
    typed: list[st.SearchStrategy[str]] = [common, ODD_TEXT]
    if p.kind == "real":
        typed += [inside.map(repr), inside.map(lambda x: f"{x:g}"), inside.map(lambda x: f"{x:.3e}"),
                  outside.map(repr), st.sampled_from([repr(p.lo), repr(p.hi), f"{p.lo:g}", f"{p.hi:g}"])]
    elif p.kind == "enum":
        typed += [st.sampled_from(p.members), st.sampled_from(p.members).flatmap(misspelt)]
    return st.one_of(*typed)


def set_pairs(params: tuple[ParamInfo, ...]) -> st.SearchStrategy[list[str]]:
    """One to three `--set` arguments: real names (or slips of them, or noise) with values."""
    def pair(p: ParamInfo) -> st.SearchStrategy[str]:
        name = st.one_of(st.just(p.name), st.just(p.name), st.just(p.name), misspelt(p.name),
                         st.sampled_from(["", " ", "=", "x", "\u00e9"]), ODD_TEXT)
        form = st.sampled_from(["{n}={v}", "{n}={v}", "{n}={v}", "{n}", "{n}=={v}", "{n}={v}={v}", " {n} = {v} "])
        return st.tuples(name, set_values(p), form).map(lambda x: x[2].format(n=x[0], v=x[1]))
    return st.lists(st.sampled_from(params).flatmap(pair), min_size=1, max_size=3)
