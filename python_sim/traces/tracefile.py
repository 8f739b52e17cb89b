"""CSV recordings -> Trace at the spec's rate.

Two kinds of CSV are read without conversion:

* the native trace schema (docs/traces.md): `time_s`, one column per scalar input named after
  it, array inputs as `<input>_0 .. <input>_<n-1>`, optional `<input>_age_ms`, optional
  reference columns `contact_l`, `contact_r`;
* any recording for which a binding file (spec/bindings/*.yaml) maps its columns to the
  spec's inputs; a bundled binding is chosen automatically when its `match` columns are all
  in the header.

Resampling is sample-and-hold, as a fixed-rate controller sees its sensors: at each tick the
latest sample at or before the tick is used and its age is the time since that sample. An
empty cell means no sample (the value ages, and goes stale past its deadline); the text `nan`
is a sample whose value is NaN. Inputs with no source stay absent: never fresh.
"""

from __future__ import annotations

import csv
import math
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from gaitspec import ir
from gaitspec.errors import Loc, SpecError, UsageError
from gaitspec.sim.traces.trace import NEVER_MS, Trace, empty_inputs
from gaitspec.yamlsrc import Map, Scalar, Seq, load_yaml

REFERENCE_COLUMNS = ("contact_l", "contact_r")


@dataclass
class Source:
    """Where one input comes from: CSV columns (one per element) or a constant."""

    columns: list[str] = field(default_factory=list)
    constant: float | None = None
    scale: float = 1.0


@dataclass
class Binding:
    name: str
    match: list[str]
    time: str
    inputs: dict[str, Source]
    reference: dict[str, str]
    file: str = ""
    rate_hz: float | None = None  # the recording's nominal rate: rows are timed by index


# ---------------------------------------------------------------- bindings


def bundled_bindings() -> list[Path]:
    root = resources.files("gaitspec.specs").joinpath("bindings")
    # can_*.yaml are CAN bindings (gaitspec.can), not trace bindings
    return sorted(Path(str(p)) for p in root.iterdir() if str(p).endswith(".yaml") and not p.name.startswith("can_"))


def bundled_recording(name: str) -> Path:
    """A recording shipped in python_sim/data, such as `gaitpdb_GaCo01_01.csv`."""
    return Path(str(resources.files("gaitspec.sim").joinpath("data", name)))


def load_binding(path: str | Path) -> Binding:
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecError(None, f"{file}: cannot read the binding: {exc}") from None
    root = load_yaml(text, file)
    if not isinstance(root, Map):
        raise SpecError(root.loc, "a binding must be a mapping")
    allowed = {"binding", "doc", "match", "time", "inputs", "reference"}
    for key, (k, _) in root.entries.items():
        if key not in allowed:
            raise SpecError(k.loc, f"unknown key '{key}' in binding (expected one of: {', '.join(sorted(allowed))})")
    ver = root.get("binding")
    if not isinstance(ver, Scalar) or ver.value != 1:
        raise SpecError(ver.loc if ver else root.loc, "a binding starts with 'binding: 1'")
    match = _names(root.get("match"), root.loc, "match")
    time_col, rate_hz = _time(root.get("time"))
    inputs: dict[str, Source] = {}
    inode = root.get("inputs")
    if not isinstance(inode, Map):
        raise SpecError(inode.loc if inode else root.loc, "a binding needs 'inputs' (a mapping)")
    for name, (k, v) in inode.entries.items():
        inputs[name] = _source(v, k.loc, name)
    reference: dict[str, str] = {}
    if isinstance(rnode := root.get("reference"), Map):
        reference = {n: str(v.value) for n, (_, v) in rnode.entries.items() if isinstance(v, Scalar)}
    return Binding(Path(file).stem, match, time_col, inputs, reference, file, rate_hz)


def _time(node: object) -> tuple[str, float | None]:
    """`time: COLUMN` or `time: {column: COLUMN, rate_hz: RATE}`."""
    if node is None:
        return "time_s", None
    if isinstance(node, Scalar) and isinstance(node.value, str):
        return node.value, None
    if not isinstance(node, Map):
        raise SpecError(getattr(node, "loc", None), "'time' must be a column name or {column: NAME, rate_hz: RATE}")
    column, rate = "time_s", None
    for key, (k, v) in node.entries.items():
        if key == "column":
            if not (isinstance(v, Scalar) and isinstance(v.value, str)):
                raise SpecError(v.loc, "time: 'column' must be a column name")
            column = v.value
        elif key == "rate_hz":
            value = v.value if isinstance(v, Scalar) else None
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 < value < math.inf):
                raise SpecError(v.loc, f"time: rate_hz must be a positive number of samples per second, not {_shown(v)}")
            rate = float(value)
        else:
            raise SpecError(k.loc, f"unknown key '{key}' in time (expected column, rate_hz)")
    return column, rate


def _shown(node: object) -> str:
    """A YAML value as the message quotes it."""
    if isinstance(node, Scalar):
        return repr(node.value) if isinstance(node.value, str) else str(node.value)
    return "a list" if isinstance(node, Seq) else "a mapping"


def _names(node: object, loc: Loc, what: str) -> list[str]:
    if node is None:
        return []
    if not isinstance(node, Seq):
        raise SpecError(getattr(node, "loc", loc), f"'{what}' must be a list of column names")
    return [str(i.value) for i in node.items if isinstance(i, Scalar)]


def _source(node: object, loc: Loc, name: str) -> Source:
    if not isinstance(node, Map):
        raise SpecError(getattr(node, "loc", loc), f"input '{name}': give {{column: NAME}}, {{columns: [...]}} or {{constant: VALUE}}")
    src = Source()
    for key, (k, v) in node.entries.items():
        if key == "column" and isinstance(v, Scalar):
            src.columns = [str(v.value)]
        elif key == "columns":
            src.columns = _names(v, k.loc, "columns")
        elif key == "constant" and isinstance(v, Scalar) and isinstance(v.value, (int, float)):
            src.constant = float(v.value)
        elif key == "scale" and isinstance(v, Scalar) and isinstance(v.value, (int, float)):
            src.scale = float(v.value)
        else:
            raise SpecError(k.loc, f"input '{name}': bad or unknown key '{key}' (column, columns, constant, scale)")
    if not src.columns and src.constant is None:
        raise SpecError(loc, f"input '{name}': no column and no constant")
    return src


def native_binding(spec: ir.Spec, header: list[str]) -> Binding:
    """The native schema: columns named after the spec's inputs."""
    inputs: dict[str, Source] = {}
    for i in spec.inputs:
        cols = [i.name] if i.size is None else [f"{i.name}_{k}" for k in range(i.size)]
        if all(c in header for c in cols):
            inputs[i.name] = Source(cols)
    ref = {c: c for c in REFERENCE_COLUMNS if c in header}
    return Binding("native", [], "time_s", inputs, ref)


def choose_binding(spec: ir.Spec, header: list[str], binding: str | Path | None) -> Binding:
    if binding is not None:
        return load_binding(binding)
    for path in bundled_bindings():
        b = load_binding(path)
        if b.match and all(c in header for c in b.match):
            return b
    return native_binding(spec, header)


# ---------------------------------------------------------------- CSV reading


def _read_csv(path: Path) -> tuple[list[str], dict[str, tuple[np.ndarray, np.ndarray]]]:
    """Columns as (values, present) arrays; an empty cell is absent, `nan` a NaN value."""
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise UsageError(f"{path}: cannot read the trace: {exc}") from None
    if not rows:
        raise UsageError(f"{path}:1: the trace is empty")
    header = [h.strip() for h in rows[0]]
    if len(set(header)) != len(header):
        raise UsageError(f"{path}:1: duplicate column names in the header")
    n = len(rows) - 1
    vals = np.full((n, len(header)), np.nan)
    present = np.zeros((n, len(header)), dtype=bool)
    for r, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise UsageError(f"{path}:{r + 2}: {len(row)} cells, but the header has {len(header)}")
        for c, cell in enumerate(row):
            cell = cell.strip()
            if cell == "":
                continue
            try:
                vals[r, c] = float(cell)
            except ValueError:
                raise UsageError(f"{path}:{r + 2}: column '{header[c]}': '{cell}' is not a number") from None
            present[r, c] = True
    return header, {h: (vals[:, c], present[:, c]) for c, h in enumerate(header)}


def _hold(sample_t: np.ndarray, tick_t: np.ndarray) -> np.ndarray:
    """Index of the latest sample at or before each tick (-1 if none)."""
    return np.searchsorted(sample_t, tick_t + 1e-9, side="right") - 1


def _row_times(path: Path, b: Binding, t: np.ndarray) -> np.ndarray:
    """The time of each row: from the column, or by index at the binding's declared rate."""
    if not np.all(np.isfinite(t)):
        row = int(np.argmin(np.isfinite(t))) + 2
        raise UsageError(f"{path}:{row}: column '{b.time}': time must be a finite number")
    if b.rate_hz is not None:
        by_index: np.ndarray = t[0] + np.arange(len(t)) / b.rate_hz
        off = np.abs(t - by_index) * b.rate_hz
        if np.any(off > 1.0 + 1e-6):
            i = int(np.argmax(off > 1.0 + 1e-6))
            raise UsageError(f"{path}:{i + 2}: column '{b.time}' reads {t[i]:g} s, but data row {i + 1} of a "
                             f"{b.rate_hz:g} Hz recording is at {by_index[i]:g} s: more than one sample apart "
                             f"(binding {b.name} declares rate_hz: {b.rate_hz:g})")
        return by_index
    step = np.diff(t)
    if np.any(step < 0):
        i = int(np.argmax(step < 0))
        raise UsageError(f"{path}:{i + 3}: time goes back from {t[i]:g} s to {t[i + 1]:g} s")
    repeats = int(np.count_nonzero(step == 0))
    if repeats:
        i = int(np.argmax(step == 0))
        rows = "1 row repeats" if repeats == 1 else f"{repeats} rows repeat"
        _warn(f"{path}:{i + 3}: warning: {rows} the time stamp of the row before "
              f"(the later row wins); declare the recording's rate in a binding "
              f"(time: {{column: {b.time}, rate_hz: RATE}}) to time rows by index")
    return t


def _warn(message: str) -> None:
    print(message, file=sys.stderr)


def load_trace(spec: ir.Spec, path: str | Path, binding: str | Path | None = None) -> Trace:
    """Read a CSV recording and resample it to the spec's rate."""
    p = Path(path)
    header, cols = _read_csv(p)
    b = choose_binding(spec, header, binding)
    if b.time not in cols:
        raise UsageError(f"{p}:1: no time column '{b.time}' (binding: {b.name})")
    t, t_ok = cols[b.time]
    if not t_ok.all():
        raise UsageError(f"{p}:{int(np.argmin(t_ok)) + 2}: empty time cell")
    if len(t) == 0:
        raise UsageError(f"{p}:2: the trace has no rows")
    t = _row_times(p, b, t)
    names = {i.name for i in spec.inputs}
    for name, bound in b.inputs.items():
        if name not in names:
            raise UsageError(f"{b.file or p}: binding names '{name}', which is not an input of {spec.name}")
        for c in bound.columns:
            if c not in cols:
                raise UsageError(f"{p}:1: binding {b.name} needs column '{c}' for input '{name}'")
    rate = spec.rate_hz
    n_ticks = math.floor((t[-1] - t[0]) * rate + 1e-6) + 1
    tick_t = t[0] + np.arange(n_ticks) / rate
    values, ages = empty_inputs(spec, n_ticks)
    for inp in spec.inputs:
        src = b.inputs.get(inp.name)
        if src is None:
            continue
        if src.constant is not None:
            values[inp.name][...] = src.constant
            ages[inp.name][:] = 0
            continue
        data = np.stack([cols[c][0] for c in src.columns], axis=1) * src.scale
        ok = np.all(np.stack([cols[c][1] for c in src.columns], axis=1), axis=1)
        rows = np.flatnonzero(ok)
        idx = _hold(t[rows], tick_t)
        have = idx >= 0
        src_rows = rows[np.where(have, idx, 0)]
        v = data[src_rows]
        v[~have] = np.nan
        values[inp.name][...] = v.reshape(values[inp.name].shape)
        age = np.rint((tick_t - t[src_rows]) * 1000.0)
        if f"{inp.name}_age_ms" in cols:
            age = age + np.nan_to_num(cols[f"{inp.name}_age_ms"][0][src_rows], nan=NEVER_MS)
        age = np.clip(age, 0, NEVER_MS)
        age[~have] = NEVER_MS
        ages[inp.name] = age.astype(np.uint32)
    reference: dict[str, np.ndarray] = {}
    for ref_name, col in b.reference.items():
        if col in cols:
            rv, rok = cols[col]
            rows = np.flatnonzero(rok)
            idx = _hold(t[rows], tick_t)
            reference[ref_name] = np.where(idx >= 0, rv[rows[np.maximum(idx, 0)]], np.nan)
    return Trace(rate, tick_t, values, ages, reference, f"{p.name} ({b.name})")


def write_trace(spec: ir.Spec, trace: Trace, path: str | Path) -> None:
    """Write a trace in the native schema, ages included, so that it replays exactly."""
    header = ["time_s"]
    for i in spec.inputs:
        header += [i.name] if i.size is None else [f"{i.name}_{k}" for k in range(i.size)]
        header.append(f"{i.name}_age_ms")
    header += list(trace.reference)
    with Path(path).open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for k in range(trace.ticks):
            row: list[str] = [repr(float(trace.time_s[k]))]
            for i in spec.inputs:
                v = trace.values[i.name][k]
                cells = [v] if i.size is None else list(v)
                row += [_cell(float(x)) for x in cells]
                row.append(str(int(trace.ages_ms[i.name][k])))
            row += [_cell(float(trace.reference[r][k])) for r in trace.reference]
            w.writerow(row)


def _cell(x: float) -> str:
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(x)
