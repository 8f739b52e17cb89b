"""The generated C behaves exactly as the Python reference model (float32 and float64).

For the default spec and for randomly generated specs, random parameters and input traces
(walking-like waves, boundary values, NaN, infinities, stale inputs, abrupt changes) are run
through both; the state sequence, every output bit pattern (NaN canonicalised) and the violated
invariants must agree at every tick. Random specs are compiled in batches (a pool drawn once per
session and real type, a few compiler runs in all) so that examples cost no compiler run.

The default spec also runs its sensor fallback (framework auto) on walks with insole faults of
every kind (stale, NaN, out of range, stuck, zero) and hip faults (tests/fallback_strategies.py),
and a count over those strategies' examples shows each situation of the fallback is reached.

Example counts come from the `c_diff_ci` / `c_diff_dev` profiles, chosen as tests/conftest.py
chooses its profile: CI runs 2 x 600 examples of the default spec, 2 x 300 of its fallback and
2 x 1500 of random specs.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, note, settings
from hypothesis import strategies as st

from gaitspec import ir
from gaitspec.backends.c_model import write_c
from gaitspec.frontend import load_spec, parse_spec
from gaitspec.sim.native.cbridge import CModel, build_c, build_many, first_difference, run_c
from gaitspec.sim.traces.runner import run_python
from gaitspec.sim.traces.trace import Trace

from .c_diff_strategies import params_for, spec_texts, trace_csv, traces_for
from .conftest import DEFAULT_SPEC
from .fallback_strategies import EVENTS, events, fallback_cases, fallback_params

_CI = os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev") == "ci"
_COMMON: dict[str, Any] = {
    "deadline": None,
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
}
settings.register_profile("c_diff_ci", max_examples=600, **_COMMON)
settings.register_profile("c_diff_ci_random", max_examples=1500, **_COMMON)  # cheap: small specs, short traces
settings.register_profile("c_diff_dev", max_examples=60, **_COMMON)
settings.register_profile("c_diff_ci_fallback", max_examples=300, **_COMMON)
PROFILE = settings.get_profile("c_diff_ci" if _CI else "c_diff_dev")
PROFILE_FALLBACK = settings.get_profile("c_diff_ci_fallback" if _CI else "c_diff_dev")
PROFILE_RANDOM = settings.get_profile("c_diff_ci_random" if _CI else "c_diff_dev")
POOL_SIZE = 100 if _CI else 20  # random specs per real type


class Built:
    """A spec with its compiled C, with a short repr (hypothesis prints fixture values and draws)."""

    def __init__(self, spec: ir.Spec, model: CModel, text: str | None = None) -> None:
        self.spec, self.model, self.text = spec, model, text

    def __repr__(self) -> str:
        return f"<{self.spec.name} {self.spec.real}>"


def check_same(spec: ir.Spec, trace: Trace, params: dict[str, Any], model: CModel | None = None,
               text: str | None = None) -> None:
    with np.errstate(all="ignore"):
        py = run_python(spec, trace, params)
        c = run_c(spec, trace, params, model)
    bad = first_difference(spec, py, c)
    if bad is None:
        return
    k, what = bad
    if text is not None:
        note(f"spec:\n{text}")
    note(f"params: {params!r}")
    note(f"minimal trace, ticks 0..{k}:\n{trace_csv(spec, trace, k + 1)}")
    detail = []
    for m in spec.machines:
        detail.append(f"{m.name}: python {spec.machines[m.index].states[py.states[m.name][k]].name}, "
                      f"C {spec.machines[m.index].states[c.states[m.name][k]].name}")
    for o in spec.outputs:
        detail.append(f"{o.name}: python {py.outputs[o.name][k]!r}, C {c.outputs[o.name][k]!r}")
    raise AssertionError(f"{what} differs at tick {k}: " + "; ".join(detail))


# ---------------------------------------------------------------- the default spec


@pytest.fixture(scope="module", params=["float32", "float64"])
def default_model(request: pytest.FixtureRequest) -> Built:
    spec = load_spec(DEFAULT_SPEC)
    if request.param != spec.real:
        spec = dataclasses.replace(spec, real=request.param)
    return Built(spec, build_c(spec))


@settings(PROFILE)
@given(data=st.data())
def test_default_spec_c_matches_python(default_model: Built, data: st.DataObject) -> None:
    spec, model = default_model.spec, default_model.model
    params = data.draw(params_for(spec), label="params")
    trace = data.draw(traces_for(spec, max_ticks=300, long_walk=3000), label="trace")
    check_same(spec, trace, params, model)


@settings(PROFILE_FALLBACK)
@given(data=st.data())
def test_default_spec_fallback_c_matches_python(default_model: Built, data: st.DataObject) -> None:
    """Framework auto mostly, walks with insole faults of every kind and hip faults."""
    spec, model = default_model.spec, default_model.model
    params = data.draw(fallback_params(spec), label="params")
    case = data.draw(fallback_cases(spec), label="case")
    check_same(spec, case.trace, params, model)


def test_fallback_strategies_cover_the_fallback() -> None:
    """The fallback strategies reach every situation of the fallback, each in several examples:
    a leg onto the hips, back to its insole (also at once, the hips failing), stuck detection,
    and a fault because a leg had neither source (counted on the C, equal to the model)."""
    spec = load_spec(DEFAULT_SPEC)
    model = build_c(spec)
    seen: dict[str, int] = dict.fromkeys(EVENTS, 0)

    @settings(max_examples=150, database=None, derandomize=True, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck), deadline=None)
    @given(data=st.data())
    def count(data: st.DataObject) -> None:
        params = data.draw(fallback_params(spec))
        case = data.draw(fallback_cases(spec))
        with np.errstate(all="ignore"):
            run = run_c(spec, case.trace, params, model)
        for e in events(spec, case, params, run):
            seen[e] += 1

    count()
    assert all(n >= 5 for n in seen.values()), seen


# ---------------------------------------------------------------- random specs


@functools.cache
def _draw_pool(real: str, size: int) -> list[tuple[ir.Spec, str]]:
    """`size` distinct valid random specs, drawn by the strategy with a fixed seed.

    Hypothesis starts with its simplest examples (one machine, one `true` guard); those are kept
    out of the pool, which wants specs with several transitions, so that the examples spend
    their time on machines that move.
    """
    texts: list[str] = []

    @settings(max_examples=size * 20, database=None, derandomize=True, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck), deadline=None)
    @given(spec_texts(name="rnd", real=real))
    def collect(text: str) -> None:
        if len(texts) >= size or text in texts:
            return
        spec = parse_spec(text, "rnd.yaml")
        if sum(len(m.transitions) for m in spec.machines) >= 3 and (spec.signals or len(spec.machines) > 1):
            texts.append(text)

    collect()
    pool = []
    for k, text in enumerate(texts):
        named = text.replace("name: rnd", f"name: rnd_{real}_{k}", 1)
        pool.append((parse_spec(named, f"rnd_{real}_{k}.yaml"), named))
    return pool


@pytest.fixture(scope="module", params=["float32", "float64"])
def random_pool(request: pytest.FixtureRequest) -> list[Built]:
    pool = _draw_pool(request.param, POOL_SIZE)
    models: dict[str, CModel] = {}
    batch = 20  # specs per extension: a few compiler runs, each parallel over the sources
    for start in range(0, len(pool), batch):
        models.update(build_many([s for s, _ in pool[start:start + batch]]))
    return [Built(s, models[s.name], text) for s, text in pool]


@settings(PROFILE_RANDOM)
@given(data=st.data())
def test_random_specs_c_match_python(random_pool: list[Built], data: st.DataObject) -> None:
    case = data.draw(st.sampled_from(random_pool), label="spec")
    spec, text, model = case.spec, case.text, case.model
    params = data.draw(params_for(spec), label="params")
    trace = data.draw(traces_for(spec, max_ticks=200), label="trace")
    check_same(spec, trace, params, model, text)


def test_spec_strategy_makes_valid_and_varied_specs() -> None:
    """The pool covers what the strategy promises (arrays, ramps, stateful signals, 3 machines)."""
    pool = _draw_pool("float32", POOL_SIZE)
    assert len(pool) == POOL_SIZE
    specs = [s for s, _ in pool]
    assert any(len(s.machines) == 3 for s in specs)
    assert any(any(i.size for i in s.inputs) for s in specs)
    assert any(s.ramped() for s in specs)
    assert any(s.prev_slots or s.lowpass_slots for s in specs)
    assert any(len(m.states) >= 5 for s in specs for m in s.machines)


STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion", "-Wdouble-promotion",
          "-Wshadow", "-ffp-contract=off", "-O2"]


@pytest.mark.parametrize("real", ["float32", "float64"])
def test_random_specs_compile_without_warnings(tmp_path: Path, real: str) -> None:
    """Warning-free output within 120 columns is a property of the generator, not of the default spec alone."""
    compilers = [c for c in ("gcc", "clang") if shutil.which(c)]
    for spec, _ in _draw_pool(real, POOL_SIZE)[:12]:
        for path in write_c(spec, tmp_path):
            long = [line for line in path.read_text().splitlines() if len(line) > 120]
            assert not long, f"{path.name}: {long[:2]}"
        for cc in compilers:
            for monitor in ("0", "1"):
                res = subprocess.run([cc, *STRICT, f"-D{spec.name.upper()}_CHECK_INVARIANTS={monitor}", "-c",
                                      str(tmp_path / f"{spec.name}.c"), "-o", str(tmp_path / "x.o")],
                                     capture_output=True, text=True)
                assert res.returncode == 0 and not res.stderr, f"{spec.name} ({cc}):\n{res.stderr}"
