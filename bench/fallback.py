"""Sensor fallback campaign: insole faults of every kind at random times, on synthetic walks and
on the composite recordings (real insoles with real hip velocity, python_sim/traces/composite.py).

    python -m gaitspec.bench.fallback [--spec SPEC] [--set NAME=VALUE ...] [--walks N] [--seed S]
                                      [--backend c|python] [--json]

Each case is one insole fault on one leg, injected alone into a trace, measured by
`gaitspec.sim.evaluation.fallback.fallback_report` twice: without ramps (`ramp=none`) and with
`ramp=minjerk ramp_on_ms=100 ramp_off_ms=100`. Fault kinds:

* dropout (the insole goes silent: stale after its fresh_ms), nan (one sensor reads NaN),
  spike (one sensor reads twice the top of its range): invalid inputs;
* stuck_loaded (the whole insole frozen at what it read in mid-stance), stuck_unloaded (frozen
  in mid-swing), zero (a torn lead: the whole insole reads 0): valid readings that no longer
  move, found by the spec's stuck detection (stuck_tol, stuck_ms, moving_ms).

Synthetic walks: `--walks` walks of 60 s (seeds from `--seed`) carrying 10 kg (EMG about 0.35
of its maximum, so that the torque is a few newton-metres), each kind on each leg once per
walk, 8 s long, starting at a random time in [8, 44] s. Composites: the three bundled gaitpdb
walks with GaitPrint hips, each kind on each leg once, 8 s long, at a random time in
[10, 100] s. The figures of each kind are aggregated: median and worst (the largest time or
step, the smallest F1 or share of assistance). The faulted leg's figures are the ones shown.

A second table checks the composites: the hip-only rules (framework actuators_velocity) on
each, scored against the gaitpdb contact, beside the same rules on the GaitPrint walk itself.

The C build of the spec runs the cases (bit-exact with the Python model, tests/test_c_differential.py);
`--backend python` runs the model instead (minutes).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitspec import ir
from gaitspec.errors import SpecError, SpecErrors, UsageError
from gaitspec.frontend import load_spec, parse_overrides
from gaitspec.sim.evaluation.evaluate import evaluate_result, pool_blocks
from gaitspec.sim.evaluation.fallback import FallbackReport, Runner, fallback_report
from gaitspec.sim.synthetic import GaitParams, SensorFault, synthetic_trace
from gaitspec.sim.traces.composite import PAIRS, composite_trace
from gaitspec.sim.traces.runner import run_python
from gaitspec.sim.traces.trace import Trace
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace
from gaitspec.specs import bundled

KINDS = ("dropout", "nan", "spike", "stuck_loaded", "stuck_unloaded", "zero")
RAMPS: dict[str, dict[str, Any]] = {"none": {"ramp": "none"},
                                    "minjerk": {"ramp": "minjerk", "ramp_on_ms": 100.0, "ramp_off_ms": 100.0}}
FAULT_S = 8.0
WALK_S = 60.0


@dataclass(frozen=True)
class Case:
    source: str  # synthetic, composite
    trace: str
    kind: str
    leg: str  # l, r
    fault: SensorFault
    reports: dict[str, FallbackReport]  # ramp setting -> report


def fault_of(kind: str, leg: str, at_s: float, trace: Trace, rng: np.random.Generator) -> SensorFault:
    """The fault of a campaign kind on one insole, starting at or just after `at_s`."""
    name = f"fsr_{leg}"
    if kind in ("stuck_loaded", "stuck_unloaded"):
        # Move the onset to the middle of the next stance (loaded) or swing (unloaded) of that leg.
        contact = np.nan_to_num(trace.reference[f"contact_{leg}"]) > 0.5
        want = kind == "stuck_loaded"
        k = int(np.searchsorted(trace.time_s, at_s))
        runs = np.flatnonzero(np.diff(np.concatenate([[0], (contact == want).astype(np.int8), [0]])))
        starts, ends = runs[0::2], runs[1::2]
        i = int(np.searchsorted(starts, k))
        i = min(i, len(starts) - 1)
        mid = (starts[i] + ends[i]) // 2
        return SensorFault(float(trace.time_s[mid]), FAULT_S, name, "stuck")
    element = int(rng.integers(0, 8))
    if kind == "dropout":
        return SensorFault(at_s, FAULT_S, name, "dropout")
    if kind in ("nan", "spike"):
        return SensorFault(at_s, FAULT_S, name, kind, element=element)  # type: ignore[arg-type]
    return SensorFault(at_s, FAULT_S, name, "zero")


def run_case(spec: ir.Spec, source: str, trace: Trace, kind: str, leg: str, at_s: float,
             rng: np.random.Generator, base: dict[str, Any], runner: Runner) -> Case:
    f = fault_of(kind, leg, at_s, trace, rng)
    reports = {name: fallback_report(spec, trace, [f], {**base, **ramp}, runner=runner) for name, ramp in RAMPS.items()}
    return Case(source, trace.source, kind, leg, f, reports)


def campaign(spec: ir.Spec, walks: int, seed: int, base: dict[str, Any], runner: Runner,
             progress: Callable[[str], None] | None = None) -> list[Case]:
    rng = np.random.default_rng(seed)
    cases: list[Case] = []
    for w in range(walks):
        tr = synthetic_trace(spec, GaitParams(duration_s=WALK_S, load_kg=10.0), seed=seed + w)
        for kind in KINDS:
            for leg in ("l", "r"):
                cases.append(run_case(spec, "synthetic", tr, kind, leg, float(rng.uniform(8.0, 44.0)), rng, base, runner))
        if progress:
            progress(f"synthetic walk {w + 1}/{walks}: {len(cases)} cases")
    for insoles, hips in PAIRS:
        tr = composite_trace(spec, insoles, hips)
        for kind in KINDS:
            for leg in ("l", "r"):
                cases.append(run_case(spec, "composite", tr, kind, leg, float(rng.uniform(10.0, 100.0)), rng, base, runner))
        if progress:
            progress(f"composite {insoles} + {hips}: {len(cases)} cases")
    return cases


def _leg(case: Case, ramp: str = "none") -> Any:
    r = case.reports[ramp].faults[0]
    return r, next(x for x in r.legs if x.leg == ("left" if case.leg == "l" else "right"))


def _agg(xs: Sequence[float | None], worst: str) -> tuple[float | None, float | None, int]:
    """Median and worst of the values given, and how many were None (not measured / did not happen)."""
    vals = [x for x in xs if x is not None]
    missing = len(xs) - len(vals)
    if not vals:
        return None, None, missing
    return statistics.median(vals), (max(vals) if worst == "max" else min(vals)), missing


def rows(cases: list[Case]) -> list[dict[str, Any]]:
    """One row per source and kind: the aggregated figures (JSON-ready)."""
    out = []
    for source in ("synthetic", "composite"):
        for kind in KINDS:
            cs = [c for c in cases if c.source == source and c.kind == kind]
            if not cs:
                continue
            fr = [_leg(c) for c in cs]
            frm = [_leg(c, "minjerk") for c in cs]
            row: dict[str, Any] = {"source": source, "kind": kind, "cases": len(cs)}
            row["switch_ms"] = _agg([leg.switch_ms for _, leg in fr], "max")
            row["return_ms"] = _agg([leg.return_ms for _, leg in fr], "max")
            row["f1_during"] = _agg([leg.accuracy["during"].f1 for _, leg in fr], "min")
            row["f1_during_fault_to_zero"] = _agg([leg.accuracy_fault_to_zero["during"].f1 for _, leg in fr], "max")
            row["f1_hips"] = _agg([leg.accuracy["hips"].f1 for _, leg in fr], "min")
            row["f1_hips_no_fault"] = _agg([leg.accuracy_no_fault["hips"].f1 for _, leg in fr], "min")
            row["timing_hips_mean_ms"] = _agg([leg.accuracy["hips"].mean_ms for _, leg in fr], "max")
            row["timing_hips_sd_ms"] = _agg([leg.accuracy["hips"].sd_ms for _, leg in fr], "max")
            row["timing_hips_no_fault_mean_ms"] = _agg([leg.accuracy_no_fault["hips"].mean_ms for _, leg in fr], "max")
            row["f1_after"] = _agg([leg.accuracy["after"].f1 for _, leg in fr], "min")
            row["assist_kept"] = _agg([r.assist_kept for r, _ in fr], "min")
            row["assist_fault_to_zero"] = _agg([r.assist_fault_to_zero for r, _ in fr], "max")
            row["assist_fault_to_zero_after"] = _agg([r.assist_fault_to_zero_after for r, _ in fr], "max")
            row["fault_state_ms_auto"] = _agg([r.fault_state_ms for r, _ in fr], "max")
            row["step_nm_none"] = _agg([r.max_step_nm for r, _ in fr], "max")
            row["same_ticks_step_nm_none"] = _agg([r.max_step_no_fault_nm for r, _ in fr], "max")
            row["no_fault_step_nm_none"] = _agg([c.reports["none"].no_fault_max_step_nm for c in cs], "max")
            row["step_nm_minjerk"] = _agg([r.max_step_nm for r, _ in frm], "max")
            row["same_ticks_step_nm_minjerk"] = _agg([r.max_step_no_fault_nm for r, _ in frm], "max")
            row["no_fault_step_nm_minjerk"] = _agg([c.reports["minjerk"].no_fault_max_step_nm for c in cs], "max")
            out.append(row)
    return out


def _f(a: tuple[float | None, float | None, int], fmt: str = ".0f", scale: float = 1.0) -> str:
    med, worst, missing = a
    if med is None:
        return "-"
    assert worst is not None
    text = f"{format(med * scale, fmt)} / {format(worst * scale, fmt)}"
    return text + (f" ({missing} none)" if missing else "")


def format_rows(rs: list[dict[str, Any]]) -> str:
    """Two Markdown tables: switching and accuracy; assistance and torque steps."""
    def table(head: str, cells: Callable[[dict[str, Any]], list[str]]) -> list[str]:
        out = [head, "|" + "---|" * (head.count("|") - 1)]
        out += ["| " + " | ".join([r["source"], r["kind"], str(r["cases"]), *cells(r)]) + " |" for r in rs]
        return out

    first = table("| source | kind | cases | switch ms | return ms | F1 % during: auto | foot_sensors | "
                  "F1 % on the hips | insole, same ticks | timing on the hips ms | insole |",
                  lambda r: [_f(r["switch_ms"]), _f(r["return_ms"]), _f(r["f1_during"], scale=100),
                             _f(r["f1_during_fault_to_zero"], scale=100), _f(r["f1_hips"], scale=100),
                             _f(r["f1_hips_no_fault"], scale=100), _f(r["timing_hips_mean_ms"], "+.0f"),
                             _f(r["timing_hips_no_fault_mean_ms"], "+.0f")])
    second = table("| source | kind | cases | assist kept % | fault-to-zero %: window | after | fault state ms (auto) | "
                   "step Nm, no ramp: switch | no fault, same ticks | whole run | minjerk: switch | same ticks | whole run |",
                   lambda r: [_f(r["assist_kept"], scale=100), _f(r["assist_fault_to_zero"], scale=100),
                              _f(r["assist_fault_to_zero_after"], scale=100), _f(r["fault_state_ms_auto"]),
                              _f(r["step_nm_none"], ".2f"), _f(r["same_ticks_step_nm_none"], ".2f"),
                              _f(r["no_fault_step_nm_none"], ".2f"), _f(r["step_nm_minjerk"], ".2f"),
                              _f(r["same_ticks_step_nm_minjerk"], ".2f"), _f(r["no_fault_step_nm_minjerk"], ".2f")])
    return "\n".join([*first, "", *second])


def composite_check(spec: ir.Spec, runner: Runner) -> list[dict[str, Any]]:
    """The hip-only rules (framework actuators_velocity) on each composite, scored against the
    gaitpdb contact, beside the same rules on the GaitPrint walk the hips came from, scored
    against its own contact: how much the stride mapping costs the hip events."""
    av = {"framework": "actuators_velocity"}
    out = []
    for insoles, hips in PAIRS:
        comp = composite_trace(spec, insoles, hips)
        own = load_trace(spec, bundled_recording(hips), warn=lambda _m: None)
        row: dict[str, Any] = {"insoles": insoles, "hips": hips}
        for name, tr in (("composite", comp), ("gaitprint", own)):
            ev = evaluate_result(spec, tr, runner(spec, tr, av), av)
            legs = ev["legs"]
            row[name] = {"f1": ev["overall"]["f1"], "mae_ms": ev["overall"]["error_ms"]["mae"],
                         "heel_strike_mean_ms": pool_blocks([legs[s]["heel_strike"] for s in ("left", "right")])["error_ms"]["mean"],
                         "toe_off_mean_ms": pool_blocks([legs[s]["toe_off"] for s in ("left", "right")])["error_ms"]["mean"],
                         "events": ev["overall"]["reference"]}
        out.append(row)
    return out


def format_check(rs: list[dict[str, Any]]) -> str:
    lines = ["| insoles | hips | events | F1 % | heel strike mean ms | toe-off mean ms | MAE ms | "
             "GaitPrint itself: events | F1 % | heel strike | toe-off | MAE |", "|" + "---|" * 12]
    for r in rs:
        c, g = r["composite"], r["gaitprint"]
        lines.append(f"| {r['insoles'].removesuffix('.csv')} | {r['hips'].removesuffix('.csv')} | {c['events']} | "
                     f"{100 * c['f1']:.1f} | {c['heel_strike_mean_ms']:+.1f} | {c['toe_off_mean_ms']:+.1f} | {c['mae_ms']:.1f} | "
                     f"{g['events']} | {100 * g['f1']:.1f} | {g['heel_strike_mean_ms']:+.1f} | {g['toe_off_mean_ms']:+.1f} | "
                     f"{g['mae_ms']:.1f} |")
    return "\n".join(lines)


def _runner(spec: ir.Spec, backend: str) -> Runner:
    if backend == "python":
        return lambda s, t, p: run_python(s, t, p)
    from gaitspec.sim.native.cbridge import build_c, run_c

    model = build_c(spec)
    return lambda s, t, p: run_c(s, t, p, model=model)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default=str(bundled("carry_assist.yaml")))
    ap.add_argument("--set", action="append", metavar="NAME=VALUE", default=[])
    ap.add_argument("--walks", type=int, default=5, help="synthetic walks (default: 5)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--backend", choices=["c", "python"], default="c")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON instead")
    args = ap.parse_args()
    t0 = time.perf_counter()
    try:
        spec = load_spec(args.spec, parse_overrides(args.set))
        runner = _runner(spec, args.backend)
        cases = campaign(spec, args.walks, args.seed, {}, runner, progress=lambda m: print(m, file=sys.stderr))
    except (SpecError, SpecErrors) as exc:
        print(exc.render(), file=sys.stderr)
        return 2
    except UsageError as exc:  # a spec without the fallback (framework auto, source outputs)
        print(exc, file=sys.stderr)
        return 2
    rs = rows(cases)
    check = composite_check(spec, runner)
    if args.json:
        print(json.dumps({"cases": rs, "composite_check": check}, indent=2))
    else:
        p = spec.params
        defaults = ", ".join(f"{q.name}={q.default:g}" for q in p if q.name in ("stuck_tol", "stuck_ms", "moving_ms", "return_ms"))
        print(f"sensor fallback of {spec.name} ({defaults}); {len(cases)} cases, each median / worst, "
              f"faults {FAULT_S:g} s long, the faulted leg's figures\n")
        print(format_rows(rs))
        print("\nthe composites: hip-only detection (framework actuators_velocity) against the gaitpdb contact, "
              "beside GaitPrint's own walk against its contact (ms: detected minus reference)\n")
        print(format_check(check))
        print(f"\n{time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
