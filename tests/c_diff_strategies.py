"""Hypothesis strategies for the C-versus-Python differential tests.

* `spec_texts(name)`: small valid spec files (1-3 machines of 2-6 states, random guards over
  random inputs including arrays and sums, prev / lowpass / crosses / peak / rising signals,
  state outputs, ramps with literal or parameter shapes and durations, min_ms, after_ms,
  priorities, `*` sources, invariants).
* `params_for(spec)`: parameter values within range (enums by member name or by index).
* `traces_for(spec)`: input traces built from segments: steady walking-like waves, holds at
  boundary and non-finite values, noise, ramps, with fresh, borderline and stale ages.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from hypothesis import strategies as st

from gaitspec import ir
from gaitspec.sim.traces.trace import NEVER_MS, Trace

# ---------------------------------------------------------------- random specs

_NUMS = ["0", "1", "2", "0.5", "0.1", "3", "10", "100", "0.001", "250", "1e3", "0.3333"]
_SHAPES = list(ir.SHAPES)


@dataclass
class _Ctx:
    """What an expression may refer to where it is drawn."""

    real_inputs: list[str] = field(default_factory=list)
    arrays: list[tuple[str, int]] = field(default_factory=list)
    bool_inputs: list[str] = field(default_factory=list)
    all_inputs: list[str] = field(default_factory=list)
    real_params: list[str] = field(default_factory=list)
    bool_params: list[str] = field(default_factory=list)
    enums: list[tuple[str, list[str]]] = field(default_factory=list)
    ms_params: list[str] = field(default_factory=list)
    real_signals: list[str] = field(default_factory=list)
    bool_signals: list[str] = field(default_factory=list)
    machine_states: list[tuple[str, list[str]]] = field(default_factory=list)  # readable machines
    machine_outs: list[tuple[str, str]] = field(default_factory=list)  # (machine, key) readable
    outputs: list[str] = field(default_factory=list)
    ramped: list[str] = field(default_factory=list)
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)  # real inputs and arrays
    stateful: bool = False


def _p(text: str) -> str:
    return f"({text})"


def _real(draw: st.DrawFn, c: _Ctx, depth: int) -> str:
    atoms: list[str] = ["num"]
    if c.real_inputs:
        atoms.append("input")
    if c.arrays:
        atoms += ["elem", "sum"]
    if c.real_params:
        atoms.append("param")
    if c.real_signals:
        atoms += ["signal", "signal"]
    if c.machine_outs:
        atoms += ["mout", "mout"]
    if c.outputs:
        atoms.append("output")
    ops = ["+", "-", "*", "/", "min", "max", "abs", "clamp", "if", "neg"]
    if c.stateful:
        ops += ["prev", "lowpass", "lowpass"]
    kind = draw(st.sampled_from(atoms + (ops if depth > 0 else [])))
    if kind == "num":
        return draw(st.sampled_from(_NUMS))
    if kind == "input":
        return draw(st.sampled_from(c.real_inputs))
    if kind == "elem":
        name, size = draw(st.sampled_from(c.arrays))
        return f"{name}[{draw(st.integers(0, size - 1))}]"
    if kind == "sum":
        name, size = draw(st.sampled_from(c.arrays))
        lo = draw(st.integers(0, size - 1))
        hi = draw(st.integers(lo + 1, size))
        return f"sum({name}[{lo}:{hi}])" if draw(st.booleans()) else f"sum({name})"
    if kind == "param":
        return draw(st.sampled_from(c.real_params))
    if kind == "signal":
        return draw(st.sampled_from(c.real_signals))
    if kind == "mout":
        m, k = draw(st.sampled_from(c.machine_outs))
        return f"{m}.{k}"
    if kind == "output":
        return draw(st.sampled_from(c.outputs))
    sub = depth - 1
    if kind in ("+", "-", "*"):
        return _p(f"{_real(draw, c, sub)} {kind} {_real(draw, c, sub)}")
    if kind == "/":
        den = _real(draw, c, sub)
        if den in ("0",):
            den = "2"
        return _p(f"{_real(draw, c, sub)} / {den}")
    if kind in ("min", "max"):
        n = draw(st.integers(2, 3))
        return f"{kind}({', '.join(_real(draw, c, sub) for _ in range(n))})"
    if kind == "abs":
        return f"abs({_real(draw, c, sub)})"
    if kind == "clamp":
        return f"clamp({_real(draw, c, sub)}, {_real(draw, c, 0)}, {_real(draw, c, 0)})"
    if kind == "if":
        return _p(f"if {_bool(draw, c, sub)} then {_real(draw, c, sub)} else {_real(draw, c, sub)}")
    if kind == "neg":
        return _p(f"-{_real(draw, c, sub)}")
    if kind == "prev":
        return f"prev({_real(draw, c, sub)})"
    tau = draw(st.sampled_from([*c.ms_params, "0", "5", "20", "100"]))
    return f"lowpass({_real(draw, c, sub)}, {tau})"


def _bool(draw: st.DrawFn, c: _Ctx, depth: int) -> str:
    atoms = ["const", "cmp", "cmp"]
    if c.ranges:
        atoms += ["thresh"] * 4  # an input against a level inside its range: true some of the time
    if c.bool_inputs:
        atoms.append("binput")
    if c.bool_params:
        atoms.append("bparam")
    if c.enums:
        atoms += ["enum", "enum"]
    if c.all_inputs:
        atoms.append("valid")
    if c.bool_signals:
        atoms += ["bsignal", "bsignal"]
    if c.machine_states:
        atoms += ["state", "state", "state"]
    if c.ramped:
        atoms.append("settled")
    ops = ["and", "or", "not", "beq", "implies"]
    if c.stateful:
        ops += ["crosses_up", "crosses_down", "peak", "rising", "falling", "bprev"]
    kind = draw(st.sampled_from(atoms + (ops if depth > 0 else [])))
    sub = max(depth - 1, 0)
    if kind == "const":
        return draw(st.sampled_from(["true", "false"]))
    if kind == "cmp":
        op = draw(st.sampled_from(["<", "<=", ">", ">=", "==", "!="]))
        return _p(f"{_real(draw, c, sub)} {op} {_real(draw, c, sub)}")
    if kind == "thresh":
        name = draw(st.sampled_from(sorted(c.ranges)))
        lo, hi = c.ranges[name]
        size = dict(c.arrays).get(name)
        x = name if size is None else f"{name}[{draw(st.integers(0, size - 1))}]"
        level = lo + (hi - lo) * draw(st.sampled_from([0.1, 0.3, 0.5, 0.5, 0.7, 0.9]))
        op = draw(st.sampled_from(["<", "<=", ">", ">="]))
        return _p(f"{x} {op} {level:g}" if level >= 0 else f"{x} {op} -{-level:g}")
    if kind == "binput":
        return draw(st.sampled_from(c.bool_inputs))
    if kind == "bparam":
        return draw(st.sampled_from(c.bool_params))
    if kind == "enum":
        name, members = draw(st.sampled_from(c.enums))
        op = draw(st.sampled_from(["==", "!="]))
        return _p(f"{name} {op} {draw(st.sampled_from(members))}")
    if kind == "valid":
        if draw(st.integers(0, 4)) == 0:
            return "inputs_valid"
        names = draw(st.lists(st.sampled_from(c.all_inputs), min_size=1, max_size=2, unique=True))
        return f"valid({', '.join(names)})"
    if kind == "bsignal":
        return draw(st.sampled_from(c.bool_signals))
    if kind == "state":
        m, states = draw(st.sampled_from(c.machine_states))
        return f"{m}.{draw(st.sampled_from(states))}"
    if kind == "settled":
        return f"settled({draw(st.sampled_from(c.ramped))})"
    if kind in ("and", "or", "implies"):
        op = "->" if kind == "implies" else kind
        return _p(f"{_bool(draw, c, sub)} {op} {_bool(draw, c, sub)}")
    if kind == "not":
        return _p(f"not {_bool(draw, c, sub)}")
    if kind == "beq":
        return _p(f"{_bool(draw, c, sub)} {draw(st.sampled_from(['==', '!=']))} {_bool(draw, c, sub)}")
    if kind in ("crosses_up", "crosses_down", "peak"):
        return f"{kind}({_real(draw, c, sub)}, {_real(draw, c, 0)})"
    if kind in ("rising", "falling"):
        return f"{kind}({_bool(draw, c, sub)})"
    return f"prev({_bool(draw, c, sub)})"


def _q(text: str) -> str:
    return '"' + text + '"'


@st.composite
def spec_texts(draw: st.DrawFn, name: str, real: str | None = None) -> str:
    """The text of a small valid spec named `name`."""
    c = _Ctx()
    lines = ["gaitspec: 1", f"name: {name}"]
    lines.append(f"rate_hz: {draw(st.sampled_from([100, 100, 50, 200, 1000, 97.5]))}")
    lines.append(f"real: {real or draw(st.sampled_from(['float32', 'float64']))}")
    lines.append("inputs:")
    for k in range(draw(st.sampled_from([1, 2, 3, 4]))):
        kind = draw(st.sampled_from(["real", "real", "array", "bool"]))
        fresh = draw(st.sampled_from([0, 10, 20, 25.5, 100, 1000]))
        nm = f"in{k}"
        c.all_inputs.append(nm)
        if kind == "bool":
            lines.append(f"  {nm}: {{type: bool, fresh_ms: {fresh}}}")
            c.bool_inputs.append(nm)
            continue
        lo = draw(st.sampled_from([-1000, -10, -1, 0, 0, 0.5]))
        hi = draw(st.sampled_from([1, 2.5, 10, 100, 3000]))
        if kind == "array":
            size = draw(st.integers(2, 4))
            lines.append(f"  {nm}: {{shape: [{size}], range: [{lo}, {hi}], fresh_ms: {fresh}}}")
            c.arrays.append((nm, size))
        else:
            lines.append(f"  {nm}: {{range: [{lo}, {hi}], fresh_ms: {fresh}}}")
            c.real_inputs.append(nm)
        c.ranges[nm] = (float(lo), float(hi))
    _params(draw, c, lines)
    _signals(draw, c, lines)
    _machines(draw, c, lines)
    _outputs(draw, c, lines)
    n_inv = draw(st.integers(0, 2))
    if n_inv:
        lines.append("invariants:")
        c.stateful = False
        for k in range(n_inv):
            lines.append(f"  - {{name: inv{k}, expr: {_q(_bool(draw, c, 2))}}}")
    return "\n".join(lines) + "\n"


def _params(draw: st.DrawFn, c: _Ctx, lines: list[str]) -> None:
    out: list[str] = []
    for k in range(draw(st.integers(0, 3))):
        lo = draw(st.sampled_from([-5, 0, 0, 1]))
        hi = draw(st.sampled_from([1, 10, 100]))
        default = draw(st.sampled_from([lo, hi, (lo + hi) / 2, lo + (hi - lo) * 0.1]))
        out.append(f"  p{k}: {{range: [{lo}, {hi}], default: {default}}}")
        c.real_params.append(f"p{k}")
    for k in range(draw(st.integers(0, 2))):
        out.append(f"  d{k}: {{unit: ms, range: [0, 300], default: {draw(st.sampled_from([0, 10, 33.3, 100]))}}}")
        c.ms_params.append(f"d{k}")
    if draw(st.booleans()):
        members = [f"m{k}" for k in range(draw(st.integers(2, 3)))]
        out.append(f"  e0: {{enum: [{', '.join(members)}], default: {draw(st.sampled_from(members))}}}")
        c.enums.append(("e0", members))
    if draw(st.booleans()):
        out.append(f"  b0: {{type: bool, default: {draw(st.sampled_from(['true', 'false']))}}}")
        c.bool_params.append("b0")
    if draw(st.booleans()):
        members = draw(st.lists(st.sampled_from(_SHAPES), min_size=2, max_size=5, unique=True))
        out.append(f"  shp: {{enum: [{', '.join(members)}], default: {draw(st.sampled_from(members))}}}")
    if out:
        lines.append("params:")
        lines += out


def _signals(draw: st.DrawFn, c: _Ctx, lines: list[str]) -> None:
    n = draw(st.sampled_from([0, 1, 2, 3, 4, 5]))
    if not n:
        return
    lines.append("signals:")
    for k in range(n):
        c.stateful = True
        if draw(st.booleans()):
            lines.append(f"  r{k}: {_q(_real(draw, c, 2))}")
            c.real_signals.append(f"r{k}")
        else:
            lines.append(f"  q{k}: {_q(_bool(draw, c, 2))}")
            c.bool_signals.append(f"q{k}")
    c.stateful = False


def _duration(draw: st.DrawFn, c: _Ctx) -> str:
    return str(draw(st.sampled_from([*c.ms_params, 0, 10, 30, 55.5, 200])))


def _machines(draw: st.DrawFn, c: _Ctx, lines: list[str]) -> None:
    lines.append("machines:")
    for j in range(draw(st.sampled_from([1, 2, 2, 3, 3]))):
        mname = f"mach{j}"
        states = [f"s{k}" for k in range(draw(st.sampled_from([2, 3, 4, 5, 6])))]
        if draw(st.integers(0, 3)) == 0:
            states[-1] = "fault"
        lines.append(f"  {mname}:")
        lines.append(f"    initial: {draw(st.sampled_from(states))}")
        keys = [f"k{k}" for k in range(draw(st.integers(0, 2)))]
        own = _Ctx(**{**c.__dict__, "machine_states": [*c.machine_states, (mname, states)]})
        if keys:
            lines.append("    out: {" + ", ".join(f"{k}: {_q(_real(draw, own, 1))}" for k in keys) + "}")
        lines.append("    states:")
        for s in states:
            parts = []
            if draw(st.integers(0, 3)) == 0:
                parts.append(f"min_ms: {_duration(draw, c)}")
            if draw(st.booleans()) and keys:
                parts.append("out: {" + ", ".join(f"{k}: {_q(_real(draw, own, 2))}" for k in keys if draw(st.booleans())) + "}")
            lines.append(f"      {s}: {{{', '.join(parts)}}}")
        lines.append("    transitions:")
        for _ in range(draw(st.sampled_from(range(1, 9)))):
            lines.append("      - " + _transition(draw, own, states))
        c.machine_states.append((mname, states))
        c.machine_outs += [(mname, k) for k in keys]


def _transition(draw: st.DrawFn, c: _Ctx, states: list[str]) -> str:
    dst = draw(st.sampled_from(states))
    form = draw(st.sampled_from(["one", "one", "list", "star"]))
    parts: list[str] = []
    others = [s for s in states if s != dst]
    if form == "one":
        parts.append(f"from: {draw(st.sampled_from(states))}")
    elif form == "list":
        srcs = draw(st.lists(st.sampled_from(states), min_size=1, max_size=3, unique=True))
        parts.append(f"from: [{', '.join(srcs)}]")
    else:
        parts.append('from: "*"')
        if draw(st.booleans()) and others:
            parts.append(f"except: [{draw(st.sampled_from(others))}]")
    parts.append(f"to: {dst}")
    if draw(st.booleans()):
        parts.append(f"priority: {draw(st.integers(0, 3))}")
    if draw(st.integers(0, 4)) == 0:
        parts.append(f"after_ms: {_duration(draw, c)}")
    if draw(st.integers(0, 5)) == 0:
        parts.append("urgent: true")
    parts.append(f"when: {_q(_bool(draw, c, 2))}")
    return "{" + ", ".join(parts) + "}"


def _outputs(draw: st.DrawFn, c: _Ctx, lines: list[str]) -> None:
    lines.append("outputs:")
    shape_param = any(line.startswith("  shp:") for line in lines)
    for k in range(draw(st.integers(1, 3))):
        name = f"y{k}"
        lo = draw(st.sampled_from([-100, -1, 0, 0]))
        hi = draw(st.sampled_from([1, 5, 40, 1000]))
        parts = [f"expr: {_q(_real(draw, c, 2))}", f"range: [{lo}, {hi}]"]
        if draw(st.integers(0, 3)) == 0:
            parts.append(f"safe: {hi}")
        ramped = draw(st.sampled_from([True, True, False]))
        if ramped:
            shape = draw(st.sampled_from(_SHAPES + (["shp", "shp", "shp"] if shape_param else [])))
            parts.append(f"ramp: {{shape: {shape}, on_ms: {_duration(draw, c)}, off_ms: {_duration(draw, c)}}}")
        lines.append(f"  {name}: {{{', '.join(parts)}}}")
        c.outputs.append(name)
        if ramped:
            c.ramped.append(name)


# ---------------------------------------------------------------- parameters


@st.composite
def params_for(draw: st.DrawFn, spec: ir.Spec) -> dict[str, Any]:
    """Values within range for a random subset of the parameters."""
    out: dict[str, Any] = {}
    for p in spec.params:
        if draw(st.integers(0, 3)) == 0:
            continue  # keep the default
        if p.kind is ir.Ty.ENUM:
            idx = draw(st.integers(0, len(p.members) - 1))
            out[p.name] = p.members[idx] if draw(st.booleans()) else idx
        elif p.kind is ir.Ty.BOOL:
            out[p.name] = draw(st.booleans())
        else:
            out[p.name] = draw(st.one_of(
                st.sampled_from([p.lo, p.hi, p.default, (p.lo + p.hi) / 2]),
                st.floats(p.lo, p.hi, allow_nan=False),
            ))
    return out


# ---------------------------------------------------------------- traces


def _special(inp: ir.Input) -> list[float]:
    """Values at and just past the range, signed zeros, tiny and huge values, NaN, infinities."""
    lo, hi = float(inp.lo or 0.0), float(inp.hi or 1.0)
    span = hi - lo
    inside = [lo, hi, (lo + hi) / 2, lo + 0.05 * span, hi - 0.05 * span, lo + 0.01 * span]
    inside += [z for z in (0.0, -0.0, 1e-40) if lo <= z <= hi]
    wild = [np.nextafter(hi, np.inf), np.nextafter(lo, -np.inf), lo - 1.0, hi + 1.0, np.nan, np.inf, -np.inf, 3.5e38, -3.5e38]
    return inside * 3 + wild


_AGES = ["fresh"] * 8 + ["edge", "stale", "never", "growing"]


@st.composite
def _segment(draw: st.DrawFn, spec: ir.Spec, max_len: int) -> dict[str, Any]:
    """One stretch of a trace; each input has its own behaviour in it."""
    per_input = []
    for i in spec.inputs:
        per_input.append({
            "kind": draw(st.sampled_from(["walk", "walk", "pulse", "pulse", "hold", "noise", "ramp"])),
            "hold": draw(st.sampled_from(_special(i))) if i.kind is ir.Ty.REAL else float(draw(st.sampled_from([1, 1, 0]))),
            "age": draw(st.sampled_from(_AGES)),
        })
    return {
        "len": draw(st.integers(1, max_len)),
        "seed": draw(st.integers(0, 2**16)),
        "period": draw(st.integers(4, 150)),
        "amp": draw(st.sampled_from([0.02, 0.05, 0.3, 0.6, 1.0, 1.2])),
        "inputs": per_input,
    }


def _wave(kind: str, i: ir.Input, seg: dict[str, Any], phase: np.ndarray, rng: np.random.Generator,
          hold: float) -> np.ndarray:
    lo, hi = float(i.lo or 0.0), float(i.hi or 1.0)
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    amp = float(seg["amp"])
    n = phase.shape[0]
    if i.kind is ir.Ty.BOOL:
        if kind in ("walk", "pulse"):
            out = (np.sin(phase) > 0).astype(float)
        elif kind == "hold":
            out = np.full(n, hold)
        else:
            out = rng.integers(0, 2, n).astype(float)
    elif kind == "walk":  # a sine about mid-range: zero crossings and peaks (hip velocity)
        out = mid + amp * half * np.sin(phase)
    elif kind == "pulse":  # loaded half the cycle, unloaded the other half (foot sensors)
        out = lo + amp * (hi - lo) * np.maximum(np.sin(phase), 0.0)
    elif kind == "hold":
        out = np.full(n, hold)
    elif kind == "noise":
        out = rng.uniform(lo - 0.1 * half, hi + 0.1 * half, n)
    else:
        out = np.linspace(lo, hi, n)
    return np.asarray(out, dtype=np.float64)


def _fill(spec: ir.Spec, seg: dict[str, Any], t0: int, n: int, values: dict[str, np.ndarray],
          ages: dict[str, np.ndarray]) -> None:
    rng = np.random.default_rng(seg["seed"])
    t = np.arange(t0, t0 + n, dtype=np.float64)
    for j, i in enumerate(spec.inputs):
        how = seg["inputs"][j]
        cols = [_wave(how["kind"], i, seg, 2 * np.pi * (t / seg["period"] + e / (2 * i.width) + j * 0.37), rng, how["hold"])
                for e in range(i.width)]
        arr = np.stack(cols, axis=1)
        values[i.name][t0:t0 + n] = arr[:, 0] if i.size is None else arr
        limit = int(i.fresh_ms)
        age = {"fresh": np.zeros(n), "edge": np.full(n, limit), "stale": np.full(n, limit + 1),
               "never": np.full(n, NEVER_MS), "growing": np.arange(n) * (1000.0 / spec.rate_hz)}[how["age"]]
        ages[i.name][t0:t0 + n] = np.minimum(age, NEVER_MS).astype(np.uint32)


@st.composite
def traces_for(draw: st.DrawFn, spec: ir.Spec, max_ticks: int = 300, long_walk: int = 0) -> Trace:
    """A trace of segments; with `long_walk`, sometimes one steady walking stretch that long."""
    if long_walk and draw(st.integers(0, 9)) == 0:
        seg = draw(_segment(spec, 1))
        seg["len"] = long_walk
        for how in seg["inputs"]:
            how.update(kind=draw(st.sampled_from(["walk", "pulse"])), age="fresh")
        segs = [seg]
    else:
        segs = draw(st.lists(_segment(spec, max(1, max_ticks // 3)), min_size=1, max_size=5))
    ticks = min(sum(s["len"] for s in segs), max(max_ticks, long_walk))
    values: dict[str, np.ndarray] = {}
    ages: dict[str, np.ndarray] = {}
    for i in spec.inputs:
        values[i.name] = np.zeros((ticks,) if i.size is None else (ticks, i.size))
        ages[i.name] = np.zeros(ticks, dtype=np.uint32)
    t0 = 0
    for seg in segs:
        n = min(seg["len"], ticks - t0)
        if n <= 0:
            break
        _fill(spec, seg, t0, n, values, ages)
        t0 += n
    return Trace(spec.rate_hz, np.arange(ticks) / spec.rate_hz, values, ages)


def trace_csv(spec: ir.Spec, trace: Trace, stop: int | None = None) -> str:
    """The trace (up to `stop`) as CSV: time_s, <input> or <input>_<k>, <input>_age_ms."""
    n = trace.ticks if stop is None else min(stop, trace.ticks)
    header = ["time_s"]
    for i in spec.inputs:
        header += [i.name] if i.size is None else [f"{i.name}_{k}" for k in range(i.size)]
        header.append(f"{i.name}_age_ms")
    rows = [",".join(header)]
    for t in range(n):
        row = [repr(float(trace.time_s[t]))]
        for i in spec.inputs:
            v = trace.values[i.name][t]
            row += [repr(float(x)) for x in np.atleast_1d(v)]
            row.append(str(int(trace.ages_ms[i.name][t])))
        rows.append(",".join(row))
    return "\n".join(rows)
