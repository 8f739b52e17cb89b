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

Memory: only the columns the spec needs are kept, in the spec's real type (docs/traces.md
gives the cost of a long log).
"""

from __future__ import annotations

import csv
import difflib
import math
import sys
from collections.abc import Callable
from importlib import resources
from pathlib import Path

import numpy as np

from gaitspec import ir
from gaitspec.errors import UsageError
from gaitspec.sim.traces.binding import Binding, check_against, choose_binding, native_columns
from gaitspec.sim.traces.csvcolumns import Block, CsvColumns, Group, located, warning
from gaitspec.sim.traces.trace import NEVER_MS, Trace

# The longest time between two rows that is read without being asked (load_trace's max_gap_s,
# the CLI's --max-gap): a longer gap is more often a clock jump or two logs run together than
# a recording, and it would be simulated tick by tick.
MAX_GAP_S = 60.0
# No trace longer than this many ticks (about 28 hours at 1 kHz, some 10 GB in memory).
MAX_TICKS = 100_000_000


def bundled_recording(name: str) -> Path:
    """A recording shipped in python_sim/data, such as `gaitpdb_GaCo01_01.csv`."""
    return Path(str(resources.files("gaitspec.sim").joinpath("data", name)))


def print_warning(message: str) -> None:
    print(message, file=sys.stderr)


def load_trace(spec: ir.Spec, path: str | Path, binding: str | Path | None = None, *,
               max_gap_s: float = MAX_GAP_S, warn: Callable[[str], None] = print_warning) -> Trace:
    """Read a CSV recording and resample it to the spec's rate.

    Warnings (`FILE:LINE:COL: warning: ...`) go to `warn` and are kept in `Trace.warnings`.
    """
    p = Path(path)
    if not max_gap_s > 0:
        raise UsageError(f"the longest gap between rows (max_gap_s, --max-gap) must be a positive number of seconds, "
                         f"not {max_gap_s:g}")
    notes: list[str] = []

    def note(message: str) -> None:
        notes.append(message)
        warn(message)

    csvf = CsvColumns(p, note)
    header = csvf.header
    b = choose_binding(spec, header, binding)
    check_against(b, spec)
    if b.time not in header:
        raise located(p, 1, 1, f"no time column '{b.time}'{_like(b.time, header)} (binding: {b.name})")
    real = np.float32 if spec.real == "float32" else np.float64
    groups: dict[str, Group] = {"": Group((b.time,), np.float64)}
    for inp in spec.inputs:
        src = b.inputs.get(inp.name)
        if src is None:
            _absent(p, spec, b, inp, header, note)
            continue
        for c in src.columns:
            if c not in header:
                raise located(p, 1, 1, f"binding {b.name} needs column '{c}' for input '{inp.name}'{_like(c, header)}")
        if src.columns:
            groups[inp.name] = Group(tuple(src.columns), real, src.scale)
            if f"{inp.name}_age_ms" in header:
                groups[inp.name + "_age_ms"] = Group((f"{inp.name}_age_ms",), np.float64)
    for ref_name, col in b.reference.items():
        if col in header:
            groups["ref:" + ref_name] = Group((col,), np.float32)
    rows, blocks = csvf.read(groups)
    if rows == 0:
        raise located(p, 2, 1, "the trace has no rows")
    t = _row_times(p, b, blocks.pop(""), _col(header, header.index(b.time)), max_gap_s, note)
    rate = spec.rate_hz
    n_ticks = math.floor((t[-1] - t[0]) * rate + 1e-6) + 1
    if n_ticks > MAX_TICKS:
        raise located(p, rows + 1, 1, f"the trace spans {t[-1] - t[0]:g} s: {n_ticks} ticks at {rate:g} Hz, "
                         f"more than the {MAX_TICKS} a run holds")
    tick_t = t[0] + np.arange(n_ticks) / rate
    aligned = n_ticks == rows and bool(np.array_equal(tick_t, t))
    values: dict[str, np.ndarray] = {}
    ages: dict[str, np.ndarray] = {}
    for inp in spec.inputs:
        shape = (n_ticks,) if inp.size is None else (n_ticks, inp.size)
        src = b.inputs.get(inp.name)
        block = blocks.pop(inp.name, None)
        if src is not None and src.constant is not None:
            values[inp.name] = np.full(shape, src.constant, dtype=real)
            ages[inp.name] = np.zeros(n_ticks, dtype=np.uint32)
            continue
        held = None if block is None else _hold_block(block, t, tick_t, aligned)
        if held is None:
            if block is not None:
                first = header.index(b.inputs[inp.name].columns[0])
                note(warning(p, 1, _col(header, first), f"no row has a value for input '{inp.name}' "
                     f"(column{'s' if inp.size else ''} {', '.join(b.inputs[inp.name].columns)}): it is never fresh"))
            values[inp.name] = np.full(shape, np.nan, dtype=real)
            ages[inp.name] = np.full(n_ticks, NEVER_MS, dtype=np.uint32)
            continue
        v, src_rows, have = held
        values[inp.name] = v.reshape(shape)
        extra = blocks.pop(inp.name + "_age_ms", None)
        ages[inp.name] = _ages(p, header, f"{inp.name}_age_ms", tick_t, t, src_rows, have, extra)
    reference: dict[str, np.ndarray] = {}
    for ref_name in b.reference:
        block = blocks.pop("ref:" + ref_name, None)
        if block is not None:
            held = _hold_block(block, t, tick_t, aligned)
            reference[ref_name] = (held[0][:, 0] if held is not None
                                   else np.full(n_ticks, np.nan, dtype=np.float32))
    return Trace(rate, tick_t, values, ages, reference, f"{p.name} ({b.name})", notes)


def _col(header: list[str], c: int) -> int:
    return 1 + sum(len(x) + 1 for x in header[:c])


def _like(name: str, header: list[str]) -> str:
    close = difflib.get_close_matches(name, header, n=1, cutoff=0.75)
    return f" (the header has '{close[0]}')" if close else ""


def _absent(p: Path, spec: ir.Spec, b: Binding, inp: ir.Input, header: list[str], note: Callable[[str], None]) -> None:
    """Warn when a misspelt or missing column leaves an input absent in a native trace.

    A binding leaves out inputs on purpose (the insoles bind no hip velocity); a native trace
    that has some of an array's columns, or a column named like an input, was meant to bind it.
    """
    if b.name != "native":
        return
    cols = native_columns(inp)
    have = [c for c in cols if c in header]
    if have:
        missing = [c for c in cols if c not in header]
        note(warning(p, 1, 1, f"input '{inp.name}' is absent (never fresh): the header has "
             f"{len(have)} of its {len(cols)} columns, not {', '.join(missing)}"))
        return
    taken = {c for i in spec.inputs for c in native_columns(i)} | {b.time} | set(b.reference)
    candidates = [h for h in header if h not in taken and not h.endswith("_age_ms")]
    close = difflib.get_close_matches(cols[0], candidates, n=1, cutoff=0.75)
    if close:
        note(warning(p, 1, _col(header, header.index(close[0])), f"input '{inp.name}' is absent (never fresh): "
             f"no column '{cols[0]}'; the header has '{close[0]}'"))


def _row_times(path: Path, b: Binding, block: Block, col: int, max_gap_s: float,
               note: Callable[[str], None]) -> np.ndarray:
    """The time of each row: from the column, or by index at the binding's declared rate."""
    t = block.values[:, 0]
    if block.present is not None:
        row = int(np.argmin(block.present)) + 2
        raise located(path, row, col, f"column '{b.time}' is empty here: every row needs a time")
    if not np.all(np.isfinite(t)):
        row = int(np.argmin(np.isfinite(t)))
        raise located(path, row + 2, col, f"column '{b.time}': time must be a finite number, not {t[row]:g}")
    if b.rate_hz is not None:
        by_index: np.ndarray = t[0] + np.arange(len(t)) / b.rate_hz
        off = np.abs(t - by_index) * b.rate_hz
        if np.any(off > 1.0 + 1e-6):
            i = int(np.argmax(off > 1.0 + 1e-6))
            raise located(path, i + 2, col, f"column '{b.time}' reads {t[i]:g} s, but data row {i + 1} of a "
                             f"{b.rate_hz:g} Hz recording is at {by_index[i]:g} s: more than one sample apart "
                             f"(binding {b.name} declares rate_hz: {b.rate_hz:g})")
        return by_index
    step = np.diff(t)
    if np.any(step < 0):
        i = int(np.argmax(step < 0))
        raise located(path, i + 3, col, f"time goes back from {t[i]:g} s to {t[i + 1]:g} s")
    if np.any(step > max_gap_s):
        i = int(np.argmax(step > max_gap_s))
        raise located(path, i + 3, col, f"{step[i]:g} s since the row before (from {t[i]:g} s to {t[i + 1]:g} s), "
                         f"more than the {max_gap_s:g} s a trace may skip: pass a larger max_gap_s "
                         "(--max-gap SECONDS) to simulate the gap")
    repeats = int(np.count_nonzero(step == 0))
    if repeats:
        i = int(np.argmax(step == 0))
        rows = "1 row repeats" if repeats == 1 else f"{repeats} rows repeat"
        note(warning(path, i + 3, col, f"{rows} the time stamp of the row before "
             f"(the later row wins); declare the recording's rate in a binding "
             f"(time: {{column: {b.time}, rate_hz: RATE}}) to time rows by index"))
    return t


def _hold(sample_t: np.ndarray, tick_t: np.ndarray) -> np.ndarray:
    """Index of the latest sample at or before each tick (-1 if none)."""
    return np.searchsorted(sample_t, tick_t + 1e-9, side="right") - 1


def _hold_block(block: Block, t: np.ndarray, tick_t: np.ndarray,
                aligned: bool) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None] | None:
    """Sample-and-hold of a block at the ticks: (values, source row per tick, tick has a sample).

    None when no row has a value. A block that is already one full row per tick is returned
    as it is (no copy; source rows and `have` None mean row k is tick k).
    """
    if block.present is None and aligned:
        return block.values, None, None
    rows = np.arange(len(t)) if block.present is None else np.flatnonzero(block.present)
    if len(rows) == 0:
        return None
    idx = _hold(t[rows], tick_t)
    have = idx >= 0
    src_rows = rows[np.where(have, idx, 0)]
    v = block.values[src_rows]
    v[~have] = np.nan
    return v, src_rows, have


def _ages(path: Path, header: list[str], age_col: str, tick_t: np.ndarray, t: np.ndarray,
          src_rows: np.ndarray | None, have: np.ndarray | None, extra: Block | None) -> np.ndarray:
    """Age in ms at each tick: time since the held row, plus that row's `<input>_age_ms`.

    The sum is rounded to the nearest ms (halves to even); an empty age cell adds nothing; `nan`
    or `inf` is an unknown age (never fresh); a negative age is an error.
    """
    n_ticks = len(tick_t)
    if src_rows is None and extra is None:
        return np.zeros(n_ticks, dtype=np.uint32)
    ms = np.zeros(n_ticks) if src_rows is None else (tick_t - t[src_rows]) * 1000.0
    if extra is not None:
        a = extra.values[:, 0]
        if extra.present is not None:
            a = np.where(extra.present, a, 0.0)
        neg = a < 0
        if np.any(neg):
            r = int(np.argmax(neg))
            raise located(path, r + 2, _col(header, header.index(age_col)), f"column '{age_col}': "
                             f"an age cannot be negative ({a[r]:g} ms)")
        ms = ms + (a if src_rows is None else a[src_rows])
    with np.errstate(invalid="ignore"):
        age = np.rint(np.nan_to_num(ms, nan=np.inf))
    age = np.minimum(age, NEVER_MS)
    if have is not None:
        age[~have] = NEVER_MS
    return age.astype(np.uint32)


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
