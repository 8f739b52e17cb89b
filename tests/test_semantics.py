"""The execution semantics of docs/semantics.md, each on a small spec of its own."""

from __future__ import annotations

import numpy as np
import pytest

from .conftest import run_columns, spec_from

HEAD = """\
gaitspec: 1
name: t
rate_hz: {rate}
real: {real}
inputs:
  x: {{unit: "1", range: [-100, 100], fresh_ms: 1000}}
"""


def mk(body: str, rate: float = 100, real: str = "float32") -> str:
    return HEAD.format(rate=rate, real=real) + body


def names(r, machine):  # type: ignore[no-untyped-def]
    return [r.state_names[machine][i] for i in r.states[machine]]


PRIORITY = mk("""
machines:
  m:
    initial: a
    states: [a, b, c]
    transitions:
      - {from: a, to: b, when: "x > 0", priority: 2}
      - {from: a, to: c, when: "x > 1", priority: 1}
      - {from: b, to: a, when: "x > 5"}
      - {from: b, to: c, when: "x > 5"}
outputs:
  y: {expr: "if m.c then 1 else 0", range: [0, 1]}
""")


def test_priority_then_declaration_order() -> None:
    spec = spec_from(PRIORITY)
    r = run_columns(spec, x=[2.0, 0.0])
    assert names(r, "m")[0] == "c"  # priority 1 beats 2 although declared later
    r = run_columns(spec, x=[0.5, 9.0])
    assert names(r, "m") == ["b", "a"]  # equal priority: the first declared


def test_at_most_one_transition_per_tick_and_post_transition_outputs() -> None:
    spec = spec_from(mk("""
machines:
  m:
    initial: a
    states: [a, b, c]
    transitions:
      - {from: a, to: b, when: "true"}
      - {from: b, to: c, when: "true"}
outputs:
  y: {expr: "if m.b then 1 else 0", range: [0, 1]}
"""))
    r = run_columns(spec, x=[0.0, 0.0, 0.0])
    assert names(r, "m") == ["b", "c", "c"]
    assert list(r.outputs["y"]) == [1.0, 0.0, 0.0]  # the output of tick 0 already sees b


def test_machines_step_in_dependency_order() -> None:
    # `follower` is declared first but reads `leader`, so it steps after it and sees the
    # leader's post-transition state in the same tick.
    spec = spec_from(mk("""
machines:
  follower:
    initial: idle
    states: [idle, active]
    transitions:
      - {from: idle, to: active, when: "leader.go"}
  leader:
    initial: wait
    states: [wait, go]
    transitions:
      - {from: wait, to: go, when: "x > 0"}
outputs:
  y: {expr: "if follower.active then 1 else 0", range: [0, 1]}
"""))
    assert [m.name for m in spec.machines] == ["leader", "follower"]
    r = run_columns(spec, x=[0.0, 1.0, 1.0])
    assert names(r, "follower") == ["idle", "active", "active"]


@pytest.mark.parametrize(("rate", "ms", "ticks"), [(100, 50, 5), (200, 12, 3), (1000, 0.5, 1), (500, 0, 0)])
def test_min_time_in_state_in_ticks(rate: float, ms: float, ticks: int) -> None:
    spec = spec_from(mk(f"""
machines:
  m:
    initial: a
    states:
      a: {{min_ms: {ms}}}
      b: {{}}
    transitions:
      - {{from: a, to: b, when: "true"}}
outputs:
  y: {{expr: "if m.b then 1 else 0", range: [0, 1]}}
""", rate=rate))
    r = run_columns(spec, x=np.zeros(10))
    # ticks = ceil(ms * rate / 1000); the machine has been in `a` for k + 1 ticks at tick k
    first_b = names(r, "m").index("b")
    assert first_b == max(ticks - 1, 0)


def test_after_ms_and_urgent_transitions() -> None:
    spec = spec_from(mk("""
machines:
  m:
    initial: a
    states:
      a: {min_ms: 100}
      b: {}
      f: {}
    transitions:
      - {from: a, to: f, when: "x > 50", urgent: true, priority: 0}
      - {from: a, to: b, when: "true"}
      - {from: b, to: a, when: "true", after_ms: 30}
outputs:
  y: {expr: "if m.b then 1 else 0", range: [0, 1]}
"""))
    r = run_columns(spec, x=[0.0] * 9 + [0.0] * 6)
    s = names(r, "m")
    assert s[9] == "b" and s[8] == "a"  # 10 ticks in a
    assert s[11] == "b" and s[12] == "a"  # after_ms 30: 3 ticks in b
    r = run_columns(spec, x=[0.0, 60.0])
    assert names(r, "m")[1] == "f"  # urgent ignores min_ms


def test_prev_is_current_value_on_first_tick_and_edges() -> None:
    spec = spec_from(mk("""
signals:
  up: "crosses_up(x, 0)"
  p: "prev(x)"
  r: "rising(x > 0)"
machines:
  m:
    initial: a
    states: [a]
outputs:
  y: {expr: "if up then 1 else 0", range: [0, 1]}
  z: {expr: "p", range: [-100, 100]}
  w: {expr: "if r then 1 else 0", range: [0, 1]}
"""))
    r = run_columns(spec, x=[5.0, -1.0, 2.0, 3.0])
    assert list(r.outputs["z"]) == [5.0, 5.0, -1.0, 2.0]
    assert list(r.outputs["y"]) == [0.0, 0.0, 1.0, 0.0]  # no edge on the first tick
    assert list(r.outputs["w"]) == [0.0, 0.0, 1.0, 0.0]


def test_stateful_calls_advance_in_untaken_branches() -> None:
    spec = spec_from(mk("""
params:
  use: {type: bool, default: false}
signals:
  p: "if use then prev(x) else 0"
machines:
  m:
    initial: a
    states: [a]
outputs:
  y: {expr: "p", range: [-100, 100]}
"""))
    r = run_columns(spec, {"use": True}, x=[1.0, 2.0, 3.0])
    assert list(r.outputs["y"]) == [1.0, 1.0, 2.0]


def test_lowpass_restarts_after_non_finite() -> None:
    spec = spec_from(mk("""
signals:
  f: "lowpass(x, 10)"
machines:
  m:
    initial: a
    states: [a]
outputs:
  y: {expr: "f", range: [-100, 100], safe: -1}
"""))
    r = run_columns(spec, x=[0.0, 40.0, np.nan, 8.0, 8.0])
    # alpha = 10 / (10 + 10) = 0.5; NaN gives the safe value, and the filter restarts at 8
    assert list(r.outputs["y"]) == [0.0, 20.0, -1.0, 8.0, 8.0]


def test_output_saturation_and_safe_value() -> None:
    spec = spec_from(mk("""
machines:
  m:
    initial: a
    states: [a]
outputs:
  y: {expr: "x * 2", range: [-10, 10], safe: 0}
"""))
    r = run_columns(spec, x=[3.0, 50.0, -50.0, np.inf])
    assert list(r.outputs["y"]) == [6.0, 10.0, -10.0, 0.0]


@pytest.mark.parametrize("real", ["float32", "float64"])
def test_arithmetic_rounds_as_declared(real: str) -> None:
    spec = spec_from(mk("""
machines:
  m:
    initial: a
    states: [a]
outputs:
  y: {expr: "x / 3 * 3 + 0.1", range: [-1000, 1000]}
""", real=real))
    xs = [1.0, 7.0, 10.0, 0.3, 99.9]
    r = run_columns(spec, x=xs)
    t = np.float32 if real == "float32" else np.float64
    want = [float(t(t(t(x) / t(3)) * t(3)) + t(0.1)) for x in xs]
    assert list(r.outputs["y"]) == want


def test_bool_array_inputs() -> None:
    spec = spec_from(mk("""
  b: {type: bool, shape: [2], fresh_ms: 10}
machines:
  m:
    initial: a
    states: [a, c]
    transitions:
      - {from: a, to: c, when: "b[1] and valid(b)"}
outputs:
  y: {expr: "if m.c then 1 else 0", range: [0, 1]}
""").replace("fresh_ms: 1000}}\n", "fresh_ms: 1000}}\n", 1))
    r = run_columns(spec, x=[0.0, 0.0, 0.0], b=[[1, 0], [0, 1], [0, 1]])
    assert names(r, "m") == ["a", "c", "c"]
