"""held(b, ms): the frontend's located refusals, the counter's timing at 100 Hz and 1 kHz, the
generated C bit for bit the Python model's, the verifier's encoding the model's step."""

from __future__ import annotations

import math
import random
import shutil
import struct
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import z3
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gaitspec import ir
from gaitspec.backends.c_model import write_c
from gaitspec.cli import main
from gaitspec.frontend import load_spec
from gaitspec.sim.native.cbridge import CModel, build_many, first_difference, run_c
from gaitspec.sim.traces.runner import load_model, run_python
from gaitspec.sim.traces.trace import Trace
from gaitspec.verify.arith import FloatArith
from gaitspec.verify.encode import System

from .c_diff_strategies import params_for, traces_for
from .conftest import ROOT, run_columns, spec_from
from .test_spec_errors import _expected_loc, headers

HELD_SMALL = ROOT / "tests" / "specs" / "held_small.yaml"
U32_MAX = 4294967295

BASE = """\
gaitspec: 1
name: h
rate_hz: RATE
inputs:
  b: {type: bool, fresh_ms: 100}
  x: {unit: N, range: [0, 100], fresh_ms: 20}
params:
  wait: {unit: ms, range: [0, 1000], default: 30}
  th: {unit: N, range: [0, 100], default: 50}
  mode: {enum: [one, two], default: one}
signals:
  h: "HELD"
machines:
  m:
    initial: a
    states: [a, c]
    transitions:
      - {from: a, to: c, when: "b"}
      - {from: c, to: a, when: "not b"}
outputs:
  y: {expr: "if h then 1 else 0", range: [0, 1]}
"""


def text(held: str = "held(b, 30)", rate: float = 100) -> str:
    return BASE.replace("RATE", f"{rate:g}").replace("HELD", held)


def held_runs(b: list[int], n: int) -> list[int]:
    """The rule as the docs state it: true from n ticks after b becomes true, while it stays true."""
    out = [0] * len(b)
    start = None
    for k, v in enumerate(b):
        start = (k if start is None else start) if v else None
        out[k] = int(start is not None and k >= start + n)
    return out


# ------------------------------------------------------------------ frontend

REFUSALS = [
    ("arity", text("held(b)"), "held(b)", "held() takes 2 arguments, got 1"),
    ("arity3", text("held(b, 30, 40)"), "held(b, 30, 40)", "held() takes 2 arguments, got 3"),
    ("not_bool", text("held(x, 30)"), "held(|x, 30", "the first argument of held() needs a condition, but got real"),
    ("unit", text("held(b, th)"), "held(b, |th", "parameter 'th' used as the duration of held() must be real with unit ms"),
    ("enum", text("held(b, mode)"), "held(b, |mode", "parameter 'mode' used as the duration of held() must be real with unit ms"),
    ("negative", text("held(b, -5)"), "held(b, |-5", "the duration of held() must be a number of ms or a parameter in ms"),
    ("too_long", text("held(b, 700000)"), "held(b, |700000", "the duration of held() must be within [0, 600000] ms"),
    ("input", text("held(b, x)"), "held(b, |x)", "the duration of held() must be a number of ms or a parameter in ms"),
    ("guard", text().replace('when: "b"', 'when: "held(b, 20)"'), 'when: "|held', "held() keeps state between ticks and is only "
     "allowed in signals: define a signal for it"),
    ("output", text().replace('"if h then', '"if held(b, 20) then'), "if |held", "held() keeps state between ticks and is only "
     "allowed in signals: define a signal for it"),
    ("reserved", text().replace("  h: ", "  held: ").replace("if h then", "if held then"), "|held:", "signal 'held' is a reserved word"),
]


@pytest.mark.parametrize(("case", "src", "at", "message"), REFUSALS, ids=[r[0] for r in REFUSALS])
def test_bad_held_is_located(tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str, src: str, at: str,
                             message: str) -> None:
    path = tmp_path / f"{case}.yaml"
    path.write_text(src)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    line, col = _expected_loc(src, at)
    assert headers(err) == [f"{path}:{line}:{col}: error: {message}"]
    assert "Traceback" not in err


def test_identical_calls_share_a_slot_and_durations_key_it() -> None:
    one = spec_from(text("held(b, 30) and (held(b, 30) or held(b, 30.0))"))
    assert one.held_slots == 1
    two = spec_from(text("held(b, 30) and held(b, wait)"))  # wait defaults to 30 ms, but may change
    assert two.held_slots == 2
    nodes = [e for e in ir.walk(two.signals[0].expr) if isinstance(e, ir.Held)]
    assert [n.duration.param.name if n.duration.param else n.duration.ms for n in nodes] == [30.0, "wait"]
    assert [d.key for d in two.durations()] == ["30ms", "wait"]  # wait's tick count is derived in the setter


# ------------------------------------------------------------------ timing in the model

PATTERN = [0, 1, 1, 0, 1, 1, 1, 1, 1, 0, 0] + [1] * 40 + [0] + [1] * 3


@pytest.mark.parametrize(("rate", "ms", "n"), [
    (100, 30, 3), (100, 25, 3), (100, 10, 1), (100, 0, 0), (100, 9.99, 1),  # ceil(ms * rate / 1000)
    (1000, 30, 30), (1000, 2.5, 3), (1000, 0.4, 1), (1000, 0, 0),
])
def test_counter_timing(rate: float, ms: float, n: int) -> None:
    spec = spec_from(text(f"held(b, {ms})", rate))
    res = run_columns(spec, b=PATTERN, x=[0] * len(PATTERN))
    assert res.outputs["y"].astype(int).tolist() == held_runs(PATTERN, n)


@pytest.mark.parametrize(("rate", "wait", "n"), [(100, 50, 5), (100, 21, 3), (1000, 30, 30), (1000, 7.5, 8)])
def test_parameter_duration_ticks_follow_the_parameter(rate: float, wait: float, n: int) -> None:
    spec = spec_from(text("held(b, wait)", rate))
    res = run_columns(spec, {"wait": wait}, b=PATTERN, x=[0] * len(PATTERN))
    assert res.outputs["y"].astype(int).tolist() == held_runs(PATTERN, n)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.booleans(), min_size=1, max_size=60))
def test_held_zero_is_its_condition(bits: list[bool]) -> None:
    b = [int(v) for v in bits]
    res = run_columns(ZERO, b=b, x=[0] * len(b))
    assert res.outputs["y"].astype(int).tolist() == b


ZERO = spec_from(text("held(b, 0)"))


def test_counts_in_an_untaken_branch() -> None:
    """The counter advances every tick, also while the branch that reads it is not taken."""
    spec = spec_from(text("if x > th then held(b, 30) else false"))
    b = [1] * 12
    x = [0] * 10 + [80, 80]
    res = run_columns(spec, b=b, x=x)
    assert res.outputs["y"].astype(int).tolist() == [0] * 10 + [1, 1]


def test_counter_saturates_in_the_model() -> None:
    spec = spec_from(text("held(b, 30)"))
    mod = load_model(spec)
    p, s = mod.Params(), mod.State()
    s._held[0] = U32_MAX - 1
    for _ in range(3):
        out = mod.step(s, p, {"b": True, "b_age_ms": 0, "x": 0.0, "x_age_ms": 0})
        assert s._held[0] == U32_MAX and out["y"] == 1.0
    mod.step(s, p, {"b": False, "b_age_ms": 0, "x": 0.0, "x_age_ms": 0})
    assert s._held[0] == 0


# ------------------------------------------------------------------ the C

def _variants() -> list[ir.Spec]:
    src = HELD_SMALL.read_text()
    khz = src.replace("name: held_small", "name: held_small_1k").replace("rate_hz: 100", "rate_hz: 1000")
    f64 = src.replace("name: held_small", "name: held_small_f64").replace("real: float32", "real: float64")
    return [load_spec(HELD_SMALL), spec_from(khz, "held_small_1k.yaml"), spec_from(f64, "held_small_f64.yaml")]


class _Models(dict[str, CModel]):
    """The compiled variants, with a short repr (hypothesis prints the test's arguments)."""

    def __repr__(self) -> str:
        return f"<compiled {', '.join(sorted(self))}>"


@pytest.fixture(scope="module")
def built() -> dict[str, CModel]:
    return _Models(build_many(_variants()))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(data=st.data())
def test_c_is_bit_exact_with_the_model(built: dict[str, CModel], data: st.DataObject) -> None:
    model = built[data.draw(st.sampled_from(sorted(built)))]
    spec = model.spec
    trace: Trace = data.draw(traces_for(spec, max_ticks=240, long_walk=400))
    params: dict[str, Any] = data.draw(params_for(spec))
    py, c = run_python(spec, trace, params), run_c(spec, trace, params, model)
    assert first_difference(spec, py, c) is None


def test_c_counter_saturates_and_compiles_strict(tmp_path: Path) -> None:
    """The generated C under the strictest warnings, and its counter at the top of its range."""
    spec = load_spec(HELD_SMALL)
    write_c(spec, tmp_path, "held_small.yaml")
    (tmp_path / "main.c").write_text("""\
#include <stdio.h>
#include "held_small.h"
int main(void)
{
    held_small_params p;
    held_small_state s;
    held_small_inputs in = {0};
    held_small_outputs out;
    held_small_params_init(&p);
    held_small_init(&s);
    in.force = 500.0f;
    in.enable = 1u;
    s.held_pressed_long = UINT32_MAX - 1u;
    for (int k = 0; k < 3; k++) {
        held_small_step(&s, &p, &in, &out);
        printf("%lu %d\\n", (unsigned long)s.held_pressed_long, (int)out.long_o);
    }
    in.force = 0.0f;
    held_small_step(&s, &p, &in, &out);
    printf("%lu %d\\n", (unsigned long)s.held_pressed_long, (int)out.long_o);
    return 0;
}
""")
    exe = tmp_path / "sat"
    flags = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Werror", "-ffp-contract=off"]
    subprocess.run(["gcc", *flags, "-o", str(exe), str(tmp_path / "held_small.c"), str(tmp_path / "main.c")], check=True)
    lines = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split("\n")
    assert lines[:4] == [f"{U32_MAX} 1"] * 3 + ["0 0"]


# ------------------------------------------------------------------ the verifier's encoding


def _f32(x: float) -> float:
    return float(np.float32(x))


def _segments(spec: ir.Spec, rng: random.Random, ticks: int) -> dict[str, list[float]]:
    """Inputs that hold their values for a few ticks (so that held() turns true), now and then
    stale, NaN or out of range."""
    cols: dict[str, list[float]] = {"time_s": [k / spec.rate_hz for k in range(ticks)]}
    for i in spec.inputs:
        vals: list[float] = []
        ages: list[float] = []
        while len(vals) < ticks:
            n = rng.randint(1, 12)
            if i.kind is ir.Ty.BOOL:
                v = float(rng.random() < 0.8)
            else:
                v = rng.choice([rng.uniform(i.lo or 0, i.hi or 0), math.nan, (i.hi or 0) + 5, 150.0, 350.0])
            vals += [v] * n
            ages += [0.0 if rng.random() < 0.9 else i.fresh_ms + 1] * n
        cols[i.name], cols[f"{i.name}_age_ms"] = vals[:ticks], ages[:ticks]
    return cols


def test_encoding_computes_what_the_model_computes() -> None:
    """The z3 step relation of a spec with held(), evaluated on concrete traces, equals the model."""
    from gaitspec.sim.traces.trace import make_trace

    spec = load_spec(HELD_SMALL)
    rng = random.Random(5)
    for run in range(3):
        ticks = 20
        cols = _segments(spec, rng, ticks)
        fixed = {"level": 100.0, "hold_ms": [0.0, 50.0, 30.0][run]}
        res = run_python(spec, make_trace(spec, {k: np.asarray(v) for k, v in cols.items()}), fixed)
        sys_ = System(spec, FloatArith(spec.real), from_init=True, fixed_params=fixed)
        terms = []
        for k in range(ticks):
            fr = sys_.frame(k)
            terms += [("out", k, o.name, fr.out(o)) for o in spec.outputs]
            terms += [("st", k, m.name, fr.post(("st", m.index))) for m in spec.machines]
        subs = []
        for k in range(ticks):
            for (kind, name, _e), var in sys_.frame(k).inputs.items():
                i = next(x for x in spec.inputs if x.name == name)
                if kind == "fresh":
                    subs.append((var, z3.BoolVal(cols[f"{name}_age_ms"][k] <= i.fresh_ms)))
                elif i.kind is ir.Ty.BOOL:
                    subs.append((var, z3.BoolVal(cols[name][k] != 0)))
                else:
                    subs.append((var, sys_.a.const(_f32(cols[name][k]))))
        seen_true = 0
        for kind, k, name, t in terms:
            v = z3.simplify(z3.substitute(t, *subs))
            if kind == "st":
                assert v.as_long() == res.states[name][k], (name, k)
                continue
            got = struct.unpack("<f", struct.pack("<I", z3.simplify(z3.fpToIEEEBV(v)).as_long()))[0]
            assert got == res.outputs[name][k], (run, name, k, got, res.outputs[name][k])
            seen_true += name == "long_o" and got == 1.0
        assert seen_true  # the trace did hold a press long enough


def test_encoding_counter_is_free_and_saturates_from_a_free_state() -> None:
    spec = spec_from(text("held(b, wait)"))
    sys_ = System(spec, FloatArith(spec.real), from_init=False)
    fr = sys_.frame(0)
    c0, c1 = fr.pre(("held", 0)), fr.post(("held", 0))
    h = fr.e(spec.signals[0].expr)
    b = fr.inp(spec.inputs[0], None)
    s = z3.Solver()
    s.add(*sys_.pending())
    assert c0.size() == 32
    s.push()
    s.add(c0 == 123456)  # any counter value is a possible state
    assert s.check() == z3.sat
    s.pop()
    # at the top of its range the counter stays there while b holds, and held is true
    assert s.check(z3.Not(z3.Implies(z3.And(b, c0 == U32_MAX), z3.And(c1 == U32_MAX, h)))) == z3.unsat
    assert s.check(z3.Not(z3.Implies(z3.Not(b), z3.And(c1 == 0, z3.Not(h))))) == z3.unsat


# ------------------------------------------------------------------ Frama-C Eva


def test_eva_finds_no_alarm_with_arbitrary_counters(tmp_path: Path) -> None:
    """Every counter value (the harness sets each held() counter to any uint32), any input."""
    from gaitspec.verify.framac import harness, run_eva

    assert shutil.which("frama-c"), "frama-c is not installed (apt-get install frama-c-base)"
    spec = load_spec(HELD_SMALL)
    assert "s.held_pressed_long = Frama_C_unsigned_int_interval(0u, 4294967295u);" in harness(spec, "any")
    write_c(spec, tmp_path / "c", "held_small.yaml")
    res = run_eva(spec, tmp_path / "c", "any", work=tmp_path / "eva")
    assert res.ok, res.log[-3000:]
    assert res.alarms == 0, "\n".join(res.alarm_lines)


# ------------------------------------------------------------------ gaitspec verify


def test_verify_proves_over_counters_and_replays_a_held_counterexample(tmp_path: Path) -> None:
    """k-induction over free counters proves `held(b, 0) == b`; an invariant that the timing breaks
    (hold_ms may be 0 ms, settled_on needs 3 ticks) gets a counterexample that the model and the C replay."""
    from gaitspec.cli_common import replay_runners
    from gaitspec.verify.run import verify

    src = HELD_SMALL.read_text().replace(
        "invariants:\n", "invariants:\n  - {name: long_after_on, expr: \"pressed_long -> settled_on\"}\n")
    spec = spec_from(src, "held_small.yaml")
    rep = verify(spec, out_dir=tmp_path, runners=replay_runners(True), only=("invariant",))
    by_name = {r.name: r for r in rep.results}
    assert by_name["invariant instant_is_pressed"].verdict == "proved"
    bad = by_name["invariant long_after_on"]
    assert bad.verdict == "violated" and bad.witness is not None
    # the earliest failure: hold_ms = 0 (0 ticks) makes pressed_long true on the first tick
    assert bad.witness.ticks == 1 and float(bad.witness.params["hold_ms"]) == 0.0
    assert bad.replayed.startswith("confirmed"), bad.replayed
    assert "python: long_after_on violated at tick 0" in bad.replayed and "c: long_after_on violated at tick 0" in bad.replayed
