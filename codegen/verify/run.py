"""`verify(spec) -> Report` and the CLI entry `run_verify`: every property, in turn, with a
time budget, then every counterexample written and replayed by the runners the caller gives."""

from __future__ import annotations

import time
from pathlib import Path

from .. import ir
from . import determinism, fault, invariants, rate, reachability, replay
from .engine import Budget
from .replay import Runners
from .report import PropertyResult, Report

PROPERTIES = ("determinism", "reachability", "invariant", "fault_safety", "fault_recovery", "torque_rate")


def verify(
    spec: ir.Spec,
    *,
    depth: int = 8,
    kmax: int = 3,
    budget: Budget | None = None,
    out_dir: Path | None = None,
    runners: Runners | None = None,
    strict: bool = False,
    only: tuple[str, ...] = PROPERTIES,
) -> Report:
    """Check every property of `spec` (see docs/verification.md).

    depth: ticks searched by BMC (reachability, refutation); kmax: largest induction depth;
    out_dir: where counterexample CSVs (and their .params.json) go; runners: what replays each
    counterexample, the reference model first (replay.Runners; none: written, not replayed);
    strict: a bounded (not proved) verdict fails too."""
    b = budget or Budget()
    t0 = time.monotonic()
    deadline = t0 + b.property_s * 8
    results: list[PropertyResult] = []
    if "determinism" in only:
        results += determinism.check_all(spec, depth, b)
    if "reachability" in only:
        results += reachability.check_all(spec, depth, kmax, b, deadline)
    if "invariant" in only:
        results += invariants.check_all(spec, depth, kmax, b, deadline)
    if "fault_safety" in only:
        results.append(fault.check_safety(spec, depth, b, deadline))
    if "fault_recovery" in only:
        results += fault.check_recovery(spec, depth, b, deadline)
    if "torque_rate" in only:
        results += rate.check_all(spec, depth, b, deadline)
    where = out_dir / spec.name if out_dir is not None else None
    for r in results:
        replay.check(r, where, runners or {})
    return Report(spec.name, results, time.monotonic() - t0, strict)


def run_verify(spec: ir.Spec, json_out: bool, out_dir: Path | None = Path("out") / "verify",
               runners: Runners | None = None, strict: bool = False) -> tuple[int, str]:
    """Exit status (0: every property holds, 1: some violated or undecided) and the text or
    JSON to print. Counterexamples go to out_dir/<spec name>/<property>.csv."""
    rep = verify(spec, out_dir=out_dir, runners=runners, strict=strict)
    return rep.status, rep.to_json() if json_out else rep.to_text()
