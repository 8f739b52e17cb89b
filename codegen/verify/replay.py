"""Replaying counterexamples: the witness CSV through runners the caller gives (the command line
gives the simulator's reader with the Python reference model and, when asked, the generated C),
and checking that the violation the solver claimed is what they compute.

The verifier sits below the simulator: it never imports it. A runner is any callable that reads
the trace CSV it is given, runs the spec over it with the given parameters and returns per-tick
`outputs`, `states` (state indices) and the `violated` invariants, as the simulator's
`RunResult` has them.
"""

from __future__ import annotations

import copy
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Protocol

import numpy as np

from .. import ir
from .cex import ParamValue, Witness
from .report import PropertyResult


class RunOutcome(Protocol):
    """What a runner returns (the simulator's RunResult has these fields)."""

    outputs: dict[str, np.ndarray]
    states: dict[str, np.ndarray]
    violated: list[tuple[int, str]]


# (spec, trace CSV, parameter values) -> the run
Runner = Callable[[ir.Spec, Path, Mapping[str, ParamValue]], RunOutcome]
# Who replays: 'python' first (the reference), then e.g. 'c'. A runner other than the first may
# be unable to run (no compiler): that is said, and the reference's verdict stands.
Runners = Mapping[str, Runner]


def run(w: Witness, csv_path: Path, runners: Runners, spec: ir.Spec | None = None,
        names: Sequence[str] | None = None) -> dict[str, RunOutcome]:
    """{name: run} for the runners named (default: all), each on the witness CSV."""
    sp = spec or w.spec
    return {n: runners[n](sp, csv_path, dict(w.params)) for n in (names or list(runners))}


def run_or_reason(runner: Runner, w: Witness, csv_path: Path) -> tuple[RunOutcome | None, str]:
    """A secondary runner's run, or why it could not run."""
    try:
        return runner(w.spec, csv_path, dict(w.params)), ""
    except Exception as exc:  # no compiler, no cffi: the reference's verdict stands, the gap is said
        first = str(exc).splitlines()[0] if str(exc) else ""
        return None, f"not run ({type(exc).__name__}: {first})"


def _invalid(w: Witness, i: ir.Input, k: int) -> bool:
    if w.columns[f"{i.name}_age_ms"][k] > i.fresh_ms:
        return True
    if i.kind is ir.Ty.BOOL:
        return False
    names = [i.name] if i.size is None else [f"{i.name}_{e}" for e in range(i.size)]
    real = np.float32 if w.spec.real == "float32" else np.float64
    lo, hi = real(i.lo or 0.0), real(i.hi or 0.0)
    return any(not (lo <= real(w.columns[n][k]) <= hi) for n in names)


def confirm(r: PropertyResult, runs: Mapping[str, RunOutcome]) -> tuple[bool, str]:
    """Whether every run shows the violation, and what it shows."""
    msgs: list[str] = []
    ok_all = True
    for who, res in runs.items():
        ok, msg = _confirm_one(r, res)
        ok_all &= ok
        msgs.append(f"{who}: {msg}")
    return ok_all, "; ".join(msgs)


def _confirm_one(r: PropertyResult, res: RunOutcome) -> tuple[bool, str]:
    w = r.witness
    assert w is not None
    spec = w.spec
    last = w.ticks - 1
    if r.prop == "invariant":
        name = r.name.split(" ", 1)[1]
        ticks = [k for k, v in res.violated if v == name]
        return (bool(ticks), f"{name} violated at tick {ticks[0]}" if ticks else f"{name} never violated")
    if r.prop == "fault_safety":
        k = r.data["tick"]
        n = r.data["bound_ticks"]
        nonzero = [o for o in r.data["outputs"] if res.outputs[o][k] != 0.0]
        bad = [i.name for i in spec.inputs if i.name in r.data["inputs"] and all(_invalid(w, i, j) for j in range(k - n, k + 1))]
        vals = ", ".join(f"{o}={res.outputs[o][k]:g}" for o in nonzero)
        ok = bool(nonzero) and bool(bad) and len(bad) == len(r.data["inputs"])  # a source group: all its dead inputs
        return ok, f"at tick {k}, {', '.join(bad) or 'no input'} invalid for {n + 1} ticks and {vals or 'all torque zero'}"
    if r.prop == "determinism":
        m = next(mm for mm in spec.machines if mm.name == r.data["machine"])
        before = m.initial if last == 0 else int(res.states[m.name][last - 1])
        after = int(res.states[m.name][last])
        src = m.state_index(r.data["state"])
        want = m.state_index(r.data["targets"][0])
        ok = before == src and after == want
        return ok, f"tick {last}: {m.states[before].name} -> {m.states[after].name} (declaration order picks {r.data['targets'][0]})"
    if r.prop == "fault_recovery":
        st = int(res.states[r.data["machine"]][last])
        m = next(mm for mm in spec.machines if mm.name == r.data["machine"])
        ok = m.states[st].name == r.data["state"]
        return ok, f"still in {m.states[st].name} after {w.ticks} ticks, the last ones with valid inputs"
    if r.prop == "torque_rate":
        o = r.data["output"]
        y = res.outputs[o]
        rate = float(np.max(np.abs(np.diff(y)))) * spec.rate_hz if len(y) > 1 else 0.0
        ok = rate > r.data["limit"]
        return ok, f"{o} changes by up to {rate:.4g}/s between ticks (limit {r.data['limit']:g}/s)"
    return False, "no replay check for this property"


def swapped(spec: ir.Spec, machine: str, first: int, second: int) -> ir.Spec:
    """The spec with transition `second` tried just before `first` (nothing else reordered)."""
    sp = copy.deepcopy(spec)
    m = next(mm for mm in sp.machines if mm.name == machine)
    for t in m.transitions:
        t.order *= 2
    b = next(t for t in m.transitions if t.order == 2 * second)
    b.order = 2 * first - 1
    sp.source_hash = spec.source_hash + f"-swap-{machine}-{first}-{second}"
    return sp


def check(r: PropertyResult, out_dir: Path | None, runners: Runners) -> None:
    """Write the counterexample (if any), replay it and record what the replay showed.

    The first runner is the reference: a counterexample it does not reproduce is never reported
    as a violation. With no runners the counterexample is written but not replayed, and says so."""
    w = r.witness
    if w is None or r.verdict != "violated":
        return
    with tempfile.TemporaryDirectory() as tmp:
        base = out_dir if out_dir is not None else Path(tmp)
        fname = r.name.replace(" ", "_").replace(".", "_") + ".csv"
        path, _ = w.write(base / fname)
        if out_dir is not None:
            r.trace = str(path)
        if not runners:
            r.replayed = "not replayed (no runner given)"
            return
        reference, *others = list(runners)
        try:
            runs = run(w, path, runners, names=[reference])
        except Exception as exc:  # a replay that cannot run is reported, not hidden
            r.replayed = f"could not replay: {type(exc).__name__}: {exc}"
            r.verdict = "unknown"
            return
        notes: list[str] = []
        for name in others:
            res, why = run_or_reason(runners[name], w, path)
            if res is not None:
                runs[name] = res
            else:
                notes.append(f"{name} {why}")
        ok, msg = confirm(r, runs)
        if notes:
            msg += "; " + "; ".join(notes)
        if ok and r.prop == "determinism":
            sw = swapped(w.spec, r.data["machine"], r.data["first"], r.data["second"])
            alt = run(w, path, runners, spec=sw, names=[reference])[reference]
            m = next(mm for mm in sw.machines if mm.name == r.data["machine"])
            got = m.states[int(alt.states[m.name][w.ticks - 1])].name
            ok = got == r.data["targets"][1]
            msg += f"; with the two lines swapped it goes to {got}"
        r.replayed = ("confirmed; " if ok else "NOT confirmed; ") + msg
        if not ok:
            # The solver's run does not show the violation in the model: never report it as one.
            r.verdict = "unknown"
            r.detail += "\nthe counterexample did not replay (an over-approximation, e.g. of derived parameters)"

