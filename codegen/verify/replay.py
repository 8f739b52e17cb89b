"""Replaying counterexamples: the trace CSV through the simulator's reader, into the Python
reference model and (when a C compiler is there) the generated C, and checking that the
violation the solver claimed is what they compute."""

from __future__ import annotations

import copy
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .. import ir
from .cex import Witness
from .report import PropertyResult


def load(w: Witness, csv_path: Path | None) -> Any:
    """The witness as a Trace, read back from its CSV by the simulator when there is one."""
    from gaitspec.sim.traces.trace import make_trace

    if csv_path is not None:
        try:
            from gaitspec.sim.traces.tracefile import load_trace
        except ImportError:  # the reader is another module's job; fall back to the columns
            return make_trace(w.spec, w.trace_columns())
        return load_trace(w.spec, csv_path)
    return make_trace(w.spec, w.trace_columns())


def run(w: Witness, csv_path: Path | None, spec: ir.Spec | None = None, use_c: bool = False) -> dict[str, Any]:
    """{'python': RunResult, 'c': RunResult} (C only when asked for and buildable)."""
    from gaitspec.sim.traces.runner import run_python

    sp = spec or w.spec
    trace = load(w, csv_path)
    out = {"python": run_python(sp, trace, dict(w.params))}
    if use_c:
        from gaitspec.sim.native.cbridge import run_c

        out["c"] = run_c(sp, trace, dict(w.params))
    return out


def run_c_or_reason(w: Witness, csv_path: Path) -> tuple[Any, str]:
    """The generated C's run, or why it could not be built or run."""
    try:
        from gaitspec.sim.native.cbridge import run_c

        return run_c(w.spec, load(w, csv_path), dict(w.params)), ""
    except Exception as exc:  # no compiler, no cffi: the Python verdict stands, the gap is said
        return None, f"C not run ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})"


def _invalid(w: Witness, i: ir.Input, k: int) -> bool:
    if w.columns[f"{i.name}_age_ms"][k] > i.fresh_ms:
        return True
    if i.kind is ir.Ty.BOOL:
        return False
    names = [i.name] if i.size is None else [f"{i.name}_{e}" for e in range(i.size)]
    real = np.float32 if w.spec.real == "float32" else np.float64
    lo, hi = real(i.lo or 0.0), real(i.hi or 0.0)
    return any(not (lo <= real(w.columns[n][k]) <= hi) for n in names)


def confirm(r: PropertyResult, runs: dict[str, Any]) -> tuple[bool, str]:
    """Whether every run shows the violation, and what it shows."""
    msgs: list[str] = []
    ok_all = True
    for who, res in runs.items():
        ok, msg = _confirm_one(r, res)
        ok_all &= ok
        msgs.append(f"{who}: {msg}")
    return ok_all, "; ".join(msgs)


def _confirm_one(r: PropertyResult, res: Any) -> tuple[bool, str]:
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
        ok = bool(nonzero and bad)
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


def check(r: PropertyResult, out_dir: Path | None, use_c: bool) -> None:
    """Write the counterexample (if any), replay it and record what the replay showed."""
    w = r.witness
    if w is None or r.verdict != "violated":
        return
    with tempfile.TemporaryDirectory() as tmp:
        base = out_dir if out_dir is not None else Path(tmp)
        fname = r.name.replace(" ", "_").replace(".", "_") + ".csv"
        path, _ = w.write(base / fname)
        if out_dir is not None:
            r.trace = str(path)
        try:
            runs = run(w, path)
        except Exception as exc:  # a replay that cannot run is reported, not hidden
            r.replayed = f"could not replay: {type(exc).__name__}: {exc}"
            r.verdict = "unknown"
            return
        c_note = ""
        if use_c:
            c_run, c_note = run_c_or_reason(w, path)
            if c_run is not None:
                runs["c"] = c_run
        ok, msg = confirm(r, runs)
        if c_note:
            msg += f"; {c_note}"
        if ok and r.prop == "determinism":
            sw = swapped(w.spec, r.data["machine"], r.data["first"], r.data["second"])
            alt = run(w, path, spec=sw)["python"]
            m = next(mm for mm in sw.machines if mm.name == r.data["machine"])
            got = m.states[int(alt.states[m.name][w.ticks - 1])].name
            ok = got == r.data["targets"][1]
            msg += f"; with the two lines swapped it goes to {got}"
        r.replayed = ("confirmed; " if ok else "NOT confirmed; ") + msg
        if not ok:
            # The solver's run does not show the violation in the model: never report it as one.
            r.verdict = "unknown"
            r.detail += "\nthe counterexample did not replay (an over-approximation, e.g. of derived parameters)"

