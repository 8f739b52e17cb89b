"""Transition-smoothing variants on one trace: what each one costs and what it buys.

For every variant (the paper's instant switch, ramp shapes and durations, asymmetric on/off
times, the single-stance factor) the spec runs over the same trace and these are measured,
from `settle_ms` on (docs/evaluation.md, "Variant metrics"):

* peak torque rate |d tau / dt| (Nm/s) of either leg, beside its analytic bound: the ramp
  shape's peak slope (from the PeakRateTable the caller gives) for the largest factor step
  seen, times the largest tau_exo, plus k_max times the largest rate of tau_exo itself;
* peak second derivative (Nm/s^2), beside the shape's analytic bound where it exists;
* interference: torque on a leg while its reference contact says swing (Nm*s per stride);
* stance assistance lost against the instant switch with the spec's own factors
  (Nm*s per stride; negative when a variant gives more);
* delay to 90 % of a new allocation target (ms), for rising and for falling targets.

Detection does not depend on the ramp, so every variant sees the same leg phases; the target
factors of a variant come from its twin run with `ramp: none`. This module is the metrics
only: the report and the plots (variants.report, variants.plots) sit above it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from gaitspec import ir
from gaitspec.errors import UsageError
from gaitspec.sim.evaluation.evaluate import SETTLE_MS
from gaitspec.sim.evaluation.gaitstats import contact_mask, edges
from gaitspec.sim.progress import Progress
from gaitspec.sim.traces.runner import run_python
from gaitspec.sim.traces.trace import RunResult, Trace

RAMP_SHAPES = ("linear", "smoothstep", "minjerk", "cosine")
DURATIONS_MS = (50.0, 100.0, 200.0)
LEG_OUTPUTS = (("tau_l", "k_l", "contact_l", "leg_l"), ("tau_r", "k_r", "contact_r", "leg_r"))
_NEEDED_PARAMS = ("ramp", "ramp_on_ms", "ramp_off_ms", "k_single")


RunKey = tuple[str, float, float, float | None]


@dataclass(frozen=True)
class Variant:
    name: str
    shape: str = "none"
    on_ms: float = 0.0
    off_ms: float = 0.0
    k_single: float | None = None  # None: the spec's (or the caller's) value

    def params(self) -> dict[str, Any]:
        p: dict[str, Any] = {"ramp": self.shape}
        if self.shape != "none":  # the instant switch has no duration: the spec's own stays (its range may exclude 0)
            p.update(ramp_on_ms=self.on_ms, ramp_off_ms=self.off_ms)
        if self.k_single is not None:
            p["k_single"] = self.k_single
        return p

    @property
    def key(self) -> RunKey:
        """What the run depends on (the name does not): variants with one key share a run."""
        return (self.shape, self.on_ms, self.off_ms, self.k_single)

    def twin(self) -> Variant:
        """The same factors with the instant switch: the targets this variant ramps towards."""
        name = "instant" if self.k_single is None else f"instant, k_single {self.k_single:g}"
        return Variant(name, k_single=self.k_single)


PAPER = Variant("instant")  # the paper's controller: instant switch, the spec's factors


def default_variants(durations_ms: Sequence[float] = DURATIONS_MS) -> tuple[Variant, ...]:
    out = [Variant("instant")]
    for shape in RAMP_SHAPES:
        out += [Variant(f"{shape} {d:g} ms", shape, d, d) for d in durations_ms]
    out += [
        Variant("smoothstep on 150 / off 50 ms", "smoothstep", 150.0, 50.0),
        Variant("minjerk on 150 / off 50 ms", "minjerk", 150.0, 50.0),
        Variant("instant, k_single 1.0", k_single=1.0),
        Variant("minjerk 100 ms, k_single 1.0", "minjerk", 100.0, 100.0, k_single=1.0),
    ]
    return tuple(out)


@dataclass(frozen=True)
class VariantRow:
    name: str
    shape: str
    on_ms: float
    off_ms: float
    k_single: float
    peak_rate: float  # Nm/s, measured
    rate_bound: float | None  # Nm/s, analytic (None: a step, or no peak-rate table given)
    peak_accel: float  # Nm/s^2, measured (second difference)
    accel_bound: float | None  # Nm/s^2, analytic where the shape has one
    interference: float  # Nm*s per stride, torque on swinging legs
    stance_loss: float  # Nm*s per stride, instant switch minus this variant, in stance
    delay_on_ms: float | None  # mean delay to 90 % of a rising target
    delay_off_ms: float | None  # mean delay to 90 % of a falling target
    interrupted: int  # target changes that came before the previous ramp had settled


# ------------------------------------------------------------------ analytic bounds


@dataclass(frozen=True)
class PeakRateTable:
    """Each ramp shape's peak slope and peak second derivative on [0, 1] (max |sh'|, max |sh''|;
    inf where the slope jumps at an end): a ramp of dT over T seconds peaks at f1 dT / T and
    f2 dT / T^2. The study is given it (the verifier computes it with CasADi) and imports no
    prover."""

    factors: Mapping[str, tuple[float, float]]
    source: str  # where the factors come from, as the report cites it


def _bound(shape: str, steps: tuple[float, float], times_s: tuple[float, float],
           table: PeakRateTable | None) -> tuple[float | None, float | None]:
    """Largest analytic rate and second derivative over the rising and the falling ramps."""
    if table is None or shape == "none" or shape not in table.factors:
        return None, None
    f1, f2 = table.factors[shape]
    rate = 0.0
    acc: float | None = 0.0
    for dT, T in zip(steps, times_s, strict=True):
        if dT <= 0.0:
            continue
        if T <= 0.0:
            return None, None  # a zero-length ramp is a step
        rate = max(rate, f1 * dT / T)
        acc = None if (acc is None or not np.isfinite(f2)) else max(acc, f2 * dT / (T * T))  # linear: inf
    return rate, acc


# ------------------------------------------------------------------ metrics (pure numpy)


def peak_rate(tau: np.ndarray, rate_hz: float, start: int = 0) -> float:
    """Largest |first difference| per second over all rows of `tau` (legs x ticks)."""
    d = np.abs(np.diff(tau[:, max(start - 1, 0):], axis=1))
    return float(d.max() * rate_hz) if d.size else 0.0


def peak_accel(tau: np.ndarray, rate_hz: float, start: int = 0) -> float:
    """Largest |second difference| per second squared."""
    d = np.abs(np.diff(tau[:, max(start - 2, 0):], n=2, axis=1))
    return float(d.max() * rate_hz * rate_hz) if d.size else 0.0


def target_steps(k: np.ndarray, target: np.ndarray, start: int = 0) -> tuple[float, float]:
    """Largest rising and falling step from the current factor to a new target."""
    up = down = 0.0
    for kl, tl in zip(k, target, strict=True):
        i = np.flatnonzero(np.diff(tl) != 0) + 1
        i = i[i >= max(start, 1)]
        step = tl[i] - kl[i - 1]
        if len(step):
            up = max(up, float(step.max()))
            down = max(down, float(-step.min()))
    return up, down


def interrupted_ramps(k: np.ndarray, target: np.ndarray, start: int = 0) -> int:
    """Target changes arriving while the factor had not yet reached the previous target.

    Such a change restarts the ramp from wherever it is: the slope stays within the bound, but the
    turn-around is a kink, so the second derivative can exceed the shape's bound there.
    """
    n = 0
    for kl, tl in zip(k, target, strict=True):
        i = np.flatnonzero(np.diff(tl) != 0) + 1
        i = i[i >= max(start, 1)]
        n += int(np.count_nonzero(np.abs(kl[i - 1] - tl[i - 1]) > 1e-6))
    return n


def delay_to_90(k: np.ndarray, target: np.ndarray, rate_hz: float, start: int = 0) -> tuple[float | None, float | None]:
    """Mean ticks (as ms) from a target change to 90 % of the step, for rising and falling steps.

    The output of the tick of the change counts as delay 0 (the instant switch); a change that
    is replaced by the next one before reaching 90 % is left out (censored).
    """
    on: list[np.ndarray] = []
    off: list[np.ndarray] = []
    for kl, tl in zip(k, target, strict=True):
        i = np.flatnonzero(np.diff(tl) != 0) + 1
        i = i[i >= max(start, 1)]
        if len(i) == 0:
            continue
        nxt = np.append(i[1:], len(tl))
        step = tl[i] - kl[i - 1]
        # Reached: within 10 % of the step (a hair of slack for float32 rounding), in the same
        # segment, i.e. before the next change; ticks before the first change belong to none.
        seg = np.searchsorted(i, np.arange(len(kl)), side="right") - 1
        sg = np.maximum(seg, 0)
        close = np.abs(kl - tl[i][sg]) <= 0.1 * np.abs(step[sg]) * (1 + 1e-5) + 1e-9
        hit = np.flatnonzero((seg >= 0) & close)
        j = np.append(hit, len(kl))[np.searchsorted(hit, i)]
        valid = (j < nxt) & (np.abs(step) > 1e-9)
        d = (j - i)[valid] * (1000.0 / rate_hz)
        rising = (step > 0)[valid]
        on.append(d[rising])
        off.append(d[~rising])
    a, b = np.concatenate(on) if on else np.zeros(0), np.concatenate(off) if off else np.zeros(0)
    return (float(a.mean()) if len(a) else None), (float(b.mean()) if len(b) else None)


def per_stride(tau: np.ndarray, mask: np.ndarray, rate_hz: float, strides: int) -> float:
    """Integral of `tau` over the ticks in `mask` (Nm*s), per stride."""
    return float(np.sum(tau * mask) / rate_hz / max(strides, 1))


# ------------------------------------------------------------------ running


def _check_spec(spec: ir.Spec) -> None:
    names = {p.name for p in spec.params}
    missing = [n for n in _NEEDED_PARAMS if n not in names]
    outs = {o.name for o in spec.outputs}
    missing += [o for leg in LEG_OUTPUTS for o in leg[:2] if o not in outs]
    if missing:
        raise UsageError(f"{spec.name}: the variant study needs the parameters and outputs {', '.join(missing)}")


def _param_value(spec: ir.Spec, params: dict[str, Any], name: str) -> float:
    if name in params:
        return float(params[name])
    return next(float(p.default) for p in spec.params if p.name == name)


def run_variants(spec: ir.Spec, trace: Trace, variants: Sequence[Variant], params: dict[str, Any] | None = None,
                 progress: bool | None = None) -> dict[RunKey, RunResult]:
    """Each variant, its instant twin and the paper's instant switch over the trace, by key."""
    _check_spec(spec)
    todo: dict[RunKey, Variant] = {}
    for v in (*variants, PAPER):
        for w in (v, v.twin()):
            todo.setdefault(w.key, w)
    bar = Progress(len(todo), "variants", progress)
    out: dict[RunKey, RunResult] = {}
    for key, v in todo.items():
        out[key] = run_python(spec, trace, {**(params or {}), **v.params()})
        bar.step(v.name)
    bar.close()
    return out


def _stack(result: RunResult, idx: int) -> np.ndarray:
    return np.stack([result.outputs[leg[idx]] for leg in LEG_OUTPUTS])


def _tau_exo(result: RunResult) -> np.ndarray:
    """tau_exo per tick recovered as tau / k where k > 0, held over ticks where both are 0."""
    tau, k = _stack(result, 0), _stack(result, 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        est = np.where(k > 1e-6, tau / k, np.nan).max(axis=0) if k.size else np.zeros(0)
    est = np.where(np.isfinite(est), est, np.nan)
    idx = np.where(np.isfinite(est), np.arange(len(est)), 0)
    np.maximum.accumulate(idx, out=idx)
    held: np.ndarray = np.nan_to_num(est[idx], nan=0.0)
    return held


def variant_rows(spec: ir.Spec, trace: Trace, runs: dict[RunKey, RunResult], variants: Sequence[Variant],
                 params: dict[str, Any] | None = None, settle_ms: float = SETTLE_MS,
                 peak_rates: PeakRateTable | None = None) -> list[VariantRow]:
    """The metric table from the runs of `run_variants`; the bound columns need `peak_rates`."""
    params = params or {}
    rate = trace.rate_hz
    start = min(trace.ticks, int(np.ceil(settle_ms * rate / 1000.0)))
    window = np.zeros(trace.ticks, dtype=bool)
    window[start:] = True
    any_run = runs[PAPER.key]
    # Swing and stance from the reference contact, else from the detector.
    swing, strides = [], 0
    for _, _, col, machine in LEG_OUTPUTS:
        if col in trace.reference:
            contact = contact_mask(trace.reference[col])
        else:
            contact = any_run.states[machine] == any_run.state_names[machine].index("stance")
        swing.append(~contact & window)
        hs, _ = edges(contact)
        strides += int(np.count_nonzero(hs >= start))
    swing_m = np.stack(swing)
    stance_m = ~swing_m & window[None, :]
    tau_paper = _stack(runs[PAPER.key], 0)
    rows: list[VariantRow] = []
    for v in variants:
        res, twin = runs[v.key], runs[v.twin().key]
        tau, k, k_target = _stack(res, 0), _stack(res, 1), _stack(twin, 1)
        exo = _tau_exo(twin)[start:]
        exo_max = float(exo.max()) if len(exo) else 0.0
        exo_rate = float(np.abs(np.diff(exo)).max() * rate) if len(exo) > 1 else 0.0
        up, down = target_steps(k, k_target, start)
        k_max = float(np.abs(k_target[:, start:]).max()) if k_target[:, start:].size else 0.0
        rb, ab = _bound(v.shape, (up * exo_max, down * exo_max), (v.on_ms / 1000.0, v.off_ms / 1000.0), peak_rates)
        if rb is not None:
            rb += k_max * exo_rate  # tau = k * tau_exo: the product rule adds the EMG's own rate
        d_on, d_off = delay_to_90(k, k_target, rate, start)
        rows.append(VariantRow(
            name=v.name, shape=v.shape, on_ms=v.on_ms, off_ms=v.off_ms,
            k_single=v.k_single if v.k_single is not None else _param_value(spec, params, "k_single"),
            peak_rate=peak_rate(tau, rate, start),
            rate_bound=rb,
            peak_accel=peak_accel(tau, rate, start),
            accel_bound=ab if exo_rate == 0.0 else None,
            interference=per_stride(tau, swing_m, rate, strides),
            stance_loss=per_stride(tau_paper - tau, stance_m, rate, strides),
            delay_on_ms=d_on,
            delay_off_ms=d_off,
            interrupted=interrupted_ramps(k, k_target, start),
        ))
    return rows


def rows_as_dicts(rows: Sequence[VariantRow]) -> list[dict[str, Any]]:
    return [asdict(r) for r in rows]


def _num(x: float | None, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def format_variant_table(rows: Sequence[VariantRow]) -> str:
    """The variant table as Markdown."""
    out = [
        "| variant | peak rate Nm/s | bound Nm/s | peak d2 Nm/s^2 | bound d2 | swing-leg torque Nm*s/stride | stance loss Nm*s/stride | 90 % on ms | 90 % off ms | interrupted |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        bound = "step" if r.shape == "none" else _num(r.rate_bound, ".1f")
        out.append(f"| {r.name} | {r.peak_rate:.1f} | {bound} | {r.peak_accel:.0f} | {_num(r.accel_bound, '.0f')} | "
                   f"{r.interference:.3f} | {r.stance_loss:+.3f} | {_num(r.delay_on_ms, '.0f')} | {_num(r.delay_off_ms, '.0f')} | "
                   f"{r.interrupted} |")
    return "\n".join(out)

