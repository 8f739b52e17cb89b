"""Ticks per second: the compiled C, the Python reference model, and the same gait logic written
for three Python state-machine libraries, in this process, on the same bundled recording.

- C batch: the generated step compiled with the cffi bridge's driver, one cffi call stepping the
  whole recording (inputs already in its arrays), the best of several calls; also `run_c` whole
  (array preparation and result collection included).
- Python model: the generated reference model's `step` over the recording's ticks (inputs
  prepared before the clock starts, as numpy values of the model's real type), float32 and
  float64; also `run_python` whole, as `gaitspec simulate` runs it.
- Peers (bench/peers/): the default spec's foot-sensors framework (legs, gait, allocation) in
  plain Python, `transitions`, `python-statemachine` and `sismic`, each given the same ticks as
  Python values. Each port must first give the float64 reference model's states and torques at
  every tick of the recording and of a synthetic walk with stops, sensor faults and the enable
  released (a port that disagrees is not timed).

Times are the CPU time of the measuring thread (time.thread_time: a shared machine's other work
does not count, its cache and memory contention still does), garbage collector off, the best of
the repetitions.

    python -m bench.throughput [--quick]
"""

from __future__ import annotations

import dataclasses
import functools
import gc
import sys
import time
import types
from collections.abc import Callable
from typing import Any

import numpy as np

from gaitspec import ir
from gaitspec.frontend import load_spec
from gaitspec.sim.native.cbridge import CModel, build_c, run_c, trace_arrays
from gaitspec.sim.synthetic import Enable, GaitParams, SensorFault, Stop, synthetic_trace
from gaitspec.sim.traces.runner import load_model, run_python
from gaitspec.sim.traces.trace import Trace
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace
from gaitspec.specs import bundled

from .figures import Figure, at_least, not_measured
from .peers.gait_logic import Consts, GaitPort

RECORDING = "gaitpdb_GaCo01_01.csv"
QUICK_TICKS = 400
C_TARGET = 20e6
MODEL_TARGET = 100_000.0


def _best(fn: Callable[[], object], reps: int) -> float:
    """The least CPU time of this thread over `reps` calls, with the garbage collector off."""
    best = float("inf")
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for _ in range(reps):
            t0 = time.thread_time()
            fn()
            best = min(best, time.thread_time() - t0)
    finally:
        if gc_was:
            gc.enable()
    return best


# ------------------------------------------------------------------ the compiled C


def _c_batch(spec: ir.Spec, trace: Trace, model: CModel, reps: int) -> float:
    """Seconds of one cffi call stepping the whole trace (the driver run_c calls per chunk)."""
    values, ages = trace_arrays(spec, trace)
    n = trace.ticks
    real = "float" if spec.real == "float32" else "double"
    ffi = model.ffi
    ctx = np.zeros(-(-int(getattr(model.lib, f"{spec.name}_run_ctx_size")()) // 8), np.uint64)
    outs = np.zeros((n, len(spec.outputs)), values.dtype)
    states = np.zeros((n, len(spec.machines)), np.uint8)
    violated = np.zeros((n, max(-(-len(spec.invariants) // 32), 1)), np.uint32)
    ids, pvals = np.zeros(1, np.int32), np.zeros(1, np.float64)
    run = model.run_trace_fn()
    args = (ffi.from_buffer("uint64_t[]", ctx, require_writable=True), 1, n, ffi.from_buffer("int32_t[]", ids),
            ffi.from_buffer("double[]", pvals), 0, ffi.from_buffer(f"{real}[]", values),
            ffi.from_buffer("uint32_t[]", ages), ffi.from_buffer(f"{real}[]", outs, require_writable=True),
            ffi.from_buffer("uint8_t[]", states, require_writable=True),
            ffi.from_buffer("uint32_t[]", violated, require_writable=True))
    return _best(lambda: run(*args), reps)


# ------------------------------------------------------------------ the reference model and the ports


def model_rows(spec: ir.Spec, trace: Trace) -> list[dict[str, Any]]:
    """Each tick's inputs as the generated model's step takes them (as run_python builds them)."""
    real = np.float32 if spec.real == "float32" else np.float64
    cols = {i.name: ((trace.values[i.name] != 0) & ~np.isnan(trace.values[i.name]) if i.kind is ir.Ty.BOOL
                     else np.asarray(trace.values[i.name], dtype=real)) for i in spec.inputs}
    return [{**{n: c[k] for n, c in cols.items()}, **{f"{i.name}_age_ms": int(trace.ages_ms[i.name][k]) for i in spec.inputs}}
            for k in range(trace.ticks)]


def port_rows(spec: ir.Spec, trace: Trace) -> list[dict[str, Any]]:
    """The same ticks as plain Python values (tuples of floats for the insoles)."""
    rows: list[dict[str, Any]] = []
    for k in range(trace.ticks):
        row: dict[str, Any] = {}
        for i in spec.inputs:
            v = trace.values[i.name][k]
            row[i.name] = tuple(float(x) for x in v) if i.size else float(v)
            row[f"{i.name}_age_ms"] = int(trace.ages_ms[i.name][k])
        row["enable"] = bool(row["enable"] == row["enable"] and row["enable"] != 0)  # NaN: false, as the model reads it
        rows.append(row)
    return rows


def _model_loop(mod: types.ModuleType, rows: list[dict[str, Any]]) -> Callable[[], object]:
    def loop() -> None:
        p, s = mod.Params(), mod.State()
        step = mod.step
        with np.errstate(all="ignore"):
            for inp in rows:
                step(s, p, inp)
    return loop


def _port_loop(make: Callable[[], GaitPort], rows: list[dict[str, Any]]) -> Callable[[], object]:
    def loop() -> None:
        step = make().step
        for r in rows:
            step(r)
    return loop


def check_port(port: GaitPort, spec: ir.Spec, trace: Trace, reference: Any) -> str:
    """'' when the port gives the reference run's states and torques at every tick, else the first difference."""
    names = {m.name: [st.name for st in m.states] for m in spec.machines}
    for k, row in enumerate(port_rows(spec, trace)):
        got = port.step(row)
        want = tuple(names[m][int(reference.states[m][k])] for m in ("leg_l", "leg_r", "gait"))
        torque = (float(reference.outputs["tau_l"][k]), float(reference.outputs["tau_r"][k]))
        if got[:3] != want or got[3:] != torque:
            return f"tick {k}: {got} where the reference model gives {want + torque}"
    return ""


def _numpy_costs(rows: list[dict[str, Any]]) -> tuple[float, float, float]:
    """What the model's numpy use costs, measured: (us a tick of its two insole range checks as
    it writes them, ns of a numpy float64 scalar add-multiply, ns of the same on Python floats)."""

    def checks() -> None:  # as the generated model writes them (codegen/backends/python_model.py)
        for r in rows:
            for name in ("fsr_l", "fsr_r"):
                a = np.asarray(r[name], dtype=np.float64)
                all(0.0 <= x <= 3000.0 for x in a.tolist())

    def arith(x: Any, y: Any) -> Callable[[], object]:
        def loop() -> None:
            z = x
            for _ in range(20_000):
                z = z * y + x
        return loop

    per_tick = _best(checks, 2) / len(rows) * 1e6
    np_ns = _best(arith(np.float64(0.5), np.float64(0.25)), 3) / 40_000 * 1e9
    py_ns = _best(arith(0.5, 0.25), 3) / 40_000 * 1e9
    return per_tick, np_ns, py_ns


def _faulty_walk(spec: ir.Spec) -> Trace:
    """A synthetic walk through every gait state: a stop, stale and NaN insoles, enable released."""
    events = (Stop(8.0, 3.0), SensorFault(14.0, 0.3, "fsr_l", "dropout"), Enable(15.0, False), Enable(15.5, True),
              SensorFault(20.0, 0.2, "fsr_r", "nan", element=2), SensorFault(24.0, 0.2, "emg", "spike"),
              Enable(25.0, False), Enable(26.0, True))
    return synthetic_trace(spec, GaitParams(duration_s=30.0, events=events), seed=1)


def _ports() -> list[tuple[str, str, Callable[[Consts], GaitPort]]]:
    """(key, label, constructor) of every port whose library is installed (the `bench` extra)."""
    from .peers.plain import PlainPort

    out: list[tuple[str, str, Callable[[Consts], GaitPort]]] = [("plain_python", "plain Python, hand-written", PlainPort)]
    for key, module, cls in (("transitions", "with_transitions", "TransitionsPort"),
                             ("python_statemachine", "with_statemachine", "StatemachinePort"),
                             ("sismic", "with_sismic", "SismicPort")):
        try:
            mod = __import__(f"{__package__}.peers.{module}", fromlist=[cls])
        except ImportError as exc:
            out.append((key, f"{key} not installed ({exc.name}): pip install -e '.[bench]'", _missing))
            continue
        port = getattr(mod, cls)
        out.append((key, port.name, port))
    return out


def _missing(c: Consts) -> GaitPort:
    raise ImportError("not installed")


def figures(quick: bool) -> list[Figure]:
    spec = load_spec(bundled("carry_assist.yaml"))
    spec64 = dataclasses.replace(spec, real="float64")
    trace = load_trace(spec, bundled_recording(RECORDING))
    if quick:
        trace = trace.slice(0, QUICK_TICKS)
    n = trace.ticks
    reps = 3 if quick else 20
    where = f"{RECORDING.removesuffix('.csv')}, {n} ticks" + (" (--quick: the first ticks only)" if quick else "")
    figs: list[Figure] = []

    # the compiled C
    models = {s.real: build_c(s) for s in (spec, spec64)}
    rates: dict[str, float] = {}
    for s in (spec, spec64):
        rates[f"c.{s.real}"] = n / _c_batch(s, trace, models[s.real], reps * 5)
    c32 = rates["c.float32"]
    short = "" if c32 >= C_TARGET else (f"; {C_TARGET / c32:.2f}x short: a tick is the step (its instructions: step.* "
                                        "figures) plus the driver's copy of inputs and outputs and the invariant monitor")
    figs.append(Figure("throughput.c_batch.float32.ticks_per_s", "C batch, float32: one cffi call over the recording",
                       c32, "ticks/s", f">= {C_TARGET / 1e6:.0f} M ticks/s", at_least(c32, C_TARGET),
                       f"{1e9 / c32:.0f} ns a tick; {where}{short}"))
    figs.append(Figure("throughput.c_batch.float64.ticks_per_s", "C batch, float64", rates["c.float64"], "ticks/s",
                       note=f"{1e9 / rates['c.float64']:.0f} ns a tick"))
    whole = n / _best(lambda: run_c(spec, trace, None, models["float32"]), max(reps, 3))
    figs.append(Figure("throughput.run_c.float32.ticks_per_s", "run_c whole (arrays in and out included), float32",
                       whole, "ticks/s", note="what gaitspec simulate --backend c costs a tick"))

    # the generated reference model
    rows = {s.real: model_rows(s, trace) for s in (spec, spec64)}
    for s in (spec, spec64):
        mod = load_model(s)
        rates[f"model.{s.real}"] = n / _best(_model_loop(mod, rows[s.real]), 2 if quick else 3)
    m64 = rates["model.float64"]
    peer_rows = port_rows(spec, trace)
    consts = Consts.of(spec)
    ports = _ports()  # the libraries are imported here, before any clock runs
    plain_rate = n / _best(_port_loop(lambda: ports[0][2](consts), peer_rows), 2 if quick else 3)
    check_us, np_ns, py_ns = _numpy_costs(rows["float64"])
    reason = (f"{1e6 / m64:.1f} us a tick against {1e6 / plain_rate:.1f} us for the plain-Python port of the "
              f"foot-sensors logic alone: the model computes every framework's signals and the ramps each tick, on "
              f"numpy scalars ({np_ns:.0f} ns an arithmetic operation against {py_ns:.0f} ns on Python floats), and its "
              f"two insole arrays' conversion and range checks take {check_us:.1f} us")
    figs.append(Figure("throughput.python_model.float64.ticks_per_s", "Python reference model, float64: step() per tick",
                       m64, "ticks/s", f">= {MODEL_TARGET:,.0f} ticks/s", at_least(m64, MODEL_TARGET),
                       f"{1e6 / m64:.1f} us a tick" if m64 >= MODEL_TARGET else reason))
    figs.append(Figure("throughput.python_model.float32.ticks_per_s", "Python reference model, float32", rates["model.float32"],
                       "ticks/s", note=f"{1e6 / rates['model.float32']:.1f} us a tick (numpy float32 scalars)"))
    if not quick:
        t_run = _best(lambda: run_python(spec64, trace), 1)
        figs.append(Figure("throughput.run_python.float64.ticks_per_s", "run_python whole (as gaitspec simulate), float64",
                           n / t_run, "ticks/s", note="inputs converted and results collected per tick"))
    else:
        figs.append(not_measured("throughput.run_python.float64.ticks_per_s", "run_python whole, float64", "ticks/s",
                                 "skipped in --quick"))

    # the ports, checked first on the recording and on a synthetic walk with faults
    walk = _faulty_walk(spec)
    if quick:  # the dropout of the left insole, then the enable released and pressed again
        walk = walk.slice(1380, 1580)
    checks = [(name, tr, run_python(spec64, tr)) for name, tr in (("recording", trace), ("faulty walk", walk))]
    for key, label, make in ports:
        k = f"throughput.peer.{key}"
        try:
            problems = [f"{name}: {bad}" for name, tr, ref in checks if (bad := check_port(make(consts), spec, tr, ref))]
        except ImportError:
            figs += [not_measured(f"{k}.ticks_per_s", key, "ticks/s", label),
                     not_measured(f"{k}.model_speedup", f"model float64 / {key}", "x", label)]
            continue
        if problems:
            why = "not timed: the port disagrees with the reference model, " + "; ".join(problems)
            figs += [not_measured(f"{k}.ticks_per_s", label, "ticks/s", why),
                     not_measured(f"{k}.model_speedup", f"model float64 / {label}", "x", why)]
            continue
        rate = plain_rate if key == "plain_python" else n / _best(_port_loop(functools.partial(make, consts), peer_rows), 1)
        figs.append(Figure(f"{k}.ticks_per_s", f"{label}: the same gait logic", rate, "ticks/s",
                           note=f"{1e6 / rate:.1f} us a tick; same states and torques as the model on {n + walk.ticks} ticks"))
        target = "> 1 (faster per tick)" if key == "transitions" else ""
        figs.append(Figure(f"{k}.model_speedup", f"Python model float64 / {label}, ticks/s", m64 / rate, "x", target,
                           at_least(m64 / rate, 1.0 + 1e-12) if target else None))
    figs.append(Figure("throughput.c_vs_python_model", "C batch / Python model, float32", c32 / rates["model.float32"], "x"))
    return figs


def main(argv: list[str] | None = None) -> int:
    from .figures import module_main

    return module_main(figures, __doc__ or "", argv)


if __name__ == "__main__":
    sys.exit(main())
