"""Counterexamples as replayable traces: z3 model -> per-tick input rows + parameter values.

The CSV is the simulator's native schema: `time_s`, one column per scalar input, `<input>_<k>`
for array elements, bools as 0/1, and `<input>_age_ms` for every input, one row per tick at the
spec's rate. Inputs that the property's cone of influence never read get a harmless nominal
value (0 clamped into range, fresh). Parameters come back as `--set NAME=VALUE` pairs whose
values read back to exactly the float the solver chose.
"""

from __future__ import annotations

import csv
import json
import math
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import ir
from ..ir import Ty
from ..semantics import lowpass_alpha, ms_to_ticks, round_real
from .encode import System

ParamValue = float | str | bool


@dataclass
class Witness:
    """A concrete run: input columns per tick and every parameter's value."""

    spec: ir.Spec
    columns: dict[str, list[float]]
    params: dict[str, ParamValue]
    notes: list[str] = field(default_factory=list)  # e.g. a derived parameter that could not be matched

    @property
    def ticks(self) -> int:
        return len(self.columns["time_s"])

    def set_args(self) -> list[str]:
        return [f"{k}={_fmt_param(v)}" for k, v in self.params.items()]

    def write(self, path: Path) -> tuple[Path, Path]:
        """Write `path` (CSV) and `path` with suffix .params.json; return both paths."""
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            names = list(self.columns)
            w.writerow(names)
            for k in range(self.ticks):
                w.writerow([_fmt_cell(self.columns[n][k]) for n in names])
        side = path.with_suffix(".params.json")
        side.write_text(json.dumps({"set": self.set_args(), "params": self.params}, indent=2) + "\n")
        return path, side

    def trace_columns(self) -> dict[str, np.ndarray]:
        """The input columns as arrays by input name (array inputs as ticks x elements), ages included."""
        out: dict[str, np.ndarray] = {}
        for i in self.spec.inputs:
            if i.size is None:
                out[i.name] = np.asarray(self.columns[i.name], dtype=np.float64)
            else:
                out[i.name] = np.stack([np.asarray(self.columns[f"{i.name}_{k}"], dtype=np.float64) for k in range(i.size)], axis=1)
            out[f"{i.name}_age_ms"] = np.asarray(self.columns[f"{i.name}_age_ms"], dtype=np.float64)
        return out


def _fmt_cell(v: float) -> str:
    if isinstance(v, (int, np.integer)) or (math.isfinite(v) and float(v).is_integer() and abs(v) < 2**53 and not math.copysign(1, v) < 0):
        return str(int(v))
    return repr(float(v))


def _fmt_param(v: ParamValue) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return v
    return repr(float(v))


def csv_columns(spec: ir.Spec) -> list[str]:
    cols = ["time_s"]
    for i in spec.inputs:
        cols += [i.name] if i.size is None else [f"{i.name}_{k}" for k in range(i.size)]
    cols += [f"{i.name}_age_ms" for i in spec.inputs]
    return cols


def stale_age(i: ir.Input) -> int:
    return math.floor(i.fresh_ms) + 1


def nominal(i: ir.Input) -> float:
    if i.kind is Ty.BOOL:
        return 0.0
    lo, hi = i.lo or 0.0, i.hi or 0.0
    return min(max(0.0, lo), hi)


def extract(sys: System, model: Any, ticks: int) -> Witness:
    """The inputs of frames 0..ticks-1 and the parameters of a z3 model of an unrolling."""
    spec, a = sys.spec, sys.a
    cols: dict[str, list[float]] = {c: [] for c in csv_columns(spec)}
    for k in range(ticks):
        fr = sys.frame(k)
        cols["time_s"].append(k / spec.rate_hz)
        for i in spec.inputs:
            elems: list[int | None] = [None] if i.size is None else list(range(i.size))
            for e in elems:
                name = i.name if e is None else f"{i.name}_{e}"
                var = fr.inputs.get(("v", i.name, e))
                if var is None:
                    cols[name].append(nominal(i))
                elif i.kind is Ty.BOOL:
                    cols[name].append(1.0 if _bool(model, var) else 0.0)
                else:
                    cols[name].append(a.value(model, var))
            fv = fr.inputs.get(("fresh", i.name, None))
            fresh = True if fv is None else _bool(model, fv)
            cols[f"{i.name}_age_ms"].append(0 if fresh else stale_age(i))
    notes: list[str] = []
    params = params_from_model(sys, model, notes)
    return Witness(spec, cols, params, notes)


def _bool(model: Any, t: Any) -> bool:
    import z3

    return bool(z3.is_true(model.eval(t, model_completion=True)))


def params_from_model(sys: System, model: Any, notes: list[str]) -> dict[str, ParamValue]:
    spec = sys.spec
    P = sys.params
    out: dict[str, ParamValue] = {}
    for p in spec.params:
        if p.kind is Ty.ENUM:
            t = P.vals.get(p.name)
            idx = int(p.default) if t is None else model.eval(t, model_completion=True).as_long()
            if p.name in P.fixed:
                idx = int(P.fixed[p.name])
            out[p.name] = p.members[idx]
            continue
        if p.kind is Ty.BOOL:
            t = P.vals.get(p.name)
            out[p.name] = bool(p.default) if t is None else _bool(model, t)
            if p.name in P.fixed:
                out[p.name] = bool(P.fixed[p.name])
            continue
        if p.name in P.fixed:
            out[p.name] = P.fixed[p.name]
            continue
        if p.name in P.vals:
            out[p.name] = _in_range(p, sys.a.value(model, P.vals[p.name]), spec.real)
            if p.name in P.ticks_vars or p.name in P.alpha_vars:
                notes.append(f"{p.name} is used both as a value and as a duration: its tick count was not tied to its value")
        elif p.name in P.ticks_vars:
            n = model.eval(P.ticks_vars[p.name], model_completion=True).as_long()
            v = _find_f32(p, spec.real, lambda f, n=n: ms_to_ticks(f, spec.rate_hz) >= n)
            if v is None or ms_to_ticks(round_real(v, spec.real), spec.rate_hz) != n:
                notes.append(f"no value of {p.name} gives exactly {n} ticks")
                v = v if v is not None else p.default
            out[p.name] = v
        elif p.name in P.alpha_vars:
            target = sys.a.value(model, P.alpha_vars[p.name])
            v = _find_f32(p, spec.real, lambda f, target=target: round_real(lowpass_alpha(f, spec.rate_hz), spec.real) <= target)
            if v is None or round_real(lowpass_alpha(round_real(v, spec.real), spec.rate_hz), spec.real) != target:
                notes.append(f"no value of {p.name} gives exactly the low-pass coefficient {target!r}")
                v = v if v is not None else p.default
            out[p.name] = v
        else:
            out[p.name] = p.default
    return out


def _in_range(p: ir.Param, f: float, real: str) -> float:
    """A double within the declared range that the real type rounds to `f`."""
    if p.lo <= f <= p.hi:
        return f
    for cand in (p.lo, p.hi):
        if round_real(cand, real) == f:
            return cand
    return min(max(f, p.lo), p.hi)


def _find_f32(p: ir.Param, real: str, pred: Any) -> float | None:
    """The smallest value of the real type in the parameter's range for which the monotone
    predicate `pred` holds (durations and time constants are >= 0, so bit order is value order)."""
    lo, hi = round_real(p.lo, real), round_real(p.hi, real)
    if real != "float32":
        # float64: bisect on values; exact ties are not needed for a replayable witness.
        a, b = lo, hi
        if not pred(b):
            return None
        for _ in range(200):
            mid = (a + b) / 2
            if pred(mid):
                b = mid
            else:
                a = mid
        return _in_range(p, b, real)

    def bits(f: float) -> int:
        return int(struct.unpack("<I", struct.pack("<f", f))[0])

    def val(b: int) -> float:
        return float(struct.unpack("<f", struct.pack("<I", b))[0])

    a, b = bits(max(lo, 0.0)), bits(hi)
    if not pred(val(b)):
        return None
    if pred(val(a)):
        return _in_range(p, val(a), real)
    while b - a > 1:
        mid = (a + b) // 2
        if pred(val(mid)):
            b = mid
        else:
            a = mid
    return _in_range(p, val(b), real)

