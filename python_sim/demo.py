"""`gaitspec demo`: the default spec on the bundled real recordings."""

from __future__ import annotations

import textwrap
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gaitspec import ir
from gaitspec.frontend import load_spec
from gaitspec.sim.evaluation.evaluate import evaluate_result
from gaitspec.sim.evaluation.fallback import FaultResult, fallback_report
from gaitspec.sim.evaluation.fallback_plot import STYLES, FallbackRuns, plot_fallback
from gaitspec.sim.evaluation.summary import summarize
from gaitspec.sim.synthetic import SensorFault
from gaitspec.sim.traces.composite import composite_trace
from gaitspec.sim.traces.runner import run_python
from gaitspec.sim.traces.trace import RunResult, Trace
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace
from gaitspec.sim.variants.report import compare_variants, verifier_peak_rates
from gaitspec.specs import bundled

REPORT_RECORD = "gaitpdb_GaCo02_01.csv"


@dataclass(frozen=True)
class Case:
    title: str
    framework: str
    records: tuple[str, ...]


CASES = (
    Case("foot sensors, 8 FSRs per foot (PhysioNet gaitpdb insoles)", "foot_sensors",
         ("gaitpdb_GaCo01_01.csv", "gaitpdb_GaCo02_01.csv", "gaitpdb_GaCo03_01.csv")),
    Case("foot sensors, 2 FSRs per foot (same insoles: heel and first metatarsal head, thresholds relative to the foot's load)",
         "foot_sensors_2",
         ("gaitpdb_GaCo01_01.csv", "gaitpdb_GaCo02_01.csv", "gaitpdb_GaCo03_01.csv")),
    Case("actuators velocity (GaitPrint hip angular velocity)", "actuators_velocity",
         ("gaitprint_healthy_young.csv", "gaitprint_healthy_middle.csv")),
)


def _ref_strikes(trace: Trace, leg: str) -> int:
    c = trace.reference.get(f"contact_{leg}")
    if c is None:
        return 0
    c = np.nan_to_num(c) > 0.5
    return int(np.count_nonzero(c[1:] & ~c[:-1]))


def _accuracy(spec: ir.Spec, trace: Trace, result: RunResult) -> str:
    ev = evaluate_result(spec, trace, result)
    o = ev["overall"]
    return f"{100 * o['f1']:5.1f} {o['error_ms']['mae']:5.1f}"


def case_row(spec: ir.Spec, name: str, trace: Trace, result: RunResult) -> str:
    by = {m.name: m for m in summarize(result)[0]}
    share = {s: 100.0 * f for s, f in by["gait"].share.items()}
    strikes_l, strikes_r = by["leg_l"].entries["stance"], by["leg_r"].entries["stance"]
    tl, tr = result.outputs["tau_l"], result.outputs["tau_r"]
    return (f"  {name:<24} {strikes_l:>3}/{strikes_r:<3} "
            f"{_ref_strikes(trace, 'l'):>3}/{_ref_strikes(trace, 'r'):<3} "
            f"{share['double_stance']:6.1f} {share['single_stance_l']:6.1f} {share['single_stance_r']:6.1f} "
            f"{share['fault'] + share['disabled']:5.1f}   {np.mean(tl):5.2f} {np.max(tl):5.2f}   {np.mean(tr):5.2f} {np.max(tr):5.2f}"
            f"   {_accuracy(spec, trace, result)}")


HEADER = ("  record                   strides  ref      double  sngl L  sngl R  idle    tau_l mean/peak  tau_r mean/peak   F1    MAE\n"
          "                           (L/R)    (L/R)    %       %       %       %       Nm               Nm                %     ms")


def run_demo(out_dir: Path, backend_check: bool = True, report: bool = True,
             overrides: dict[str, str] | None = None) -> int:
    t0 = time.perf_counter()
    spec_path = bundled("carry_assist.yaml")
    spec = load_spec(spec_path, overrides)
    print(f"gaitspec demo: spec {spec.name} ({spec.rate_hz:g} Hz, {spec.real}) on the bundled recordings, whole records:")
    print("PhysioNet gaitpdb GaCo01-03 (3 x 121 s of insole forces), GaitPrint young and middle-aged (2 x 50 s of hips)")
    print("EMG is not in these recordings: it is held at 0.6 of EMG_max (see spec/bindings), so tau_exo = 0.6 K_myo.")
    runs: list[tuple[Case, str, Trace, RunResult]] = []
    traces: dict[str, Trace] = {}  # the insole records serve two frameworks and the report
    for case in CASES:
        print(f"\n{case.title}")
        print(HEADER)
        for rec in case.records:
            if rec not in traces:
                traces[rec] = load_trace(spec, bundled_recording(rec))
            trace = traces[rec]
            result = run_python(spec, trace, {"framework": case.framework})
            runs.append((case, rec, trace, result))
            print(case_row(spec, rec.removesuffix(".csv"), trace, result))
    print("\nstrides: heel strikes detected (ref: in the recording's contact); idle: disabled or fault;")
    print("F1 and MAE: detected heel strikes and toe-offs against the reference contact (docs/evaluation.md)")
    fallback = run_fallback(spec)
    runs.extend(fallback_rows(fallback))
    print(f"figure of the dropout: {plot_fallback(out_dir / 'fallback.png', fallback[0].runs, FALLBACK_WALK)}")
    status = 0
    if backend_check:
        status = cross_check_c(spec, runs)
    if report:
        path = compare_variants(spec, traces[REPORT_RECORD], out_dir / "variants",
                                peak_rates=verifier_peak_rates(), overrides=overrides)
        table = path.read_text(encoding="utf-8").split("\n\nDefinitions")[0]
        print(f"\nTransition-smoothing variants on {REPORT_RECORD} (foot sensors):")
        print("\n".join(table.splitlines()[4:]))
        print(f"\nreport with plots: {path}")
    print(f"\ndone in {time.perf_counter() - t0:.1f} s")
    return status


def cross_check_c(spec: ir.Spec, runs: list[tuple[Case, str, Trace, RunResult]]) -> int:
    """Generate and compile the C, run it on the same traces, compare tick for tick."""
    from gaitspec.sim.native.cbridge import build_c, first_difference, run_c

    model = build_c(spec)
    ticks = 0
    differences = []
    for case, rec, trace, result in runs:
        c_result = run_c(spec, trace, {"framework": case.framework}, model=model)
        ticks += trace.ticks
        if (d := first_difference(spec, result, c_result)) is not None:
            differences.append(f"  {rec} ({case.framework}): first difference at tick {d[0]}: {d[1]}")
    print(f"\ngenerated C (C99, -O2 -ffp-contract=off, {spec.real}) against the Python model: "
          f"{len(runs)} runs, {ticks} ticks:")
    if differences:
        print("\n".join(differences))
        return 1
    print("  identical states and bit-identical outputs on every tick")
    return 0


# ------------------------------------------------------------------ sensor fallback

# A walk with both insoles and hip velocity: the composite of gaitpdb GaCo02's insoles and
# GaitPrint's middle-aged hips (test records of both frameworks), its first FALLBACK_S seconds.
FALLBACK_PAIR = ("gaitpdb_GaCo02_01.csv", "gaitprint_healthy_middle.csv")
FALLBACK_WALK = "composite walk: gaitpdb GaCo02 insoles, GaitPrint middle-aged hip velocity"
FALLBACK_S = 30.0
# The left insole fails mid-walk and comes back: its frames stop (dropout: the last value held,
# its age growing), or it freezes (stuck: every sensor holds what it read, still fresh).
FALLBACK_FAULTS = (SensorFault(at_s=10.0, duration_s=8.0, input="fsr_l", kind="dropout"),
                   SensorFault(at_s=10.0, duration_s=8.0, input="fsr_l", kind="stuck"))


@dataclass(frozen=True)
class FallbackCase:
    fault: SensorFault
    report: FaultResult
    no_fault_max_step_nm: float
    runs: FallbackRuns


def fallback_walk(spec: ir.Spec) -> Trace:
    walk = composite_trace(spec, *FALLBACK_PAIR)
    return walk.slice(0, min(walk.ticks, round(FALLBACK_S * walk.rate_hz) + 1))


def run_fallback_case(spec: ir.Spec, walk: Trace, fault: SensorFault,
                      no_fault: dict[str, RunResult] | None = None) -> FallbackCase:
    """The fallback report of one fault, keeping its three runs for the figure and the C check.

    `no_fault` keeps the run without the fault for the next fault on the same walk.
    """
    runs: dict[str, RunResult] = {}
    traces: dict[str, Trace] = {}
    cache = {} if no_fault is None else no_fault

    def runner(s: ir.Spec, trace: Trace, params: dict[str, Any]) -> RunResult:
        key = "no_fault" if trace is walk else ("auto" if params["framework"] == "auto" else "fault_to_zero")
        if key == "no_fault" and params["framework"] in cache:
            result = cache[params["framework"]]
        else:
            result = run_python(s, trace, params)
        if key == "no_fault":
            cache[params["framework"]] = result
        traces[key], runs[key] = trace, result
        return result

    rep = fallback_report(spec, walk, [fault], runner=runner)
    res = rep.faults[0]
    fr = FallbackRuns(traces["auto"], walk, runs, (res.start_s, res.end_s), fault.input[-1])
    return FallbackCase(fault, res, rep.no_fault_max_step_nm, fr)


FALLBACK_HEADER = ("  fault     switch  return  fault   assist kept %       F1 % during     step Nm\n"
                   "            ms      ms      ms      auto  foot_sensors  auto  no fault  switch  no fault")


def _n(x: float | None, width: int, scale: float = 1.0, fmt: str = ".0f") -> str:
    return f"{'-':>{width}}" if x is None else f"{x * scale:>{width}{fmt}}"


def fallback_row(case: FallbackCase) -> str:
    r = case.report
    leg = next(leg for leg in r.legs if leg.leg == ("left" if case.runs.leg == "l" else "right"))
    during, clean = leg.accuracy["during"], leg.accuracy_no_fault["during"]
    return (f"  {case.fault.kind:<9} {_n(leg.switch_ms, 6)}  {_n(leg.return_ms, 6)}  {r.fault_state_ms:>5.0f}   "
            f"{_n(r.assist_kept, 5, 100, '.1f')} {_n(r.assist_fault_to_zero, 9, 100, '.1f')}     "
            f"{_n(during.f1, 6, 100, '.1f')} {_n(clean.f1, 8, 100, '.1f')}  "
            f"{_n(r.max_step_nm, 6, fmt='.2f')}  {_n(r.max_step_no_fault_nm, 8, fmt='.2f')}")


def run_fallback(spec: ir.Spec) -> list[FallbackCase]:
    """Each fault of FALLBACK_FAULTS on the fallback walk, with its row printed."""
    walk = fallback_walk(spec)
    f = FALLBACK_FAULTS[0]
    print(f"\nsensor fallback (framework auto): the left insole fails at {f.at_s:g} s and comes back at "
          f"{f.at_s + f.duration_s:g} s, on the first {walk.ticks / walk.rate_hz:.0f} s of a walk with both insoles "
          f"and hip velocity,")
    print(textwrap.fill(f"the {walk.source}", 120, initial_indent="  ", subsequent_indent="  "))
    print(FALLBACK_HEADER)
    no_fault: dict[str, RunResult] = {}
    cases = [run_fallback_case(spec, walk, fault, no_fault) for fault in FALLBACK_FAULTS]
    for case in cases:
        print(fallback_row(case))
    print("switch: fault onset to the left leg on the hip encoders (source_l = 1); return: the insole back to "
          "source_l = 0; fault: time in the gait fault state;")
    print("assist kept: tau_l + tau_r over the fault window against the run without the fault, for auto and for "
          "foot_sensors (today's rules: a dropout faults them to zero, a stuck insole goes on on wrong phases);")
    print("F1: the left leg's events during the fault, and the insole's own on the same strides; step: the largest "
          "per-tick torque change near the switches, and without the fault on the same ticks (docs/evaluation.md)")
    return cases


def fallback_rows(cases: list[FallbackCase]) -> list[tuple[Case, str, Trace, RunResult]]:
    """The fallback runs as rows of the C cross-check."""
    out = []
    for i, case in enumerate(cases):
        for key, (label, *_) in STYLES.items():
            if key == "no_fault" and i:
                continue  # the same run as the first fault's
            trace = case.runs.clean if key == "no_fault" else case.runs.trace
            fw = "foot_sensors" if key == "fault_to_zero" else "auto"
            name = f"fallback walk, {case.fault.kind}, {label}"
            out.append((Case(name, fw, (name,)), name, trace, case.runs.runs[key]))
    return out
