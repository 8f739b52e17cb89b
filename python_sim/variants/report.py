"""The variant study as a Markdown report with PNG figures and a JSON table: runs the study
(variants.study, the metrics) and draws its figures (variants.plots)."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gaitspec import ir
from gaitspec.sim.evaluation.evaluate import SETTLE_MS, framework_of
from gaitspec.sim.evaluation.gaitstats import contact_mask
from gaitspec.sim.traces.trace import RunResult, Trace
from gaitspec.sim.variants.plots import plot_fig1, plot_overlay, plot_tradeoff, two_strides
from gaitspec.sim.variants.study import (
    PAPER,
    PeakRateTable,
    RunKey,
    Variant,
    VariantRow,
    default_variants,
    format_variant_table,
    rows_as_dicts,
    run_variants,
    variant_rows,
)
from gaitspec.verify.ramp_bounds import peak_rate_factors

DEFINITIONS = f"""\
Definitions (docs/evaluation.md has the details). All metrics start {SETTLE_MS:g} ms into the trace.

- **peak rate**: largest |tau(k) - tau(k-1)| / dt of either leg. **bound**: the analytic peak slope of
  the ramp shape for the largest factor step seen in this run times the largest tau_exo
  (the shapes' peak rates: see the source above), plus k_max times the largest rate of tau_exo; `step`: the
  instant switch has no finite bound (one tick carries the whole step).
- **peak d2**: largest second difference / dt^2; its bound is the shape's peak second derivative (none
  for a linear ramp, whose corners are steps of slope).
- **swing-leg torque**: integral of a leg's torque while its reference contact says swing, summed over
  the legs and divided by the number of leg strides (Nm*s per stride): the interference a user feels.
- **stance loss**: integral over stance of (instant-switch torque minus this variant's torque), per
  leg stride; negative means the variant gives more assistance in stance (k_single 1.0).
- **90 % on / off**: mean time from a new allocation target to 90 % of the step, for rising and falling
  targets (the tick of the change counts 0; a ramp of n ticks reaches 90 % after ceil(0.9 n) - 1).
- **interrupted**: target changes that arrived before the previous ramp had settled. The ramp then
  restarts from where it is: the rate stays within its bound, but the turn-around is a kink, so the
  second derivative can exceed the shape's bound (short double-support phases, spurious detections).
"""


def _pick_ramp(variants: Sequence[Variant]) -> Variant | None:
    """The ramp the Fig. 1 panel shows next to the instant switch: minjerk 100 ms if present."""
    ramps = [v for v in variants if v.shape != "none" and v.k_single is None and v.on_ms == v.off_ms]
    for v in ramps:
        if v.shape == "minjerk" and v.on_ms == 100.0:
            return v
    return ramps[0] if ramps else None


def verifier_peak_rates() -> PeakRateTable:
    """The ramp shapes' peak rates from the verifier's CasADi derivatives."""
    return PeakRateTable(peak_rate_factors(), "gaitspec.verify.ramp_bounds (CasADi)")


def compare_variants(spec: ir.Spec, trace: Trace, out_dir: str | Path, params: dict[str, Any] | None = None, *,
                     peak_rates: PeakRateTable | None, overrides: Mapping[str, str] | None = None,
                     variants: Sequence[Variant] | None = None, progress: bool | None = None) -> Path:
    """Run the variants, write the table, plots and report.md into `out_dir`; returns report.md.

    `params` are run-time parameter values of every variant; `overrides` are the `--set` values
    already applied to `spec` (shown in the report); `peak_rates` gives the bound columns."""
    vs = tuple(variants or default_variants())
    runs = run_variants(spec, trace, vs, params, progress)
    rows = variant_rows(spec, trace, runs, vs, params, peak_rates=peak_rates)
    return write_report(spec, trace, runs, vs, rows, Path(out_dir), params or {},
                        peak_rates=peak_rates, overrides=overrides or {})


def write_report(spec: ir.Spec, trace: Trace, runs: dict[RunKey, RunResult], variants: Sequence[Variant],
                 rows: Sequence[VariantRow], out: Path, params: dict[str, Any], *,
                 peak_rates: PeakRateTable | None = None, overrides: Mapping[str, str] | None = None) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    overrides = dict(overrides or {})
    paper = runs[PAPER.key]
    window = two_strides(trace, paper)
    fw = framework_of(spec, params)
    ramp = _pick_ramp(variants)
    figs: list[tuple[str, str]] = []
    plot_fig1(out / "fig1.png", trace, paper, runs[ramp.key] if ramp else None, ramp.name if ramp else "", fw, window)
    figs.append(("Fig. 1 style: signals, detected phases and torque per leg over two strides", "fig1.png"))
    stance_l = contact_mask(trace.reference["contact_l"]) if "contact_l" in trace.reference else None

    def curves(vs: Sequence[Variant]) -> list[tuple[str, np.ndarray]]:
        return [(v.name, runs[v.key].outputs["tau_l"]) for v in vs]

    sym = [v for v in variants if v.shape != "none" and v.k_single is None and v.on_ms == v.off_ms]
    durations = sorted({v.on_ms for v in sym})
    if sym:
        mid = durations[len(durations) // 2]
        shapes = [v for v in sym if v.on_ms == mid]
        plot_overlay(out / "overlay_shapes.png", trace, curves([PAPER, *shapes]), window,
                     f"ramp shapes at {mid:g} ms", stance_l)
        figs.append((f"Ramp shapes at {mid:g} ms against the instant switch (left leg)", "overlay_shapes.png"))
        shape = ramp.shape if ramp else sym[0].shape
        by_dur = [v for v in sym if v.shape == shape]
        asym = [v for v in variants if v.shape != "none" and v.on_ms != v.off_ms]
        plot_overlay(out / "overlay_durations.png", trace, curves([PAPER, *by_dur, *asym]), window,
                     f"{shape} ramp durations and asymmetric on/off", stance_l)
        figs.append((f"{shape} at each duration, and asymmetric on/off ramps (left leg)", "overlay_durations.png"))
    ks = [v for v in variants if v.k_single is not None]
    if ks:
        plot_overlay(out / "overlay_k_single.png", trace, curves([PAPER, *ks]), window,
                     "single-stance factor: paper's value against k_single variants", stance_l)
        figs.append(("Single-stance factor variants (left leg)", "overlay_k_single.png"))
    plot_tradeoff(out / "tradeoff.png", rows)
    figs.append(("Peak torque rate against stance assistance lost and against swing-leg torque", "tradeoff.png"))

    (out / "variants.json").write_text(json.dumps({
        "spec": spec.name, "trace": trace.source, "framework": fw, "set": overrides, "params": params,
        "rows": rows_as_dicts(rows)}, indent=1), encoding="utf-8")
    bounds = (f"from {peak_rates.source}" if peak_rates is not None
              else "none given, so the bound columns are empty")
    shown = [f"--set {k}={v}" for k, v in overrides.items()] + [f"{k}={v}" for k, v in params.items()]
    lines = [
        f"# Transition-smoothing variants: {spec.name} on {trace.source or 'a trace'}",
        "",
        f"{trace.ticks / trace.rate_hz:.1f} s at {trace.rate_hz:g} Hz; framework {fw}; parameter overrides: {', '.join(shown) or 'none'}.",
        f"Each variant ran on the same trace; detection is the same for all of them. Analytic bounds: {bounds}.",
        "",
        format_variant_table(rows),
        "",
        DEFINITIONS,
        "## Figures",
        "",
    ]
    for caption, name in figs:
        lines += [f"### {caption}", "", f"![{caption}]({name})", ""]
    report = out / "report.md"
    report.write_text("\n".join(lines), encoding="utf-8")
    return report
