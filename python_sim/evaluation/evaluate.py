"""Detected gait events against a trace's reference contact (docs/evaluation.md).

Per leg, the detector's phase (machine `leg_l` / `leg_r`, state `stance`) is compared with the
reference contact (`contact_l` / `contact_r`, 1 = foot loaded):

* heel strikes (swing -> stance, contact 0 -> 1) and toe-offs (stance -> swing, 1 -> 0) are
  matched one to one within +-window_ms, the closest pairs first;
* each reference event is detected (matched) or missed; each unmatched detection is extra;
* the timing error of a match is detected minus reference time, in ms (positive = late);
* phase accuracy is the share of ticks whose detected phase equals the reference contact;
* the time in each state of the gait machine is reported over the whole trace.

The first `settle_ms` of the trace are not scored (the detector starts in an arbitrary phase),
nor are events in the last `window_ms` (their partner may lie beyond the end), nor ticks
where the reference is unknown (NaN).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitspec import ir
from gaitspec.errors import UsageError
from gaitspec.sim.evaluation.gaitstats import edges
from gaitspec.sim.traces.runner import run_python
from gaitspec.sim.traces.trace import RunResult, Trace

WINDOW_MS = 150.0
SETTLE_MS = 1000.0
# JSON side, detector machine, reference column.
LEGS = (("left", "leg_l", "contact_l"), ("right", "leg_r", "contact_r"))
EVENTS = (("heel_strike", "heel strike"), ("toe_off", "toe-off"))


# ------------------------------------------------------------------ matching


@dataclass(frozen=True)
class Match:
    ref: np.ndarray  # indices into the reference events of the matched pairs
    det: np.ndarray  # indices into the detected events, same order
    missed: np.ndarray  # reference events left unmatched
    extra: np.ndarray  # detected events left unmatched


def match_events(ref: np.ndarray, det: np.ndarray, window: float) -> Match:
    """One-to-one matching of two sorted event-time arrays.

    Pairs at most `window` apart are accepted closest first (ties: the earlier detection, then
    the earlier reference), each event in at most one pair. With events of one kind a stride
    apart and a window under half a stride, this is the nearest-neighbour matching.
    """
    r = np.asarray(ref, dtype=np.float64)
    d = np.asarray(det, dtype=np.float64)
    lo = np.searchsorted(d, r - window, side="left")
    hi = np.searchsorted(d, r + window, side="right")
    counts = hi - lo
    pr = np.repeat(np.arange(len(r)), counts)
    # Candidate detections of each reference event: lo[i], lo[i] + 1, ..., hi[i] - 1.
    offsets = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    pd = np.repeat(lo, counts) + offsets
    gap = np.abs(d[pd] - r[pr])
    order = np.lexsort((r[pr], d[pd], gap))
    used_r = np.zeros(len(r), dtype=bool)
    used_d = np.zeros(len(d), dtype=bool)
    mr: list[int] = []
    md: list[int] = []
    for k in order:  # greedy acceptance: one pass over the (few) candidate pairs
        i, j = int(pr[k]), int(pd[k])
        if not used_r[i] and not used_d[j]:
            used_r[i] = used_d[j] = True
            mr.append(i)
            md.append(j)
    sort = np.argsort(np.asarray(mr, dtype=np.int64), kind="stable")
    return Match(np.asarray(mr, dtype=np.int64)[sort], np.asarray(md, dtype=np.int64)[sort],
                 np.flatnonzero(~used_r), np.flatnonzero(~used_d))


def error_stats(err_ms: np.ndarray) -> dict[str, float | None]:
    """mean and SD (n - 1) of the signed error, p95 and mean of its absolute value, in ms."""
    if len(err_ms) == 0:
        return {"mean": None, "sd": None, "p95": None, "mae": None}
    a = np.abs(err_ms)
    return {
        "mean": _r(float(np.mean(err_ms))),
        "sd": _r(float(np.std(err_ms, ddof=1)) if len(err_ms) > 1 else 0.0),
        "p95": _r(float(np.percentile(a, 95))),
        "mae": _r(float(np.mean(a))),
    }


def _r(x: float) -> float:
    return round(x, 3)


def score_events(ref: np.ndarray, det: np.ndarray, scored: np.ndarray, rate_hz: float,
                 window_ms: float = WINDOW_MS) -> tuple[dict[str, Any], np.ndarray]:
    """Counts and errors of one event kind; `scored[tick]` says which ticks count.

    Returns the JSON block and the signed errors (ms) of the scored matches.
    """
    m = match_events(ref, det, window_ms * rate_hz / 1000.0)
    ref_in = scored[ref] if len(ref) else np.zeros(0, dtype=bool)
    det_in = scored[det] if len(det) else np.zeros(0, dtype=bool)
    keep = ref_in[m.ref]
    err = (det[m.det[keep]] - ref[m.ref[keep]]) * (1000.0 / rate_hz)
    n_ref = int(np.count_nonzero(ref_in))
    found = int(np.count_nonzero(keep))
    extra = int(np.count_nonzero(det_in[m.extra]))
    recall = found / n_ref if n_ref else None
    precision = found / (found + extra) if found + extra else None
    f1 = 2 * found / (n_ref + found + extra) if n_ref + found + extra else None
    block: dict[str, Any] = {
        "reference": n_ref,
        "detected": found,
        "missed": n_ref - found,
        "extra": extra,
        "error_ms": error_stats(err),
        "recall": None if recall is None else _r(recall),
        "precision": None if precision is None else _r(precision),
        "f1": None if f1 is None else _r(f1),
    }
    return block, err


# ------------------------------------------------------------------ evaluation


def framework_of(spec: ir.Spec, params: dict[str, Any] | None) -> str | None:
    """The `framework` parameter's member in effect: the params dict, else the spec default."""
    for p in spec.params:
        if p.name == "framework" and p.kind is ir.Ty.ENUM:
            v = (params or {}).get("framework", int(p.default))
            return v if isinstance(v, str) else p.members[int(v)]
    return None


def evaluate(spec: ir.Spec, trace: Trace, params: dict[str, Any] | None = None, *,
             window_ms: float = WINDOW_MS, settle_ms: float = SETTLE_MS) -> dict[str, Any]:
    """Run the Python model on the trace and compare its leg phases with the reference."""
    _check_rate(spec, trace)
    return evaluate_result(spec, trace, run_python(spec, trace, params), params,
                           window_ms=window_ms, settle_ms=settle_ms)


def _check_rate(spec: ir.Spec, trace: Trace) -> None:
    if abs(trace.rate_hz - spec.rate_hz) > 1e-9:
        raise UsageError(f"the trace is at {trace.rate_hz:g} Hz but {spec.name} runs at {spec.rate_hz:g} Hz: "
                         "load it with load_trace (which resamples) or generate it at the spec's rate")


def evaluate_result(spec: ir.Spec, trace: Trace, result: RunResult, params: dict[str, Any] | None = None, *,
                    window_ms: float = WINDOW_MS, settle_ms: float = SETTLE_MS) -> dict[str, Any]:
    """Compare an existing run (Python model or C build) with the trace's reference contact."""
    _check_rate(spec, trace)
    rate = trace.rate_hz
    ticks = trace.ticks
    first = min(ticks, int(np.ceil(settle_ms * rate / 1000.0)))
    last = max(first, ticks - int(np.ceil(window_ms * rate / 1000.0)))
    legs: dict[str, Any] = {}
    for side, machine, column in LEGS:
        if machine not in result.states or "stance" not in result.state_names.get(machine, ()):
            raise UsageError(f"{spec.name} has no machine '{machine}' with a state 'stance' to evaluate")
        if column not in trace.reference:
            raise UsageError(f"{trace.source or 'the trace'} has no reference column '{column}'")
        stance = result.states[machine] == result.state_names[machine].index("stance")
        ref_raw = np.asarray(trace.reference[column], dtype=np.float64)
        known = np.isfinite(ref_raw)
        ref = np.nan_to_num(ref_raw, nan=0.0) > 0.5
        # An edge of the reference counts only between two known ticks.
        known_pair = np.concatenate([[False], known[1:] & known[:-1]])
        scored = np.zeros(ticks, dtype=bool)
        scored[first:last] = True
        scored &= known_pair
        r_on, r_off = edges(ref)
        d_on, d_off = edges(stance)
        r_on, r_off = r_on[known_pair[r_on]], r_off[known_pair[r_off]]
        hs, _ = score_events(r_on, d_on, scored, rate, window_ms)
        to, _ = score_events(r_off, d_off, scored, rate, window_ms)
        phase_ticks = np.zeros(ticks, dtype=bool)
        phase_ticks[first:] = True
        phase_ticks &= known
        n_phase = int(np.count_nonzero(phase_ticks))
        acc = float(np.mean(stance[phase_ticks] == ref[phase_ticks])) if n_phase else None
        legs[side] = {
            "heel_strike": hs,
            "toe_off": to,
            "phase_accuracy": None if acc is None else _r(acc),
            "stance_fraction": {
                "reference": _r(float(np.mean(ref[phase_ticks]))) if n_phase else None,
                "detected": _r(float(np.mean(stance[phase_ticks]))) if n_phase else None,
            },
        }
    return {
        "spec": spec.name,
        "trace": trace.source,
        "framework": framework_of(spec, params),
        "rate_hz": rate,
        "duration_s": _r(ticks / rate),
        "matching": {"window_ms": window_ms, "settle_ms": settle_ms, "one_to_one": True},
        "legs": legs,
        "overall": _overall(legs),
        "gait_states": _gait_states(result, rate),
    }


def _overall(legs: dict[str, Any]) -> dict[str, Any]:
    """Both legs and both event kinds pooled."""
    out = pool_blocks([legs[s][e] for s in ("left", "right") for e, _ in EVENTS])
    out["phase_accuracy"] = _mean_or_none([legs[s]["phase_accuracy"] for s in ("left", "right")])
    return out


def pool_blocks(blocks: list[dict[str, Any]]) -> dict[str, Any]:
    """Event blocks (as in `legs.*.heel_strike`) pooled: summed counts, pooled error moments.

    The pooled mean and SD are those of all matched errors together (from each block's count,
    mean and SD); the pooled MAE is the match-weighted mean of the blocks' MAE. A p95 cannot be
    pooled from block statistics and is left out.
    """
    n_ref = sum(int(b["reference"]) for b in blocks)
    found = sum(int(b["detected"]) for b in blocks)
    extra = sum(int(b["extra"]) for b in blocks)
    used = [b for b in blocks if b["detected"]]
    mae = mean = sd = None
    if used:
        w = np.array([b["detected"] for b in used], dtype=np.float64)
        mu = np.array([b["error_ms"]["mean"] for b in used])
        sds = np.array([b["error_ms"]["sd"] for b in used])
        tot = float(w.sum())
        mean_f = float(np.dot(w, mu) / tot)
        ss = float(np.sum((w - 1.0) * sds**2 + w * (mu - mean_f) ** 2))
        mean = _r(mean_f)
        sd = _r(float(np.sqrt(ss / max(tot - 1.0, 1.0))))
        mae = _r(float(np.dot(w, [b["error_ms"]["mae"] for b in used]) / tot))
    return {
        "reference": n_ref,
        "detected": found,
        "missed": n_ref - found,
        "extra": extra,
        "recall": _r(found / n_ref) if n_ref else None,
        "precision": _r(found / (found + extra)) if found + extra else None,
        "f1": _r(2 * found / (n_ref + found + extra)) if n_ref + found + extra else None,
        "error_ms": {"mean": mean, "sd": sd, "mae": mae},
    }


def _mean_or_none(xs: list[float | None]) -> float | None:
    vals = [x for x in xs if x is not None]
    return _r(sum(vals) / len(vals)) if vals else None


def _gait_states(result: RunResult, rate: float) -> dict[str, dict[str, float]]:
    machine = "gait" if "gait" in result.states else list(result.states)[-1]
    seq = result.states[machine]
    n = max(len(seq), 1)
    out: dict[str, dict[str, float]] = {}
    for i, name in enumerate(result.state_names[machine]):
        c = int(np.count_nonzero(seq == i))
        out[name] = {"time_s": _r(c / rate), "fraction": _r(c / n)}
    return out


# ------------------------------------------------------------------ text


def _ms(x: float | None) -> str:
    return "    -" if x is None else f"{x:6.1f}"


def format_evaluation(ev: dict[str, Any]) -> str:
    """A readable table of an `evaluate` result."""
    m = ev["matching"]
    lines = [
        f"{ev['spec']} on {ev['trace'] or 'a trace'}: framework {ev['framework']}, {ev['duration_s']:.1f} s at {ev['rate_hz']:g} Hz",
        f"events matched one to one within +-{m['window_ms']:g} ms; the first {m['settle_ms']:g} ms are not scored",
        "",
        "leg    event        ref  det  miss extra    F1 %    mean     sd    p95    mae  (ms, + = late)",
    ]
    for side in ("left", "right"):
        leg = ev["legs"][side]
        for key, label in EVENTS:
            b = leg[key]
            e = b["error_ms"]
            f1 = "    -" if b["f1"] is None else f"{100 * b['f1']:6.1f}"
            lines.append(f"{side:<6} {label:<11} {b['reference']:>4} {b['detected']:>4} {b['missed']:>5} {b['extra']:>5}  {f1} "
                         f"{_ms(e['mean'])} {_ms(e['sd'])} {_ms(e['p95'])} {_ms(e['mae'])}")
        acc = leg["phase_accuracy"]
        lines.append(f"{side:<6} phase accuracy {'-' if acc is None else f'{100 * acc:.1f} %'}")
    o = ev["overall"]
    f1 = "-" if o["f1"] is None else f"{100 * o['f1']:.1f} %"
    lines.append(f"all    {o['detected']}/{o['reference']} events detected, {o['extra']} extra, F1 {f1}, "
                 f"MAE {'-' if o['error_ms']['mae'] is None else format(o['error_ms']['mae'], '.1f') + ' ms'}")
    states = ", ".join(f"{k} {100 * v['fraction']:.1f} % ({v['time_s']:.1f} s)" for k, v in ev["gait_states"].items())
    lines += ["", f"gait states: {states}"]
    return "\n".join(lines)
