"""Bindings: which CSV columns feed which spec input, and how the rows are timed.

A binding file (spec/bindings/*.yaml, docs/traces.md) maps a recording's own columns to the
spec's inputs once; the native schema is the binding that names columns after the inputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from gaitspec import ir
from gaitspec.errors import Loc, SpecError, undecodable
from gaitspec.frontend.limits import FLOAT32_MAX, finite_in
from gaitspec.yamlsrc import Map, Node, Scalar, Seq, load_yaml

REFERENCE_COLUMNS = ("contact_l", "contact_r")


@dataclass
class Source:
    """Where one input comes from: CSV columns (one per element) or a constant."""

    columns: list[str] = field(default_factory=list)
    constant: float | None = None
    scale: float = 1.0
    loc: Loc | None = None  # the binding entry, for messages


@dataclass
class Binding:
    name: str
    match: list[str]
    time: str
    inputs: dict[str, Source]
    reference: dict[str, str]
    file: str = ""
    rate_hz: float | None = None  # the recording's nominal rate: rows are timed by index


def bundled_bindings() -> list[Path]:
    root = resources.files("gaitspec.specs").joinpath("bindings")
    # can_*.yaml are CAN bindings (gaitspec.can), not trace bindings; hidden files are no one's
    return sorted(Path(str(p)) for p in root.iterdir()
                  if p.name.endswith(".yaml") and not p.name.startswith(("can_", ".")))


def load_binding(path: str | Path) -> Binding:
    file = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise SpecError(None, f"{file}: cannot read the binding: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise undecodable(data, file, exc, "the binding") from None
    root = load_yaml(text, file)
    if not isinstance(root, Map):
        raise SpecError(root.loc, "a binding must be a mapping")
    allowed = {"binding", "doc", "match", "time", "inputs", "reference"}
    for key, (k, _) in root.entries.items():
        if key not in allowed:
            raise SpecError(k.loc, f"unknown key '{key}' in binding (expected one of: {', '.join(sorted(allowed))})")
    ver = root.get("binding")
    if not isinstance(ver, Scalar) or ver.value != 1 or isinstance(ver.value, bool):
        raise SpecError(ver.loc if ver else root.loc, "a binding starts with 'binding: 1'")
    match = _names(root.get("match"), "match")
    time_col, rate_hz = _time(root.get("time"))
    inode = root.get("inputs")
    if not isinstance(inode, Map):
        raise SpecError(inode.loc if inode else root.loc, "a binding needs 'inputs' (a mapping)")
    inputs = {name: _source(v, k.loc, name) for name, (k, v) in inode.entries.items()}
    reference: dict[str, str] = {}
    rnode = root.get("reference")
    if rnode is not None:
        if not isinstance(rnode, Map):
            raise SpecError(rnode.loc, "'reference' must map a reference name to a column, as {contact_l: COLUMN}")
        for ref_name, (_, v) in rnode.entries.items():
            reference[ref_name] = _column_name(v, f"reference '{ref_name}'")
    return Binding(Path(file).stem, match, time_col, inputs, reference, file, rate_hz)


def shown(node: Node) -> str:
    """A YAML value as a message quotes it, with how YAML 1.1 read it when that misleads."""
    if isinstance(node, Scalar):
        if isinstance(node.value, bool):
            text = "true" if node.value else "false"
        elif node.value is None:
            text = "an empty value"
        else:
            text = repr(node.value) if isinstance(node.value, str) else str(node.value)
        reading = node.yaml_reading()
        return f"{text} ({reading})" if reading else text
    return "a list" if isinstance(node, Seq) else "a mapping"


def _column_name(node: Node, what: str) -> str:
    if not (isinstance(node, Scalar) and isinstance(node.value, str) and node.value):
        raise SpecError(node.loc, f"{what}: a column name is text, not {shown(node)}")
    return node.value


def _names(node: Node | None, what: str) -> list[str]:
    if node is None:
        return []
    if not isinstance(node, Seq):
        raise SpecError(node.loc, f"'{what}' must be a list of column names, not {shown(node)}")
    return [_column_name(i, what) for i in node.items]


def _real(node: Node) -> float | None:
    """A YAML number as a float; None for anything else, and for an integer beyond a float's range."""
    value = node.value if isinstance(node, Scalar) else None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        return float(value)
    except OverflowError:
        return None


def _number(node: Node, what: str) -> float:
    value = _real(node)
    if value is None or not math.isfinite(value):
        raise SpecError(node.loc, f"{what} must be a finite number, not {shown(node)}")
    return value


def _time(node: Node | None) -> tuple[str, float | None]:
    """`time: COLUMN` or `time: {column: COLUMN, rate_hz: RATE}`."""
    if node is None:
        return "time_s", None
    if isinstance(node, Scalar):
        return _column_name(node, "time"), None
    if not isinstance(node, Map):
        raise SpecError(node.loc, "'time' must be a column name or {column: NAME, rate_hz: RATE}")
    column, rate = "time_s", None
    for key, (k, v) in node.entries.items():
        if key == "column":
            column = _column_name(v, "time: column")
        elif key == "rate_hz":
            value = _real(v)
            if value is None or not (0 < value < math.inf):
                raise SpecError(v.loc, f"time: rate_hz must be a positive number of samples per second, not {shown(v)}")
            rate = value
        else:
            raise SpecError(k.loc, f"unknown key '{key}' in time (expected column, rate_hz)")
    return column, rate


def _source(node: Node, loc: Loc, name: str) -> Source:
    if not isinstance(node, Map):
        raise SpecError(node.loc, f"input '{name}': give {{column: NAME}}, {{columns: [...]}} or {{constant: VALUE}}, "
                                  f"not {shown(node)}")
    src = Source(loc=loc)
    for key, (k, v) in node.entries.items():
        if key == "column":
            src.columns = [_column_name(v, f"input '{name}': column")]
        elif key == "columns":
            src.columns = _names(v, f"input '{name}': columns")
        elif key == "constant":
            src.constant = _number(v, f"input '{name}': constant")
        elif key == "scale":
            src.scale = _number(v, f"input '{name}': scale")
        else:
            raise SpecError(k.loc, f"input '{name}': unknown key '{key}' (expected column, columns, constant, scale)")
    if not src.columns and src.constant is None:
        raise SpecError(loc, f"input '{name}': no column and no constant")
    if src.columns and src.constant is not None:
        raise SpecError(loc, f"input '{name}': give columns or a constant, not both")
    return src


def check_against(b: Binding, spec: ir.Spec) -> None:
    """Every bound name is an input of the spec, with one column per element."""
    inputs = {i.name: i for i in spec.inputs}
    for name, src in b.inputs.items():
        inp = inputs.get(name)
        where = src.loc
        if inp is None:
            raise SpecError(where, f"binding names '{name}', which is not an input of {spec.name} "
                                   f"(inputs: {', '.join(inputs)})")
        if src.constant is not None and not finite_in(spec.real, src.constant):
            raise SpecError(where, f"input '{name}': constant {src.constant:g} is beyond the float32 range of "
                                   f"{spec.name} (largest magnitude {FLOAT32_MAX:.7g})")
        if src.columns and len(src.columns) != inp.width:
            shape = "a scalar: give one column" if inp.size is None else f"an array of {inp.size}: give {inp.size} columns"
            raise SpecError(where, f"input '{name}' is {shape}, not {len(src.columns)}")


def native_binding(spec: ir.Spec, header: list[str]) -> Binding:
    """The native schema: columns named after the spec's inputs."""
    inputs: dict[str, Source] = {}
    for i in spec.inputs:
        cols = native_columns(i)
        if all(c in header for c in cols):
            inputs[i.name] = Source(cols)
    ref = {c: c for c in REFERENCE_COLUMNS if c in header}
    return Binding("native", [], "time_s", inputs, ref)


def native_columns(i: ir.Input) -> list[str]:
    return [i.name] if i.size is None else [f"{i.name}_{k}" for k in range(i.size)]


def choose_binding(spec: ir.Spec, header: list[str], binding: str | Path | None) -> Binding:
    if binding is not None:
        return load_binding(binding)
    for path in bundled_bindings():
        b = load_binding(path)
        if b.match and all(c in header for c in b.match):
            return b
    return native_binding(spec, header)
