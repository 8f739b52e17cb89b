"""`gaitspec demo`: the default spec on the bundled real recordings."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaitspec import ir
from gaitspec.frontend import load_spec
from gaitspec.sim.evaluation.evaluate import evaluate_result
from gaitspec.sim.evaluation.summary import summarize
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
