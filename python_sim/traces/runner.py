"""Run the Python reference model over a whole trace."""

from __future__ import annotations

import importlib.util
import sys
import types
from pathlib import Path
from typing import Any

import numpy as np

from gaitspec import GENERATOR_FORMAT, ir
from gaitspec.backends.python_model import generate_python
from gaitspec.sim.traces.trace import RunResult, Trace

_CACHE: dict[str, types.ModuleType] = {}


def load_model(spec: ir.Spec) -> types.ModuleType:
    """Generate the spec's reference model and import it (cached by spec hash and real type)."""
    key = spec.source_hash + spec.real
    mod = _CACHE.get(key)
    if mod is None:
        source = generate_python(spec, Path(spec.file).name)
        name = f"gaitspec_model_{spec.name}_{spec.source_hash[:12]}"
        mod = types.ModuleType(name)
        mod.__file__ = f"<generated model of {spec.file}>"
        exec(compile(source, mod.__file__, "exec"), mod.__dict__)  # generated code, not user input
        _CACHE[key] = mod
    return mod


def load_model_file(path: str | Path) -> types.ModuleType:
    """Import a committed model module, refusing one generated for another format."""
    spec_ = importlib.util.spec_from_file_location(Path(path).stem, path)
    assert spec_ is not None and spec_.loader is not None
    mod = importlib.util.module_from_spec(spec_)
    sys.modules[spec_.name] = mod
    spec_.loader.exec_module(mod)
    if getattr(mod, "GENERATOR_FORMAT", None) != GENERATOR_FORMAT:
        raise RuntimeError(f"{path} was generated for format {getattr(mod, 'GENERATOR_FORMAT', '?')}, this gaitspec needs {GENERATOR_FORMAT}: regenerate it")
    return mod


def make_params(model: types.ModuleType, params: dict[str, Any] | None) -> Any:
    p = model.Params()
    for k, v in (params or {}).items():
        p.set(k, v)
    return p


def run_python(spec: ir.Spec, trace: Trace, params: dict[str, Any] | None = None,
               model: types.ModuleType | None = None) -> RunResult:
    """Step the reference model once per trace tick."""
    mod = model or load_model(spec)
    p = make_params(mod, params)
    s = mod.State()
    ticks = trace.ticks
    real = np.float32 if spec.real == "float32" else np.float64
    outs = {o.name: np.zeros(ticks) for o in spec.outputs}
    states = {m.name: np.zeros(ticks, dtype=np.int32) for m in spec.machines}
    violated: list[tuple[int, str]] = []
    # Pre-convert to the real type so the model sees exactly what C would receive (no copy when
    # the trace already holds that type: a long trace is read in it).
    vals = {}
    for i in spec.inputs:
        v = trace.values[i.name]
        vals[i.name] = (v != 0) & ~np.isnan(v) if i.kind is ir.Ty.BOOL else np.asarray(v, dtype=real)
    ages = {i.name: trace.ages_ms[i.name] for i in spec.inputs}
    names = [i.name for i in spec.inputs]
    with np.errstate(all="ignore"):
        for k in range(ticks):
            inp: dict[str, Any] = {}
            for n in names:
                inp[n] = vals[n][k]
                inp[n + "_age_ms"] = int(ages[n][k])
            r = mod.step(s, p, inp)
            for o in outs:
                outs[o][k] = r[o]
            for m in states:
                states[m][k] = getattr(s, m)
            for v in r["violated"]:
                violated.append((k, v))
    return RunResult(outs, states, {m.name: tuple(st.name for st in m.states) for m in spec.machines}, violated)
