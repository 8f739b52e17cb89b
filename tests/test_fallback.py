"""The sensor fallback of the default spec (framework `auto`), as properties of the Python model
and of the generated C: every trace runs through both, which must agree bit for bit (the
differential tests compare them in depth); the properties are then checked on that run.

* In auto with both hip streams valid, no insole fault of any kind (stale, NaN, out of range,
  stuck, zero; one insole or both) puts the gait into fault.
* Each leg's source follows the design's rules on every tick (`fallback_oracle`, which computes
  them from the trace independently of the generated model), and in particular: it is 1 on the
  tick its insole becomes stale, NaN or out of range and while it stays so (hips valid); a
  cluster stuck from tick t0 while the other foot walks switches it ticks(stuck_ms) ticks later
  (one more when the first repeated frame still differs from the one before, as a sensor
  dropping to zero does); it returns to 0 exactly ticks(return_ms) ticks after the insole is
  usable again, or at once when the hips fail.
* A leg with neither source usable stops the torque within fault_bound_ms, and the gait enters
  its fault only then (or when the EMG or the enable switch is invalid).
* With ramps on, the per-tick torque change at a source switch stays within the ramp's bound
  (the peak slope of its shape over its shortest duration, gaitspec.verify.ramp_bounds).
* In the other frameworks the source machines never leave `feet`, the source outputs are 0,
  and every other output and state equals that of the default spec as it was before the
  fallback (tests/specs/carry_assist_before_fallback.yaml).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, note, settings
from hypothesis import strategies as st

from gaitspec import ir
from gaitspec.frontend import load_spec
from gaitspec.semantics import ms_to_ticks
from gaitspec.sim.native.cbridge import CModel, build_c, first_difference, run_c
from gaitspec.sim.traces.runner import run_python
from gaitspec.sim.traces.trace import RunResult, Trace
from gaitspec.verify.ramp_bounds import shape_factors

from .conftest import DEFAULT_SPEC, ROOT
from .fallback_strategies import (
    HIPS,
    INSOLES,
    INVALID_KINDS,
    NOISY_WALKS,
    FallbackCase,
    Fault,
    fallback_cases,
    fallback_oracle,
    fallback_params,
    faults_of,
    param_ticks,
    param_value,
    run_length,
    validity,
    walk,
    with_faults,
)

BEFORE = ROOT / "tests" / "specs" / "carry_assist_before_fallback.yaml"
EXAMPLES = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
QUIET_TOL = 1.0  # the timing properties keep the stuck tolerance at most this: the walks' noise never looks still


class Built(tuple[ir.Spec, CModel]):
    """The default spec and its compiled C, with a short repr (hypothesis prints fixture values)."""

    def __repr__(self) -> str:
        return f"<{self[0].name} {self[0].real} and its C>"


@pytest.fixture(scope="module")
def built() -> Built:
    spec = load_spec(DEFAULT_SPEC)
    return Built((spec, build_c(spec)))


def run_both(spec: ir.Spec, model: CModel, trace: Trace, params: dict[str, Any]) -> RunResult:
    """The Python model's run, after checking that the C computes the same, tick for tick."""
    with np.errstate(all="ignore"):
        py = run_python(spec, trace, params)
        c = run_c(spec, trace, params, model)
    assert first_difference(spec, py, c) is None, first_difference(spec, py, c)
    return py


def _state(spec: ir.Spec, machine: str, state: str) -> int:
    return spec.machines[[m.name for m in spec.machines].index(machine)].state_index(state)


def _quiet(params: dict[str, Any], tol: float) -> dict[str, Any]:
    return {**params, "stuck_tol": min(float(params["stuck_tol"]), tol)}


# ---------------------------------------------------------------- no fault while the hips carry


@EXAMPLES
@given(data=st.data())
def test_auto_with_hips_valid_no_insole_fault_faults(built: Built, data: st.DataObject) -> None:
    spec, model = built
    params = data.draw(fallback_params(spec, framework="auto"), label="params")
    case = data.draw(fallback_cases(spec, insole_faults=(1, 4), hip_faults=(0, 0), others=False), label="case")
    run = run_both(spec, model, case.trace, params)
    fault = run.states["gait"] == _state(spec, "gait", "fault")
    assert not fault.any(), f"fault at tick {int(np.argmax(fault))}"
    assert not run.violated, run.violated[:3]


# ---------------------------------------------------------------- when the source switches


@EXAMPLES
@given(data=st.data())
def test_source_follows_the_stated_rules(built: Built, data: st.DataObject) -> None:
    spec, model = built
    params = data.draw(fallback_params(spec, framework="auto"), label="params")
    case = data.draw(fallback_cases(spec), label="case")
    run = run_both(spec, model, case.trace, params)
    want = fallback_oracle(spec, case.trace, params)
    for leg in ("l", "r"):
        got = run.outputs[f"source_{leg}"]
        assert np.array_equal(run.states[f"src_{leg}"], got), f"source_{leg} is not src_{leg}.hips"
        bad = np.flatnonzero(got != want[f"source_{leg}"])
        assert bad.size == 0, f"source_{leg} at tick {bad[0]}: {got[bad[0]]}, the rules give {want[f'source_{leg}'][bad[0]]}"


@EXAMPLES
@given(data=st.data())
def test_source_is_hips_from_the_tick_the_insole_is_invalid(built: Built, data: st.DataObject) -> None:
    spec, model = built
    params = data.draw(fallback_params(spec, framework="auto"), label="params")
    case = data.draw(fallback_cases(spec, insole_faults=(1, 3), hip_faults=(0, 0), others=False,
                                    insole_kinds=INVALID_KINDS), label="case")
    run = run_both(spec, model, case.trace, params)
    ok = validity(spec, case.trace)
    invalid = {leg: ~ok[f"fsr_{leg}"] for leg in ("l", "r")}
    assume(any(v.any() for v in invalid.values()))  # a dropout of 3 ticks or less is never stale
    for leg, bad in invalid.items():
        src = run.outputs[f"source_{leg}"]
        assert np.all(src[bad] == 1), f"source_{leg} is 0 at tick {int(np.flatnonzero(bad & (src == 0))[0])}, its insole invalid"


@st.composite
def _stuck_case(draw: st.DrawFn, spec: ir.Spec, n_stuck: int, tol: float) -> tuple[FallbackCase, int]:
    """A noisy walk whose insole gets a cluster stuck (or every sensor at zero) from tick t0 to the
    end, t0 a tick before which that cluster moved by more than the tolerance; and t0."""
    k = draw(st.sampled_from(NOISY_WALKS))
    base = walk(spec, k)
    n = draw(st.integers(n_stuck + 70, n_stuck + 200))
    offset = draw(st.integers(0, base.ticks - n))
    trace = base.slice(offset, offset + n)
    name = draw(st.sampled_from(INSOLES))
    kind = draw(st.sampled_from(["stuck", "stuck", "zero"]))
    part = draw(st.sampled_from(["all", "back", "front"])) if kind == "stuck" else "all"
    v = np.asarray(trace.values[name], np.float64)
    clusters = {"back": [v[:, 0:4].sum(axis=1)], "front": [v[:, 4:8].sum(axis=1)]}
    clusters["all"] = clusters["back"] + clusters["front"]
    t0 = draw(st.integers(20, n - n_stuck - 50))
    # each frozen cluster moved at tick t0 + j, so that its still count starts at t0 + j + 1
    moved = np.flatnonzero(np.all([np.abs(np.diff(c[t0 - 1:])) > tol + 1.0 for c in clusters[part]], axis=0))
    assume(moved.size > 0 and moved[0] < 20)
    t0 += int(moved[0]) + 1
    f = Fault(name, kind, t0, n, part)
    return FallbackCase(with_faults(spec, trace, [f]), (f,), k, offset), t0


@EXAMPLES
@given(data=st.data())
def test_stuck_cluster_switches_after_stuck_ms(built: Built, data: st.DataObject) -> None:
    spec, model = built
    params = _quiet(data.draw(fallback_params(spec, framework="auto"), label="params"), QUIET_TOL)
    n_stuck = param_ticks(spec, params, "stuck_ms")
    case, t0 = data.draw(_stuck_case(spec, n_stuck, param_value(spec, params, "stuck_tol")), label="case")
    trace, fault = case.trace, case.faults[0]
    run = run_both(spec, model, trace, params)
    src = run.outputs[f"source_{fault.input[-1]}"]
    ups = np.flatnonzero(src[t0:] == 1)
    assert ups.size, "the stuck insole never switched to the hips"
    switch = t0 + int(ups[0])
    note(f"t0 {t0}, stuck_ms {n_stuck} ticks, switch at {switch}")
    assert src[t0 - 1] == 0
    assert t0 + n_stuck <= switch <= t0 + n_stuck + 1
    if fault.kind == "stuck":  # the repeated frames are still from the first one on
        assert switch == t0 + n_stuck
    assert np.all(src[switch:] == 1)


@st.composite
def _outage(draw: st.DrawFn, spec: ir.Spec, after: int) -> FallbackCase:
    """A noisy walk with one insole stale, NaN or out of range for a while, then good for `after`
    ticks or more; hips valid throughout."""
    k = draw(st.sampled_from(NOISY_WALKS))
    base = walk(spec, k)
    t0 = draw(st.integers(10, 60))
    t1 = t0 + draw(st.integers(1, 60))
    n = t1 + after + draw(st.integers(0, 30))
    offset = draw(st.integers(0, base.ticks - n))
    f = draw(faults_of(spec, draw(st.sampled_from(INSOLES)), n, INVALID_KINDS, start=t0, stop=t1))
    return FallbackCase(with_faults(spec, base.slice(offset, offset + n), [f]), (f,), k, offset)


@EXAMPLES
@given(data=st.data())
def test_source_returns_ticks_of_return_ms_after_the_insole_is_usable(built: Built, data: st.DataObject) -> None:
    spec, model = built
    params = _quiet(data.draw(fallback_params(spec, framework="auto"), label="params"), QUIET_TOL)
    n_ret = param_ticks(spec, params, "return_ms")
    case = data.draw(_outage(spec, n_ret + 10), label="case")
    trace, fault = case.trace, case.faults[0]
    run = run_both(spec, model, trace, params)
    leg = fault.input[-1]
    usable = fallback_oracle(spec, trace, params)[f"insole_ok_{leg}"]
    again = fault.start + int(np.argmin(usable[fault.start:]))  # first unusable tick
    assume(not usable[again])  # a dropout of 3 ticks or less is never stale
    back = again + int(np.argmax(usable[again:]))  # first usable tick after it
    # a dropout's held value may read as stuck a little longer; the insole then stays usable
    assume(back > again and back + n_ret < trace.ticks and usable[back:back + n_ret + 1].all())
    src = run.outputs[f"source_{leg}"]
    note(f"unusable from {again}, usable from {back}, return_ms {n_ret} ticks")
    assert np.all(src[again:back + n_ret] == 1)
    assert src[back + n_ret] == 0


@EXAMPLES
@given(data=st.data())
def test_source_returns_at_once_when_the_hips_fail(built: Built, data: st.DataObject) -> None:
    spec, model = built
    params = _quiet(data.draw(fallback_params(spec, framework="auto"), label="params"), QUIET_TOL)
    lo = max(50.0, float(next(p for p in spec.params if p.name == "return_ms").lo))
    params["return_ms"] = data.draw(st.floats(lo, 400.0), label="return_ms")
    n_ret = param_ticks(spec, params, "return_ms")
    case = data.draw(_outage(spec, n_ret + 10), label="case")
    trace, fault = case.trace, case.faults[0]
    hip_at = fault.stop + data.draw(st.integers(0, n_ret - 1), label="hips fail after the outage")
    hip = data.draw(faults_of(spec, data.draw(st.sampled_from(HIPS)), trace.ticks, INVALID_KINDS, start=hip_at,
                              stop=min(trace.ticks, hip_at + 20)), label="hip fault")
    trace = with_faults(spec, trace, [hip])
    leg = fault.input[-1]
    rules = fallback_oracle(spec, trace, params)
    insole, hips_ok = rules[f"insole_ok_{leg}"], rules["hips_ok"]
    first_bad_hip = hip_at + int(np.argmin(hips_ok[hip_at:]))
    assume(not insole[fault.start:fault.stop].all())  # the outage made the insole unusable
    assume(not hips_ok[first_bad_hip] and insole[first_bad_hip])
    assume(run_length(insole)[first_bad_hip - 1] <= n_ret)  # not returned yet
    assume(np.all((rules["insole_ok_l"] & rules["insole_ok_r"])[~hips_ok]))  # each leg keeps a source
    run = run_both(spec, model, trace, params)
    src = run.outputs[f"source_{leg}"]
    assert src[first_bad_hip - 1] == 1 and src[first_bad_hip] == 0
    assert not (run.states["gait"] == _state(spec, "gait", "fault")).any()


# ---------------------------------------------------------------- neither source


@st.composite
def _neither_case(draw: st.DrawFn, spec: ir.Spec) -> FallbackCase:
    """Insole faults and hip faults, one of them inside an invalid stretch of an insole."""
    case = draw(fallback_cases(spec, insole_faults=(0, 2), hip_faults=(0, 1), others=True))
    n = case.trace.ticks
    t0 = draw(st.integers(1, n - 10))
    insole = draw(faults_of(spec, draw(st.sampled_from(INSOLES)), n, INVALID_KINDS, start=t0,
                            stop=min(n, t0 + draw(st.integers(8, 80)))))
    hip = draw(faults_of(spec, draw(st.sampled_from(HIPS)), n, INVALID_KINDS,
                         start=draw(st.integers(insole.start, insole.stop - 5))))
    return FallbackCase(with_faults(spec, case.trace, [insole, hip]), (*case.faults, insole, hip), case.walk, case.offset)


@EXAMPLES
@given(data=st.data())
def test_neither_source_stops_the_torque_within_the_fault_bound(built: Built, data: st.DataObject) -> None:
    spec, model = built
    params = data.draw(fallback_params(spec, framework="auto"), label="params")
    trace = data.draw(_neither_case(spec), label="case").trace
    run = run_both(spec, model, trace, params)
    rules = fallback_oracle(spec, trace, params)
    ok = validity(spec, trace)
    neither = (~rules["insole_ok_l"] | ~rules["insole_ok_r"]) & ~rules["hips_ok"]
    assume(neither.any())  # a dropout only goes stale after fresh_ms
    assert spec.fault_bound_ms is not None
    bound = ms_to_ticks(spec.fault_bound_ms, spec.rate_hz)
    since = np.convolve(neither.astype(int), np.ones(bound + 1, int))[:trace.ticks] == bound + 1  # neither for bound+1 ticks
    for tau in ("tau_l", "tau_r"):
        assert np.all(run.outputs[tau][since] == 0.0), f"{tau} not 0 at tick {int(np.flatnonzero(since & (run.outputs[tau] != 0))[0])}"
    fault = run.states["gait"] == _state(spec, "gait", "fault")
    entries = np.flatnonzero(fault & ~np.concatenate([[False], fault[:-1]]))
    cause = neither | ~ok["emg"] | ~ok["enable"]
    assert np.all(cause[entries]), f"fault entered at tick {int(entries[~cause[entries]][0])} with a source for each leg"


# ---------------------------------------------------------------- torque steps at a switch


@EXAMPLES
@given(data=st.data())
def test_ramped_torque_step_at_a_switch_within_the_ramp_bound(built: Built, data: st.DataObject) -> None:
    spec, model = built
    params = data.draw(fallback_params(spec, framework="auto", ramp="any"), label="params")
    params["k_myo"] = data.draw(st.floats(1.0, 40.0), label="k_myo")
    case = data.draw(fallback_cases(spec, insole_faults=(1, 3), hip_faults=(0, 0), others=False, walks=NOISY_WALKS,
                                    insole_kinds=(*INVALID_KINDS, "stuck", "zero")), label="case")
    emg = data.draw(st.floats(0.05, 1.0), label="emg (held: the torque moves with the allocation only)")
    trace = case.trace
    trace.values["emg"] = np.full(trace.ticks, emg)
    run = run_both(spec, model, trace, params)
    sources = run.outputs["source_l"] + 2 * run.outputs["source_r"]
    switches = np.flatnonzero(np.diff(sources) != 0) + 1
    assume(switches.size > 0)
    p = {q.name: q for q in spec.params}
    real = {n: param_value(spec, params, n) for n in ("k_myo", "emg_max", "k_double", "k_single", "k_swing")}
    tau_exo = real["k_myo"] * min(max(float(np.float32(emg)) / real["emg_max"], 0.0), 1.0)
    spread = max(real["k_double"], real["k_single"], real["k_swing"])  # targets lie in [0, spread]
    n = min(param_ticks(spec, params, "ramp_on_ms"), param_ticks(spec, params, "ramp_off_ms"))
    assert n >= ms_to_ticks(float(p["ramp_on_ms"].lo), spec.rate_hz) >= 1
    bound = tau_exo * spread * shape_factors(str(params["ramp"]))[0] / n
    window = np.zeros(trace.ticks, bool)
    for s in switches:  # the ramps a switch starts run for at most this long
        window[s:s + max(param_ticks(spec, params, "ramp_on_ms"), param_ticks(spec, params, "ramp_off_ms")) + 1] = True
    for tau in ("tau_l", "tau_r"):
        step = np.abs(np.diff(run.outputs[tau], prepend=run.outputs[tau][0]))  # step[t]: from tick t - 1 to t
        at_switch, elsewhere = step[window].max(), step[~window].max(initial=0.0)
        note(f"{tau}: largest step {at_switch:.4g} at a switch, {elsewhere:.4g} elsewhere, bound {bound:.4g}")
        assert at_switch <= bound * (1 + 1e-5) + 1e-6
        assert elsewhere <= bound * (1 + 1e-5) + 1e-6


# ---------------------------------------------------------------- the other frameworks


class Before(tuple[ir.Spec]):
    def __repr__(self) -> str:
        return "<the default spec before the fallback>"


@pytest.fixture(scope="module")
def before() -> Before:
    return Before((load_spec(BEFORE),))


@EXAMPLES
@given(data=st.data())
def test_other_frameworks_as_before_the_fallback(built: Built, before: Before, data: st.DataObject) -> None:
    spec, model = built
    fw = next(p for p in spec.params if p.name == "framework")
    others = [m for m in fw.members if m != "auto"]
    params = data.draw(fallback_params(spec, framework=data.draw(st.sampled_from(others), label="framework")), label="params")
    for name in ("ramp_on_ms", "ramp_off_ms"):  # their defaults differ: give both specs the value
        params.setdefault(name, next(p for p in spec.params if p.name == name).default)
    case = data.draw(fallback_cases(spec, hip_faults=(0, 2)), label="case")
    run = run_both(spec, model, case.trace, params)
    for leg in ("l", "r"):
        assert np.all(run.states[f"src_{leg}"] == _state(spec, f"src_{leg}", "feet"))
        assert np.all(run.outputs[f"source_{leg}"] == 0.0)
    old_spec = before[0]
    known = {q.name for q in old_spec.params}
    old = run_python(old_spec, case.trace, {k: v for k, v in params.items() if k in known})
    for m in old_spec.machines:
        assert np.array_equal(run.states[m.name], old.states[m.name]), m.name
    for o in old_spec.outputs:
        assert np.array_equal(run.outputs[o.name].view(np.int64), old.outputs[o.name].view(np.int64)), o.name
    assert sorted(run.violated) == sorted(old.violated)
    # As before: an insole invalid faults the foot-sensor frameworks at once; a stuck one does not.
    ok = validity(spec, case.trace)
    fault = run.states["gait"] == _state(spec, "gait", "fault")
    needed = ("hip_vel_l", "hip_vel_r") if params["framework"] == "actuators_velocity" else INSOLES
    bad = ~(ok[needed[0]] & ok[needed[1]])
    assert np.all(fault[bad])
