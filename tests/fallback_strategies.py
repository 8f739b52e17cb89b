"""Hypothesis strategies for the sensor fallback of the default spec (framework `auto`).

* `walk(spec, k)`: one of a few synthetic walks with both insoles, both hip velocities and EMG
  (made once per rate): steady, slow and asymmetric with a load, fast with a stop, noise-free.
* `apply_fault(spec, values, ages, fault)`: one fault of one input over ticks [start, stop):
  `stale` (the age past fresh_ms: a dropout whose value is held and whose age grows, a constant
  age just past the limit, or no sample at all), `nan` (one element or all), `range` (one element
  past either end of the range, or infinite), `stuck` (frames repeating the values of the tick
  before: the whole insole or one cluster), `zero` (every sensor reads 0).
* `fallback_cases(spec)`: a window of a walk with insole faults of every kind, hip faults and
  (optionally) EMG / enable faults applied, as a FallbackCase (the trace and its faults).
* `fallback_params(spec)`: parameters within range, framework `auto` mostly, the fallback's
  durations near the low ends of their ranges so that short traces reach the thresholds.
* `validity(spec, trace)`: valid(x) per input and tick, as the model computes it.
* `events(spec, case, params, run)`: which fallback situations a run went through.
* `fallback_oracle(spec, trace, params)`: the fallback's signals and source machines in auto,
  computed from the trace as the design states them, independently of the generated model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from hypothesis import strategies as st

from gaitspec import ir
from gaitspec.semantics import ms_to_ticks, round_real
from gaitspec.sim.synthetic import GaitParams, LoadChange, Stop, synthesize, to_trace
from gaitspec.sim.traces.trace import NEVER_MS, RunResult, Trace

from .c_diff_strategies import params_for

INSOLES = ("fsr_l", "fsr_r")
HIPS = ("hip_vel_l", "hip_vel_r")
INSOLE_KINDS = ("stale", "nan", "range", "stuck", "zero")
INVALID_KINDS = ("stale", "nan", "range")  # what valid() sees at once; stuck takes stuck_ms
CLUSTERS = {"all": slice(0, 8), "back": slice(0, 4), "front": slice(4, 8)}  # 8-sensor clusters

_WALKS = (
    GaitParams(duration_s=40.0),
    GaitParams(duration_s=40.0, speed_mps=0.8, asymmetry=0.1, load_kg=10.0,
               events=(LoadChange(at_s=20.0, load_kg=2.0),)),
    GaitParams(duration_s=40.0, speed_mps=1.5, events=(Stop(at_s=15.0, duration_s=4.0),)),
    GaitParams(duration_s=40.0, noise=0.0),  # swing clusters read exactly 0: still, not stuck
)
NOISY_WALKS = (0, 1, 2)  # the walks with sensor noise: a cluster is never still by chance


_WALK_CACHE: dict[tuple[str, float, int], Trace] = {}


def walk(spec: ir.Spec, k: int) -> Trace:
    """Synthetic walk number k (0 <= k < 4) for the spec, at its rate, every input fresh (made once)."""
    key = (spec.source_hash, spec.rate_hz, k)
    if key not in _WALK_CACHE:
        _WALK_CACHE[key] = to_trace(spec, synthesize(_WALKS[k], spec.rate_hz, seed=k))
    return _WALK_CACHE[key]


# ---------------------------------------------------------------- faults


@dataclass(frozen=True)
class Fault:
    """One input's fault over ticks [start, stop); `part` says which elements or which variant."""

    input: str
    kind: str  # stale, nan, range, stuck, zero
    start: int
    stop: int
    part: str = "all"  # stale: growing/over/never; nan, range: all or an element; stuck: all/back/front
    value: float = 0.0  # range: the value written

    def __repr__(self) -> str:
        extra = f" {self.value:g}" if self.kind == "range" else ""
        return f"{self.input} {self.kind}[{self.part}{extra}] {self.start}..{self.stop}"


def apply_fault(spec: ir.Spec, values: dict[str, np.ndarray], ages: dict[str, np.ndarray], f: Fault) -> None:
    """Write the fault into the trace's columns (in place)."""
    inp = next(i for i in spec.inputs if i.name == f.input)
    v, a = values[f.input], ages[f.input]
    k0, k1 = f.start, f.stop
    dt_ms = 1000.0 / spec.rate_hz
    cols: Any = slice(None) if f.part in ("all", "growing", "over", "never") else (
        CLUSTERS[f.part] if f.part in CLUSTERS else int(f.part))
    if f.kind == "stale":
        if f.part == "growing":  # a dropout: the receiver keeps the last sample, its age grows
            v[k0:k1] = v[k0 - 1]
            a[k0:k1] = np.minimum(a[k0 - 1] + np.rint((np.arange(k0, k1) - (k0 - 1)) * dt_ms), NEVER_MS).astype(np.uint32)
        elif f.part == "over":
            a[k0:k1] = np.uint32(int(inp.fresh_ms) + 1)
        else:
            v[k0:k1] = np.nan
            a[k0:k1] = NEVER_MS
    elif f.kind == "nan":
        if inp.size is None:
            v[k0:k1] = np.nan
        else:
            v[k0:k1, cols] = np.nan
    elif f.kind == "range":
        if inp.size is None:
            v[k0:k1] = f.value
        else:
            v[k0:k1, cols] = f.value
    elif f.kind == "stuck":  # frames repeating the values of the tick before
        v[k0:k1, cols] = v[k0 - 1, cols]
    elif f.kind == "zero":
        v[k0:k1] = 0.0
    else:
        raise ValueError(f"no fault kind {f.kind!r}")


def with_faults(spec: ir.Spec, trace: Trace, faults: list[Fault]) -> Trace:
    """A copy of the trace with the faults applied in order."""
    values = {k: np.array(x, dtype=np.float64) for k, x in trace.values.items()}
    ages = {k: np.array(x, dtype=np.uint32) for k, x in trace.ages_ms.items()}
    for f in faults:
        apply_fault(spec, values, ages, f)
    return Trace(trace.rate_hz, trace.time_s, values, ages, {}, f"{trace.source} with {faults!r}")


def _range_values(inp: ir.Input) -> list[float]:
    lo, hi = float(inp.lo or 0.0), float(inp.hi or 1.0)
    return [hi + 1.0, 2.0 * hi if hi > 0 else hi + 100.0, lo - 1.0, 1e9, np.inf, -np.inf]


@st.composite
def faults_of(draw: st.DrawFn, spec: ir.Spec, name: str, ticks: int, kinds: tuple[str, ...],
              start: int | None = None, stop: int | None = None) -> Fault:
    """One fault of input `name` within a trace of `ticks` ticks (starting at tick 1 or later)."""
    inp = next(i for i in spec.inputs if i.name == name)
    kind = draw(st.sampled_from(kinds))
    k0 = start if start is not None else draw(st.integers(1, max(1, ticks - 1)))
    # A stuck cluster is detected only after stuck_ms: those faults last longer.
    length = st.integers(30, 400) if kind in ("stuck", "zero") else st.one_of(st.integers(1, 40), st.integers(1, ticks))
    k1 = stop if stop is not None else min(ticks, k0 + draw(length))
    part, value = "all", 0.0
    if kind == "stale":
        part = draw(st.sampled_from(["growing", "growing", "over", "never"]))
    elif kind in ("nan", "range"):
        if inp.size is not None and draw(st.integers(0, 2)):
            part = str(draw(st.integers(0, inp.size - 1)))
        if kind == "range":
            value = draw(st.sampled_from(_range_values(inp)))
    elif kind == "stuck":
        part = draw(st.sampled_from(["all", "back", "front"]))
    return Fault(name, kind, k0, max(k1, k0 + 1), part, value)


class FallbackCase:
    """A trace of the default spec with its faults (not a dataclass: hypothesis prints a draw by
    its fields then, the whole trace; this repr is short)."""

    def __init__(self, trace: Trace, faults: tuple[Fault, ...], walk: int, offset: int) -> None:
        self.trace, self.faults, self.walk, self.offset = trace, faults, walk, offset

    def __repr__(self) -> str:
        return f"<walk {self.walk} from tick {self.offset}, {self.trace.ticks} ticks, faults {list(self.faults)}>"


@st.composite
def fallback_cases(draw: st.DrawFn, spec: ir.Spec, min_ticks: int = 60, max_ticks: int = 600,
                   insole_faults: tuple[int, int] = (0, 3), hip_faults: tuple[int, int] = (0, 2),
                   others: bool = True, walks: tuple[int, ...] = (0, 1, 2, 3),
                   insole_kinds: tuple[str, ...] = INSOLE_KINDS) -> FallbackCase:
    """A window of a walk with insole faults (of `insole_kinds`: every kind), hip faults and, with
    `others`, sometimes a fault of the EMG or the enable switch."""
    k = draw(st.sampled_from(walks))
    base = walk(spec, k)
    n = draw(st.integers(min_ticks, max_ticks))
    offset = draw(st.integers(0, base.ticks - n))
    trace = base.slice(offset, offset + n)
    faults: list[Fault] = []
    for _ in range(draw(st.integers(*insole_faults))):
        faults.append(draw(faults_of(spec, draw(st.sampled_from(INSOLES)), n, insole_kinds)))
    for _ in range(draw(st.integers(*hip_faults))):
        # Half of them begin inside an insole fault: neither source of that leg is usable then.
        inside = [f for f in faults if f.input in INSOLES]
        start = None
        if inside and draw(st.integers(0, 1)) == 1:
            f = draw(st.sampled_from(inside))
            start = draw(st.integers(f.start, f.stop - 1))
        faults.append(draw(faults_of(spec, draw(st.sampled_from(HIPS)), n, INVALID_KINDS, start=start)))
    if others and draw(st.integers(0, 9)) == 0:
        faults.append(draw(faults_of(spec, draw(st.sampled_from(["emg", "enable"])), n, ("stale", "nan"))))
    return FallbackCase(with_faults(spec, trace, faults), tuple(faults), k, offset)


# ---------------------------------------------------------------- parameters


def _param(spec: ir.Spec, name: str) -> ir.Param:
    return next(p for p in spec.params if p.name == name)


def _near_low(draw: st.DrawFn, p: ir.Param, spread: float) -> float:
    """A duration near the low end of the parameter's range: the end itself, or a little above."""
    lo = float(p.lo)
    hi = min(float(p.hi), lo + spread)
    return float(draw(st.one_of(st.sampled_from([lo, lo, min(lo + 20.0, hi), hi]), st.floats(lo, hi, allow_nan=False))))


@st.composite
def fallback_params(draw: st.DrawFn, spec: ir.Spec, framework: str | None = None,
                    ramp: str | None = None) -> dict[str, Any]:
    """Parameters within range: framework `auto` four times in five (or `framework`), the
    stuck tolerance small mostly, stuck_ms / moving_ms / return_ms near their low ends; with
    `ramp`, that ramp shape ('any': one of the shapes other than none)."""
    out = dict(draw(params_for(spec)))
    fw = _param(spec, "framework")
    out["framework"] = framework or draw(st.sampled_from(["auto"] * 4 + list(fw.members)))
    tol = _param(spec, "stuck_tol")
    out["stuck_tol"] = draw(st.one_of(st.sampled_from([tol.lo, 0.5, 1.0, 1.0, 2.0, 5.0]),
                                      st.floats(tol.lo, min(tol.hi, 20.0), allow_nan=False)))
    out["stuck_ms"] = _near_low(draw, _param(spec, "stuck_ms"), 300.0)
    out["moving_ms"] = _near_low(draw, _param(spec, "moving_ms"), 300.0)
    out["return_ms"] = _near_low(draw, _param(spec, "return_ms"), 400.0)
    if ramp is not None:
        shapes = [m for m in _param(spec, "ramp").members if m != "none"]
        out["ramp"] = draw(st.sampled_from(shapes)) if ramp == "any" else ramp
        for name in ("ramp_on_ms", "ramp_off_ms"):
            p = _param(spec, name)
            out[name] = draw(st.one_of(st.sampled_from([p.lo, p.hi, p.default]), st.floats(p.lo, p.hi, allow_nan=False)))
    return out


# ---------------------------------------------------------------- what a run went through


def validity(spec: ir.Spec, trace: Trace) -> dict[str, np.ndarray]:
    """valid(x) per input and tick: fresh, and every element finite and in range (in the real type)."""
    real = np.float32 if spec.real == "float32" else np.float64
    out: dict[str, np.ndarray] = {}
    for i in spec.inputs:
        fresh = np.asarray(trace.ages_ms[i.name]).astype(np.int64) <= i.fresh_ms
        if i.kind is ir.Ty.REAL:
            v = np.asarray(trace.values[i.name], dtype=real).reshape(trace.ticks, i.width)
            with np.errstate(invalid="ignore"):
                inside = np.all((v >= real(i.lo)) & (v <= real(i.hi)), axis=1)
            fresh = fresh & inside
        out[i.name] = fresh
    return out


EVENTS = ("fallback", "return", "return_on_hip_fault", "stuck", "fault_neither")


def events(spec: ir.Spec, case: FallbackCase, params: dict[str, Any], run: RunResult) -> set[str]:
    """Which of EVENTS a run went through: a leg falling back to the hips, returning to its insole
    (also: at once, because the hips failed), falling back during a stuck or zero fault of its
    insole while the insole is valid (stuck detection), and the gait faulting in auto because a
    leg had neither source."""
    trace = case.trace
    ok = validity(spec, trace)
    hips = ok["hip_vel_l"] & ok["hip_vel_r"]
    found: set[str] = set()
    for leg in ("l", "r"):
        src = run.outputs[f"source_{leg}"]
        step = np.diff(np.concatenate([[0.0], src]))
        ups, downs = np.flatnonzero(step > 0), np.flatnonzero(step < 0)
        if ups.size:
            found.add("fallback")
        still = np.zeros(trace.ticks, bool)
        for f in case.faults:
            if f.input == f"fsr_{leg}" and f.kind in ("stuck", "zero"):
                still[f.start:f.stop] = True
        if np.any(ok[f"fsr_{leg}"][ups] & still[ups]):
            found.add("stuck")
        if downs.size:
            found.add("return")
        if np.any(~hips[downs]):
            found.add("return_on_hip_fault")
    if params.get("framework") == "auto":
        gait = spec.machines[[m.name for m in spec.machines].index("gait")]
        fault = run.states["gait"] == gait.state_index("fault")
        neither = ((~ok["fsr_l"]) | (~ok["fsr_r"])) & ~hips & ok["emg"] & ok["enable"]
        if np.any(fault & neither):
            found.add("fault_neither")
    return found


# ---------------------------------------------------------------- the fallback as the contract states it


def run_length(b: np.ndarray) -> np.ndarray:
    """held()'s counter: consecutive ticks on which b is true, ending with this one (0 when false)."""
    out = np.zeros(b.shape[0], np.int64)
    c = 0
    for t, x in enumerate(b.tolist()):
        c = c + 1 if x else 0
        out[t] = c
    return out


def param_value(spec: ir.Spec, params: dict[str, Any], name: str) -> float:
    """A real parameter as the model stores it (given, else its default), in the real type."""
    return round_real(float(params.get(name, _param(spec, name).default)), spec.real)


def param_ticks(spec: ir.Spec, params: dict[str, Any], name: str) -> int:
    """ticks(ms) of a duration parameter, by the semantics' rule."""
    return ms_to_ticks(param_value(spec, params, name), spec.rate_hz)


def _clusters(spec: ir.Spec, trace: Trace, name: str) -> tuple[np.ndarray, np.ndarray]:
    """The 8-sensor back and front cluster sums, added in the written order in the real type."""
    real = np.float32 if spec.real == "float32" else np.float64
    v: np.ndarray = np.asarray(trace.values[name], dtype=real)
    back = ((v[:, 0] + v[:, 1]) + v[:, 2]) + v[:, 3]
    front = ((v[:, 4] + v[:, 5]) + v[:, 6]) + v[:, 7]
    return back, front


def _still(x: np.ndarray, tol: float) -> np.ndarray:
    """abs(x - prev(x)) <= tol (prev is the current value on the first tick; NaN is never still)."""
    prev = np.concatenate([x[:1], x[:-1]])
    with np.errstate(invalid="ignore", over="ignore"):
        return np.asarray(np.abs(x - prev) <= x.dtype.type(tol))


def fallback_oracle(spec: ir.Spec, trace: Trace, params: dict[str, Any]) -> dict[str, np.ndarray]:
    """The signals and source machines of framework auto, computed from the trace as the design
    states them (independently of the generated model): moving_x, stuck_x, insole_ok_x,
    hips_ok and source_x (1 while src_x is in hips)."""
    ok = validity(spec, trace)
    tol = param_value(spec, params, "stuck_tol")
    n_stuck, n_moving, n_return = (param_ticks(spec, params, n) for n in ("stuck_ms", "moving_ms", "return_ms"))
    sums = {leg: _clusters(spec, trace, f"fsr_{leg}") for leg in ("l", "r")}
    out: dict[str, np.ndarray] = {"hips_ok": ok["hip_vel_l"] & ok["hip_vel_r"]}
    for leg in ("l", "r"):
        back, front = sums[leg]
        out[f"moving_{leg}"] = ~(run_length(_still(back + front, tol)) > n_moving)
    for leg, other in (("l", "r"), ("r", "l")):
        back, front = sums[leg]
        moving = out[f"moving_{other}"]
        stuck = (run_length(_still(back, tol) & moving) > n_stuck) | (run_length(_still(front, tol) & moving) > n_stuck)
        out[f"stuck_{leg}"] = stuck
        out[f"insole_ok_{leg}"] = ok[f"fsr_{leg}"] & ~stuck
        back_again = run_length(out[f"insole_ok_{leg}"]) > n_return
        src = np.zeros(trace.ticks, np.int64)
        state = 0
        hips = out["hips_ok"]
        insole = out[f"insole_ok_{leg}"]
        for t in range(trace.ticks):
            if state == 0 and not insole[t] and hips[t]:
                state = 1
            elif state == 1 and (back_again[t] or (insole[t] and not hips[t])):
                state = 0
            src[t] = state
        out[f"source_{leg}"] = src
    return out
