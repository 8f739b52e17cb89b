"""The sensor fallback measured: faults injected into a trace, and what the controller kept.

A spec with a `framework` member `auto` and the outputs `source_l` / `source_r` (0: the leg's
insole, 1: the hip encoders) switches each leg to the hip rules while its insole is unusable.
`fallback_report` runs it three times over one trace:

* **auto, faulted**: the trace with the faults injected (`inject`), framework auto;
* **no fault**: the trace as it is, framework auto (on good insoles, the foot-sensor rules);
* **fault to zero**: the faulted trace with framework foot_sensors, what a controller without
  the fallback does (a stale, NaN or out-of-range insole faults it to zero torque until the
  operator re-enables; a stuck or zeroed insole goes on with wrong phases).

and reports, per fault and leg (docs/evaluation.md, "Sensor fallback"):

* `switch_ms`: fault onset to the first tick on the hip source (None: the leg did not switch
  while the fault lasted); `return_ms`: fault end to the first tick back on the insole;
* event accuracy (F1, timing mean and SD of heel strikes and toe-offs pooled, the matching of
  `evaluate`) before, during and after the fault window, and `hips`: from the switch to the end
  of the window (the leg on the hip rules; empty when it did not switch), in the faulted run and
  in the no-fault run over the same windows (the insole's own accuracy there) and in the
  fault-to-zero run (the foot-sensor rules reading the faulted insole);
* assistance kept: the torque integral (tau_l + tau_r) over the fault window divided by the
  no-fault run's, for auto and for fault-to-zero; the same after the window, to the end;
* torque steps: the largest per-tick |d tau| (either leg) within +-`step_ticks` of the leg's
  switch and of its return, against the largest of the whole no-fault run and the no-fault
  run's largest over the same ticks (what the gait itself does there).

Faults are `SensorFault`s of the synthetic generator (dropout, nan, spike, stuck, zero),
applied to any trace, recorded or synthetic; on the command line they are written
`INPUT:KIND[=VALUE]@START[+DURATION][:ELEMENT]` (`parse_fault`).
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from gaitspec import ir
from gaitspec.errors import Loc, SpecError, UsageError
from gaitspec.sim.evaluation.evaluate import (
    EVENTS,
    SETTLE_MS,
    WINDOW_MS,
    pool_blocks,
    score_events,
)
from gaitspec.sim.evaluation.gaitstats import contact_mask, edges
from gaitspec.sim.synthetic import FAULT_KINDS, SensorFault, apply_fault
from gaitspec.sim.traces.runner import run_python
from gaitspec.sim.traces.trace import RunResult, Trace

Runner = Callable[[ir.Spec, Trace, dict[str, Any]], RunResult]
KINDS = FAULT_KINDS
STEP_TICKS = 5
# side, detector machine, reference column, source output
LEGS = (("left", "leg_l", "contact_l", "source_l"), ("right", "leg_r", "contact_r", "source_r"))
WINDOWS = ("before", "during", "hips", "after")


# ------------------------------------------------------------------ faults


def fault_ticks(trace: Trace, f: SensorFault) -> tuple[int, int]:
    """The ticks [k0, k1) a fault covers (at least one), as `apply_fault` applies it."""
    t = trace.time_s
    k0 = int(np.searchsorted(t, f.at_s - 1e-9))
    k1 = max(k0 + 1, int(np.searchsorted(t, f.at_s + f.duration_s - 1e-9)))
    return min(k0, trace.ticks), min(k1, trace.ticks)


def inject(spec: ir.Spec, trace: Trace, faults: Sequence[SensorFault]) -> Trace:
    """A copy of `trace` with the faults applied (in order); the trace itself is untouched."""
    by_name = {i.name: i for i in spec.inputs}
    values = dict(trace.values)
    ages = dict(trace.ages_ms)
    for f in faults:
        if trace.ticks == 0 or not float(trace.time_s[0]) - 1e-9 <= f.at_s <= float(trace.time_s[-1]):
            raise UsageError(f"fault {format_fault(f)}: it starts outside the trace"
                             + (f" ({float(trace.time_s[0]):g} to {float(trace.time_s[-1]):g} s)" if trace.ticks else ""))
        if f.input not in by_name:
            raise UsageError(f"fault on '{f.input}': {spec.name} has no such input")
        if f.kind not in KINDS:
            raise UsageError(f"fault on '{f.input}': unknown kind '{f.kind}' (kinds: {', '.join(KINDS)})")
        if values[f.input] is trace.values[f.input]:
            values[f.input] = trace.values[f.input].copy()
            ages[f.input] = trace.ages_ms[f.input].copy()
        apply_fault(f, by_name[f.input], trace.time_s, values, ages)
    return Trace(trace.rate_hz, trace.time_s, values, ages, trace.reference, trace.source, list(trace.warnings))


def format_fault(f: SensorFault) -> str:
    """The command-line form of a fault: INPUT:KIND[=VALUE]@START+DURATION[:ELEMENT]."""
    value = "" if f.value is None else f"={f.value:g}"
    element = "" if f.element is None else f":{f.element}"
    return f"{f.input}:{f.kind}{value}@{f.at_s:g}+{f.duration_s:g}{element}"


_FAULT = re.compile(r"^(?P<input>[^:@=+]*):(?P<kind>[^:@=+]*)(?:=(?P<value>[^@]*))?@(?P<start>[^+:]*)"
                    r"(?:\+(?P<dur>[^:]*))?(?::(?P<el>.*))?$")
FAULT_SYNTAX = "INPUT:KIND[=VALUE]@START[+DURATION][:ELEMENT]"


def parse_fault(text: str, spec: ir.Spec, trace: Trace, index: int = 1) -> SensorFault:
    """A fault from its command-line form, checked against the spec and the trace.

    Times are seconds of trace time; without DURATION the fault lasts to the end of the trace.
    Errors are located: `--fault:N:COL` (N: the N-th --fault given), with the text and a caret.
    """

    def err(col: int, message: str) -> SpecError:
        return SpecError(Loc("--fault", index, col), message, text)

    m = _FAULT.match(text)
    if m is None:
        # A missing part is shown where it was expected: at the end of what was given.
        at = len(text) + 1 if ":" not in text or "@" not in text else 1
        raise err(at, f"expected {FAULT_SYNTAX}, e.g. fsr_l:nan@20+5 (kinds: {', '.join(KINDS)})")

    def col_of(group: str) -> int:
        return m.start(group) + 1

    name = m["input"].strip()
    inputs = {i.name: i for i in spec.inputs}
    if name not in inputs:
        close = difflib.get_close_matches(name, inputs, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else f" (inputs: {', '.join(inputs)})"
        raise err(1, f"{spec.name} has no input '{name}'{hint}")
    inp = inputs[name]
    kind = m["kind"].strip()
    if kind not in KINDS:
        raise err(col_of("kind"), f"unknown fault kind '{kind}' (kinds: {', '.join(KINDS)})")
    value: float | None = None
    if m["value"] is not None:
        if kind not in ("spike", "stuck"):
            raise err(col_of("value"), f"a {kind} fault takes no value (only spike and stuck do)")
        value = _number(m["value"], lambda msg: err(col_of("value"), f"VALUE {msg}"))
    t0 = float(trace.time_s[0]) if trace.ticks else 0.0
    t_end = t0 + trace.ticks / trace.rate_hz
    start = _number(m["start"], lambda msg: err(col_of("start"), f"START {msg}"))
    if not t0 <= start < t_end:
        raise err(col_of("start"), f"START {start:g} s is outside the trace ({t0:g} to {t_end:g} s)")
    if m["dur"] is None:
        duration = t_end - start
    else:
        duration = _number(m["dur"], lambda msg: err(col_of("dur"), f"DURATION {msg}"))
        if not duration > 0:
            raise err(col_of("dur"), f"DURATION must be a positive number of seconds, not {duration:g}")
        if start + duration > t_end + 1e-9:
            raise err(col_of("dur"), f"the fault ends at {start + duration:g} s, after the trace ({t0:g} to {t_end:g} s)")
    element: int | None = None
    if m["el"] is not None:
        if inp.size is None:
            raise err(col_of("el"), f"'{name}' is a scalar input: it has no ELEMENT")
        raw = m["el"].strip()
        if not raw.isdigit() or int(raw) >= inp.size:
            raise err(col_of("el"), f"ELEMENT must be an index 0 to {inp.size - 1} of '{name}', not '{raw}'")
        element = int(raw)
    return SensorFault(start, duration, name, kind, element, value)  # type: ignore[arg-type]


def _number(raw: str, err: Callable[[str], SpecError]) -> float:
    try:
        x = float(raw.strip().removesuffix("s"))
    except ValueError:
        raise err(f"'{raw}' is not a number of seconds" if raw.strip() else "is missing") from None
    if not math.isfinite(x):
        raise err(f"'{raw}' is not a finite number")
    return x


# ------------------------------------------------------------------ the report


@dataclass(frozen=True)
class Accuracy:
    """Events of one leg in one window: heel strikes and toe-offs pooled."""

    start_s: float
    end_s: float
    reference: int
    detected: int
    extra: int
    f1: float | None
    mean_ms: float | None  # detected minus reference, + = late
    sd_ms: float | None
    phase_accuracy: float | None  # share of ticks whose phase equals the reference contact


@dataclass(frozen=True)
class LegFallback:
    leg: str  # left, right
    switch_ms: float | None  # fault onset -> the first tick on the hip source
    return_ms: float | None  # fault end -> the first tick back on the insole
    accuracy: dict[str, Accuracy]  # before / during / hips / after: the faulted run (auto)
    accuracy_no_fault: dict[str, Accuracy]  # the same windows, no-fault run
    accuracy_fault_to_zero: dict[str, Accuracy]  # the same windows, faulted run of foot_sensors
    step_at_switch_nm: float | None  # largest |d tau| per tick within +-step_ticks of the switch
    step_at_return_nm: float | None


@dataclass(frozen=True)
class FaultResult:
    fault: str  # its command-line form
    input: str
    kind: str
    start_s: float
    end_s: float
    legs: tuple[LegFallback, ...]
    assist_kept: float | None  # auto, faulted: torque integral over the window / the no-fault run's
    assist_fault_to_zero: float | None  # the same with framework foot_sensors
    assist_kept_after: float | None  # from the end of the window to the end of the trace
    assist_fault_to_zero_after: float | None
    fault_state_ms: float  # time in the gait fault state from the onset on, auto
    fault_state_ms_fault_to_zero: float  # the same, framework foot_sensors
    max_step_nm: float | None  # the largest step at this fault's switches and returns
    max_step_no_fault_nm: float | None  # the no-fault run's largest step over the same ticks


@dataclass(frozen=True)
class FallbackReport:
    spec: str
    trace: str
    rate_hz: float
    params: dict[str, Any]
    step_ticks: int
    no_fault_max_step_nm: float  # the largest per-tick |d tau| of the whole no-fault run
    faults: tuple[FaultResult, ...]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def format(self) -> str:
        return format_report(self)


def fallback_report(spec: ir.Spec, trace: Trace, faults: Sequence[SensorFault], params: dict[str, Any] | None = None,
                    *, runner: Runner | None = None, step_ticks: int = STEP_TICKS,
                    window_ms: float = WINDOW_MS, settle_ms: float = SETTLE_MS) -> FallbackReport:
    """Run auto (faulted and not) and foot_sensors (faulted) over the trace; measure each fault."""
    run = runner or (lambda s, t, p: run_python(s, t, p))
    _check_spec(spec)
    base = {k: v for k, v in (params or {}).items() if k != "framework"}
    auto = {**base, "framework": "auto"}
    faulted = inject(spec, trace, faults)
    r_auto = run(spec, faulted, auto)
    r_clean = run(spec, trace, auto)
    r_zero = run(spec, faulted, {**base, "framework": "foot_sensors"})
    dt = 1.0 / trace.rate_hz
    tau_clean = _tau(r_clean)
    steps_clean = _steps(r_clean)
    results = []
    for f in faults:
        k0, k1 = fault_ticks(trace, f)
        legs = []
        switch_ticks: dict[str, list[int]] = {}
        for side, machine, column, source in LEGS:
            src = r_auto.outputs[source]
            on = _first(src[k0:k1] >= 0.5)
            back = None if on is None else _first(src[k1:] < 0.5)
            s_switch = None if on is None else k0 + on
            switch_ticks[side] = [k for k in (s_switch, None if back is None else k1 + back) if k is not None]
            windows = _windows(trace, k0, k1, s_switch, window_ms, settle_ms)
            s_return = None if back is None else k1 + back
            legs.append(LegFallback(
                side,
                None if on is None else _r(on * dt * 1000.0),
                None if back is None else _r(back * dt * 1000.0),
                {w: _accuracy(trace, r_auto, machine, column, lo, hi, window_ms) for w, (lo, hi) in windows.items()},
                {w: _accuracy(trace, r_clean, machine, column, lo, hi, window_ms) for w, (lo, hi) in windows.items()},
                {w: _accuracy(trace, r_zero, machine, column, lo, hi, window_ms) for w, (lo, hi) in windows.items()},
                _step_near(_steps(r_auto), s_switch, step_ticks),
                _step_near(_steps(r_auto), s_return, step_ticks),
            ))
        steps = [x for leg in legs for x in (leg.step_at_switch_nm, leg.step_at_return_nm) if x is not None]
        ticks = [k for side, *_ in LEGS for k in switch_ticks[side]]
        same = [x for x in (_step_near(steps_clean, k, step_ticks) for k in ticks) if x is not None]
        results.append(FaultResult(
            format_fault(f), f.input, f.kind, _r(float(trace.time_s[k0])), _r(float(trace.time_s[k0]) + (k1 - k0) * dt),
            tuple(legs),
            _ratio(_tau(r_auto), tau_clean, k0, k1), _ratio(_tau(r_zero), tau_clean, k0, k1),
            _ratio(_tau(r_auto), tau_clean, k1, trace.ticks), _ratio(_tau(r_zero), tau_clean, k1, trace.ticks),
            _fault_ms(r_auto, k0, dt), _fault_ms(r_zero, k0, dt),
            max(steps) if steps else None,
            max(same) if same else None,
        ))
    return FallbackReport(spec.name, trace.source, trace.rate_hz, dict(base), step_ticks,
                          _r(float(steps_clean.max(initial=0.0))), tuple(results))


def _check_spec(spec: ir.Spec) -> None:
    fw = next((p for p in spec.params if p.name == "framework" and p.kind is ir.Ty.ENUM), None)
    if fw is None or "auto" not in fw.members or "foot_sensors" not in fw.members:
        raise UsageError(f"{spec.name} has no parameter framework with the members auto and foot_sensors: "
                         "the fallback report compares them")
    outs = {o.name for o in spec.outputs}
    missing = [src for *_, src in LEGS if src not in outs] + [t for t in ("tau_l", "tau_r") if t not in outs]
    if missing:
        raise UsageError(f"{spec.name} has no output {', '.join(missing)}: the fallback report reads the "
                         "source of each leg (0 insole, 1 hips) and its torque")


def _r(x: float) -> float:
    return round(x, 3)


def _first(mask: np.ndarray) -> int | None:
    idx = np.flatnonzero(mask)
    return int(idx[0]) if len(idx) else None


def _tau(r: RunResult) -> np.ndarray:
    out: np.ndarray = r.outputs["tau_l"] + r.outputs["tau_r"]
    return out


def _steps(r: RunResult) -> np.ndarray:
    """|d tau| per tick, the larger of the two legs; index k is the step into tick k (0 at tick 0)."""
    d = np.maximum(np.abs(np.diff(r.outputs["tau_l"])), np.abs(np.diff(r.outputs["tau_r"])))
    out: np.ndarray = np.concatenate([[0.0], d])
    return out


def _step_near(steps: np.ndarray, tick: int | None, n: int) -> float | None:
    if tick is None:
        return None
    return _r(float(steps[max(0, tick - n):tick + n + 1].max(initial=0.0)))


def _ratio(tau: np.ndarray, ref: np.ndarray, lo: int, hi: int) -> float | None:
    den = float(ref[lo:hi].sum())
    return None if den <= 0.0 else _r(float(tau[lo:hi].sum()) / den)


def _fault_ms(r: RunResult, k0: int, dt: float) -> float:
    if "gait" not in r.states or "fault" not in r.state_names["gait"]:
        return 0.0
    return _r(float(np.count_nonzero(r.states["gait"][k0:] == r.state_names["gait"].index("fault"))) * dt * 1000.0)


def _windows(trace: Trace, k0: int, k1: int, switch: int | None, window_ms: float,
             settle_ms: float) -> dict[str, tuple[int, int]]:
    rate = trace.rate_hz
    first = min(trace.ticks, int(np.ceil(settle_ms * rate / 1000.0)))
    last = max(first, trace.ticks - int(np.ceil(window_ms * rate / 1000.0)))

    def clip(k: int) -> int:
        return min(max(first, k), last)

    return {"before": (first, clip(k0)), "during": (clip(k0), clip(k1)),
            "hips": (clip(k1), clip(k1)) if switch is None else (clip(switch), clip(k1)),
            "after": (clip(k1), last)}


def _accuracy(trace: Trace, result: RunResult, machine: str, column: str, lo: int, hi: int,
              window_ms: float) -> Accuracy:
    """The events of one leg whose reference (or, unmatched, detected) tick lies in [lo, hi)."""
    if column not in trace.reference:
        raise UsageError(f"{trace.source or 'the trace'} has no reference column '{column}'")
    rate = trace.rate_hz
    stance = result.states[machine] == result.state_names[machine].index("stance")
    raw = np.asarray(trace.reference[column], dtype=np.float64)
    known = np.isfinite(raw)
    ref = contact_mask(raw)
    known_pair = np.concatenate([[False], known[1:] & known[:-1]])
    scored = np.zeros(trace.ticks, dtype=bool)
    scored[lo:hi] = True
    scored &= known_pair
    r_on, r_off = edges(ref)
    d_on, d_off = edges(stance)
    blocks = [score_events(r[known_pair[r]], d, scored, rate, window_ms)[0]
              for (r, d), _ in zip(((r_on, d_on), (r_off, d_off)), EVENTS, strict=True)]
    pooled = pool_blocks(blocks)
    ticks = np.zeros(trace.ticks, dtype=bool)
    ticks[lo:hi] = True
    ticks &= known
    n = int(np.count_nonzero(ticks))
    dt = 1.0 / rate
    t0 = float(trace.time_s[0]) if trace.ticks else 0.0
    return Accuracy(_r(t0 + lo * dt), _r(t0 + hi * dt), pooled["reference"], pooled["detected"], pooled["extra"],
                    pooled["f1"], pooled["error_ms"]["mean"], pooled["error_ms"]["sd"],
                    _r(float(np.mean(stance[ticks] == ref[ticks]))) if n else None)


# ------------------------------------------------------------------ text


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.0f}%"


def _num(x: float | None, fmt: str = ".0f") -> str:
    return "-" if x is None else format(x, fmt)


def _acc(a: Accuracy) -> str:
    if a.f1 is None:
        return "-"
    timing = "" if a.mean_ms is None else f" {a.mean_ms:+.0f}+-{a.sd_ms or 0.0:.0f}"
    return f"{100 * a.f1:.0f}%{timing}"


def format_report(rep: FallbackReport) -> str:
    """A readable table of a fallback report."""
    setting = ", ".join(f"{k}={v}" for k, v in rep.params.items()) or "the spec's defaults"
    lines = [
        f"sensor fallback of {rep.spec} on {rep.trace or 'a trace'} ({setting}; framework auto against foot_sensors)",
        f"torque steps: the largest |d tau| per tick within +-{rep.step_ticks} ticks of a switch; "
        f"no-fault run's largest {rep.no_fault_max_step_nm:.2f} Nm",
        "",
        "fault                         assist kept (window / after)   fault state ms  max step Nm",
        "                              auto        fault-to-zero      auto  f-to-0    switch | no fault, same ticks",
    ]
    for f in rep.faults:
        lines.append(f"{f.fault:<29} {_pct(f.assist_kept):>4} / {_pct(f.assist_kept_after):<5} "
                     f"{_pct(f.assist_fault_to_zero):>4} / {_pct(f.assist_fault_to_zero_after):<8} "
                     f"{f.fault_state_ms:>7.0f} {f.fault_state_ms_fault_to_zero:>7.0f} {_num(f.max_step_nm, '8.2f')} | {_num(f.max_step_no_fault_nm, '.2f')}")
    lines += ["", "fault                         leg    switch  return  F1 and timing (ms), auto | no fault",
              "                                       ms      ms     before               during               "
              "on the hips          after"]
    for f in rep.faults:
        for leg in f.legs:
            acc = "  ".join(f"{_acc(leg.accuracy[w]):>10}|{_acc(leg.accuracy_no_fault[w]):<10}" for w in WINDOWS)
            lines.append(f"{f.fault:<29} {leg.leg:<6} {_num(leg.switch_ms):>6} {_num(leg.return_ms):>7}  {acc}")
    return "\n".join(lines)


def set_values(spec: ir.Spec, overrides: dict[str, str]) -> dict[str, Any]:
    """The typed values of overridden parameters, read back from the spec they were applied to."""
    out: dict[str, Any] = {}
    for p in spec.params:
        if p.name in overrides:
            out[p.name] = p.members[int(p.default)] if p.kind is ir.Ty.ENUM else (
                bool(p.default) if p.kind is ir.Ty.BOOL else p.default)
    return out
