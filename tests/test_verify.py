"""gaitspec.verify: the default spec verifies clean; each deliberate defect gets its verdict,
exit status 1 and a counterexample that the Python model and the generated C both replay."""

from __future__ import annotations

import json
import math
import random
import shutil
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import z3

from gaitspec.cli import main as cli_main
from gaitspec.cli_common import replay_runners
from gaitspec.frontend import load_spec
from gaitspec.ir import Ty
from gaitspec.sim.traces.runner import run_python
from gaitspec.sim.traces.trace import RunResult, make_trace
from gaitspec.verify import ramp_bounds
from gaitspec.verify.arith import FloatArith, LazyFloatArith
from gaitspec.verify.cex import Witness, csv_columns, stale_age
from gaitspec.verify.deps import relevance
from gaitspec.verify.encode import System
from gaitspec.verify.engine import Budget
from gaitspec.verify.report import Report
from gaitspec.verify.run import run_verify, verify

from .conftest import DEFAULT_SPEC, ROOT

SPECS = ROOT / "tests" / "specs"
DEFECTS = SPECS / "defects"


def replay_python(w: Witness) -> RunResult:
    """The reference model over a witness's columns (no CSV in between)."""
    return run_python(w.spec, make_trace(w.spec, w.trace_columns()), dict(w.params))


def _have_c() -> bool:
    try:
        import gaitspec.sim.native.cbridge  # noqa: F401
    except ImportError:
        return False
    return shutil.which("cc") is not None or shutil.which("gcc") is not None


# ------------------------------------------------------------------ the arithmetic model


def _f32(x: float) -> float:
    return float(np.float32(x))


SPECIAL = [0.0, -0.0, 1.0, -1.0, 0.5, 3.0, 1e-38, 3e38, -3e38, math.inf, -math.inf, math.nan, 1e-45]


@pytest.mark.parametrize("op", ["+", "-", "*", "/"])
def test_lazy_axioms_hold_for_exact_ieee_results(op: str) -> None:
    """Every fact the lazy arithmetic assumes is true of numpy's float32 result."""
    a = LazyFloatArith("float32")
    x, y = z3.FP("x", a.sort), z3.FP("y", a.sort)
    r = getattr(a, {"+": "add", "-": "sub", "*": "mul", "/": "div"}[op])(x, y)
    axioms = z3.And(a.take_pending())
    rng = random.Random(4)
    values = SPECIAL + [_f32(rng.uniform(-2, 2)) for _ in range(12)] + [_f32(rng.uniform(-1e4, 1e4)) for _ in range(6)]
    with np.errstate(all="ignore"):
        for u in values:
            for v in values:
                fu, fv = np.float32(u), np.float32(v)
                want = {"+": fu + fv, "-": fu - fv, "*": fu * fv, "/": fu / fv}[op]
                sub = [(x, a.const(float(fu))), (y, a.const(float(fv))), (r, a.const(float(want)))]
                assert z3.is_true(z3.simplify(z3.substitute(axioms, *sub))), (u, op, v, float(want))


def _random_run(spec: Any, rng: random.Random, ticks: int) -> tuple[Witness, dict[str, float]]:
    params: dict[str, Any] = {}
    fixed: dict[str, float] = {}
    for p in spec.params:
        if p.kind is Ty.ENUM:
            k = rng.randrange(len(p.members))
            params[p.name], fixed[p.name] = p.members[k], k
        elif p.kind is Ty.BOOL:
            b = rng.random() < 0.5
            params[p.name], fixed[p.name] = b, float(b)
        else:
            v = rng.choice([p.lo, p.hi, rng.uniform(p.lo, p.hi)])
            if p.name.endswith("_ms"):
                v = rng.choice([0.0, 10.0, 30.0, min(max(v, p.lo), p.hi)])
            v = min(max(v, p.lo), p.hi)
            params[p.name], fixed[p.name] = v, v
    cols: dict[str, list[float]] = {c: [] for c in csv_columns(spec)}

    def value(i: Any) -> float:
        r = rng.random()
        if r < 0.05:
            return math.nan
        if r < 0.1:
            return rng.uniform(2 * (i.lo or 0) - 10, 2 * (i.hi or 0) + 10)
        return rng.uniform(i.lo, i.hi)

    for k in range(ticks):
        cols["time_s"].append(k / spec.rate_hz)
        for i in spec.inputs:
            if i.kind is Ty.BOOL:
                cols[i.name].append(float(rng.random() < 0.7))
            elif i.size is None:
                cols[i.name].append(value(i))
            else:
                for e in range(i.size):
                    cols[f"{i.name}_{e}"].append(value(i))
            cols[f"{i.name}_age_ms"].append(0 if rng.random() < 0.9 else stale_age(i))
    return Witness(spec, cols, params), fixed


@pytest.mark.parametrize("path", [DEFAULT_SPEC, SPECS / "small_base.yaml"])
def test_encoding_computes_what_the_reference_model_computes(path: Path) -> None:
    """The z3 step, evaluated on concrete faulty traces, equals the generated model bit for bit."""
    spec = load_spec(path)
    rng = random.Random(11)
    for _ in range(3):
        w, fixed = _random_run(spec, rng, 10)
        res = replay_python(w)
        sys_ = System(spec, FloatArith(spec.real), from_init=True, fixed_params=fixed)
        terms = []
        for k in range(w.ticks):
            fr = sys_.frame(k)
            terms += [("out", k, o.name, fr.out(o)) for o in spec.outputs]
            terms += [("st", k, m.name, fr.post(("st", m.index))) for m in spec.machines]
        subs = []
        for k in range(w.ticks):
            for (kind, name, e), var in sys_.frame(k).inputs.items():
                i = next(x for x in spec.inputs if x.name == name)
                if kind == "fresh":
                    subs.append((var, z3.BoolVal(w.columns[f"{name}_age_ms"][k] <= i.fresh_ms)))
                elif i.kind is Ty.BOOL:
                    subs.append((var, z3.BoolVal(w.columns[name][k] != 0)))
                else:
                    subs.append((var, sys_.a.const(_f32(w.columns[name if e is None else f"{name}_{e}"][k]))))
        for kind, k, name, t in terms:
            v = z3.simplify(z3.substitute(t, *subs))
            if kind == "st":
                assert v.as_long() == res.states[name][k], (name, k)
                continue
            nan = z3.is_true(z3.simplify(z3.fpIsNaN(v)))
            got = math.nan if nan else struct.unpack("<f", struct.pack("<I", z3.simplify(z3.fpToIEEEBV(v)).as_long()))[0]
            want = res.outputs[name][k]
            assert (math.isnan(got) and math.isnan(want)) or (got == want and math.copysign(1, got) == math.copysign(1, want)), (name, k, got, want)


# ------------------------------------------------------------------ verdicts


@pytest.fixture(scope="module")
def default_report(tmp_path_factory: pytest.TempPathFactory) -> Report:
    return verify(load_spec(DEFAULT_SPEC), out_dir=tmp_path_factory.mktemp("cex"), runners=replay_runners(False))


def test_default_spec_verifies_clean(default_report: Report) -> None:
    assert default_report.status == 0, default_report.to_text()
    by_prop = {r.prop for r in default_report.results}
    assert {"determinism", "reachability", "invariant", "fault_safety", "fault_recovery", "torque_rate"} <= by_prop
    for r in default_report.results:
        assert r.verdict in ("proved", "n/a"), r.name
        assert r.arithmetic  # every verdict says which number model it used
    inv = [r for r in default_report.results if r.prop == "invariant"]
    assert len(inv) == len(load_spec(DEFAULT_SPEC).invariants) and all(r.method.startswith("k-induction") for r in inv)


def _check_reachability_witnesses(rep: Report) -> int:
    """Every reachability witness replays into its state, a return from elsewhere; the count."""
    n = 0
    for r in rep.results:
        if r.prop != "reachability":
            continue
        m = r.name.split()[1]
        for key, w in r.witnesses.items():
            state, _, kind = key.partition(" ")
            res = replay_python(w)
            names = res.state_names[m]
            assert names[int(res.states[m][w.ticks - 1])] == state, key
            if kind == "(re-entered)":
                assert w.ticks >= 2 and names[int(res.states[m][w.ticks - 2])] != state, key
            n += 1
    return n


def test_default_spec_reachability_witnesses_replay(default_report: Report) -> None:
    assert _check_reachability_witnesses(default_report) > 0
    for r in default_report.results:
        if r.prop == "reachability":  # every machine's initial state is left and entered again
            m = next(mm for mm in load_spec(DEFAULT_SPEC).machines if mm.name == r.name.split()[1])
            assert m.states[m.initial].name in r.data["reentered"], r.detail


def test_default_spec_proves_the_fallback(default_report: Report) -> None:
    """Issue 13's proofs: no torque once a leg has neither source, the rate bound with ramps on
    across a switch, the fallback entered and left again, its guards deterministic."""
    by_name = {r.name: r for r in default_report.results}
    fs = by_name["fault safety"]
    counted = {str(c["framework"]): sorted(g for g, u in row["groups"].items() if u["counted"])
               for row in fs.data["sources"] for c in row["configs"]}
    assert counted["auto"] == ["leg_l", "leg_r"], fs.detail
    assert all(not v for f, v in counted.items() if f != "auto"), fs.detail
    for side in ("l", "r"):
        src = by_name[f"reachability src_{side}"]
        assert "hips" in src.data["reached"] and "feet" in src.data["reentered"], src.detail
        assert by_name[f"determinism src_{side}"].verdict == "proved"
        rate = by_name[f"torque rate tau_{side}"]
        assert rate.verdict == "proved" and rate.data["excluded"] == ["none"], rate.detail
        assert {c["shape"] for c in rate.data["configs"]} == {"linear", "smoothstep", "minjerk", "cosine"}
        assert "a switch between sources included" in rate.detail
    assert by_name["invariant fallback_has_its_source"].verdict == "proved"
    assert not any(r.name.startswith("fault recovery src_") for r in default_report.results)  # a fallback, not a fault


def test_hip_sensors_only_matter_in_the_actuators_velocity_framework() -> None:
    spec = load_spec(DEFAULT_SPEC)
    rel = relevance(spec)
    assert rel is not None
    _, per = rel
    members = next(p for p in spec.params if p.name == "framework").members
    hips = {members.index(f) for f in ("actuators_velocity", "auto") if f in members}
    assert per["hip_vel_l"] and all(env["framework"] in hips for env in per["hip_vel_l"])
    assert per["fsr_l"] and all(members[env["framework"]] != "actuators_velocity" for env in per["fsr_l"])
    assert len(per["emg"]) == len(per["enable"]) == len(members) * 4  # x hip_sign x stance_cross


def test_small_base_verifies_clean() -> None:
    rep = verify(load_spec(SPECS / "small_base.yaml"), runners=replay_runners(False))
    assert rep.status == 0, rep.to_text()
    rate = next(r for r in rep.results if r.prop == "torque_rate")
    assert rate.verdict == "proved" and rate.data["configs"][0]["peak_rate"] == pytest.approx(10.0)


DEFECT_VERDICTS = {
    "overlap": ("determinism", "violated"),
    "unreachable": ("reachability", "violated"),
    "invariant": ("invariant", "violated"),
    "ramp_too_steep": ("torque_rate", "violated"),
    "fault_trap": ("fault_recovery", "violated"),
    "fault_escape": ("fault_safety", "violated"),
    "sources_no_fault": ("fault_safety", "violated"),
    "rate_without_when": ("torque_rate", "violated"),
}


# The ramp-shape choice makes the float proofs of the other properties slow (tens of seconds):
# they are small_base's, so only the one that differs is checked.
DEFECT_ONLY = {"rate_without_when": ("torque_rate",)}


@pytest.mark.parametrize("name", sorted(DEFECT_VERDICTS))
def test_defect_gets_its_verdict_and_a_replaying_counterexample(name: str, tmp_path: Path) -> None:
    spec = load_spec(DEFECTS / f"{name}.yaml")
    use_c = _have_c()
    # Wide solver limits: each defect takes seconds, but a busy machine once left one unknown.
    rep = verify(spec, out_dir=tmp_path, runners=replay_runners(use_c), budget=Budget(query_ms=120_000, property_s=300.0),
                 **({"only": DEFECT_ONLY[name]} if name in DEFECT_ONLY else {}))
    assert rep.status == 1
    prop, verdict = DEFECT_VERDICTS[name]
    failed = rep.failed()
    assert [(r.prop, r.verdict) for r in failed] == [(prop, verdict)], rep.to_text()
    r = failed[0]
    if prop == "reachability":
        assert r.data["unreachable"] == ["locked"] and "proved by k-induction" in r.detail
        return  # absence is shown by the proof; the reached states have witness runs instead
    assert r.witness is not None and r.trace, rep.to_text()
    assert r.replayed.startswith("confirmed"), r.replayed
    if use_c:
        assert "c: " in r.replayed and "c not run" not in r.replayed, r.replayed
    csv_path = Path(r.trace)
    assert csv_path.read_text().splitlines()[0].split(",") == csv_columns(spec)
    assert json.loads(csv_path.with_suffix(".params.json").read_text())["set"] == r.witness.set_args()
    if name == "sources_no_fault":  # both sources dead, in auto, and the torque still flows
        assert r.data["groups"] == ["leg"] and sorted(r.data["inputs"]) == ["force", "hip"], r.detail
        assert "framework=auto" in r.witness.set_args() and "hip invalid" in r.replayed
    if name == "rate_without_when":  # the instant switch is what breaks the bound
        assert r.data["worst"]["shape"] == "none" and "ramp=none" in r.witness.set_args()


# ------------------------------------------------------------------ redundant sources


def _fault_sources(r: Any) -> dict[str, bool]:
    """framework -> whether the group 'leg' counts there, from the fault-safety JSON data."""
    return {str(c["framework"]): row["groups"]["leg"]["counted"] for row in r.data["sources"] for c in row["configs"]}


def test_two_sources_verify_clean_with_the_fallback_and_its_return() -> None:
    rep = verify(load_spec(SPECS / "small_sources.yaml"), runners=replay_runners(False))
    assert rep.status == 0, rep.to_text()
    by_name = {r.name: r for r in rep.results}
    fs = by_name["fault safety"]
    assert fs.verdict == "proved" and _fault_sources(fs) == {"force_only": False, "auto": True}, fs.detail
    assert "framework in {auto}: leg counted (force | hip)" in fs.detail
    assert "framework in {force_only}: leg ignored (only force used)" in fs.detail
    assert by_name["determinism src"].verdict == "proved"  # listed although no two guards compete
    src = by_name["reachability src"]
    assert src.data["reached"] == {"hip": 0} and src.data["reentered"] == {"force": 1}, src.detail
    assert _check_reachability_witnesses(rep) == 6  # hip, force again; stance, swing, fault, idle again
    assert json.loads(rep.to_json())["results"][[r.name for r in rep.results].index("fault safety")]["data"]["sources"]


def test_without_the_source_group_a_dead_force_sensor_alone_must_stop_the_torque(tmp_path: Path) -> None:
    """The same controller without `safety.sources`: in auto the hip carries on while the force
    sensor is dead, which the ordinary rule (each used input alone) refutes with a replaying run."""
    text = (SPECS / "small_sources.yaml").read_text()
    plain = tmp_path / "no_sources.yaml"
    plain.write_text(text.replace("  sources:\n    leg: [force, hip]\n", ""))
    rep = verify(load_spec(plain), out_dir=tmp_path, runners=replay_runners(False), only=("fault_safety",),
                 budget=Budget(query_ms=120_000, property_s=300.0))
    r = rep.results[0]
    assert r.verdict == "violated" and len(r.data["inputs"]) == 1 and "sources" not in r.data, rep.to_text()
    assert r.witness is not None and "framework=auto" in r.witness.set_args()
    assert r.replayed.startswith("confirmed"), r.replayed


def test_a_group_the_torque_does_not_fall_back_on_is_ignored() -> None:
    rep = verify(load_spec(DEFECTS / "sources_unused.yaml"), runners=replay_runners(False), only=("fault_safety",))
    r = rep.results[0]
    assert r.verdict == "proved" and not any(_fault_sources(r).values()), r.detail
    assert "every configuration: leg ignored (only force used)" in r.detail
    assert r.data["sources"][0]["ordinary"] == ["enable", "force"]


def test_a_rate_bound_with_when_leaves_out_the_instant_switch() -> None:
    rep = verify(load_spec(DEFECTS / "rate_when.yaml"), runners=replay_runners(False), only=("torque_rate",))
    r = rep.results[0]
    assert r.verdict == "proved" and r.data["excluded"] == ["none"] and r.data["when"] == "ramp != none", r.detail
    assert [c["shape"] for c in r.data["configs"]] == ["linear", "linear"]
    assert "shapes excluded by it: none" in r.detail


def test_cli_simulate_replays_the_invariant_counterexample(tmp_path: Path) -> None:
    path = DEFECTS / "invariant.yaml"
    rep = verify(load_spec(path), out_dir=tmp_path, only=("invariant",), runners=replay_runners(False))
    r = rep.failed()[0]
    args = ["simulate", str(path), "--trace", r.trace]
    for s in r.witness.set_args() if r.witness else []:
        args += ["--set", s]
    assert cli_main(args) != 0  # simulate exits non-zero when an invariant is violated


def test_run_verify_json_and_status(tmp_path: Path) -> None:
    status, text = run_verify(load_spec(DEFECTS / "ramp_too_steep.yaml"), True, out_dir=tmp_path,
                              runners=replay_runners(False))
    doc = json.loads(text)
    assert status == 1 and doc["status"] == 1
    rate = next(r for r in doc["results"] if r["property"] == "torque_rate")
    assert rate["verdict"] == "violated" and rate["data"]["worst"]["peak_rate"] == pytest.approx(10.0)
    assert any(s.startswith("ramp_ms=") for s in rate["set"])
    status, text = run_verify(load_spec(SPECS / "small_base.yaml"), False, out_dir=None, runners=replay_runners(False))
    assert status == 0 and "all properties hold" in text


def test_a_counterexample_replays_in_the_runners_given(tmp_path: Path) -> None:
    """The verifier runs no simulator of its own: what replays is what it is handed."""
    calls: list[tuple[str, Path]] = []

    def runner(name: str, real: Any) -> Any:
        def run(spec: Any, csv_path: Path, params: Any) -> Any:
            calls.append((name, csv_path))
            return real(spec, csv_path, params)
        return run

    real = replay_runners(False)["python"]

    def broken(spec: Any, csv_path: Path, params: Any) -> Any:
        raise RuntimeError("no compiler here")

    rep = verify(load_spec(DEFECTS / "invariant.yaml"), out_dir=tmp_path, only=("invariant",),
                 runners={"python": runner("python", real), "other": broken})
    r = rep.failed()[0]
    assert r.verdict == "violated" and r.replayed.startswith("confirmed; python: "), r.replayed
    assert "other not run (RuntimeError: no compiler here)" in r.replayed
    assert calls == [("python", Path(r.trace))]
    # With no runner the counterexample is still written, and the report says it was not replayed.
    rep = verify(load_spec(DEFECTS / "invariant.yaml"), out_dir=tmp_path / "none", only=("invariant",))
    assert rep.failed()[0].replayed == "not replayed (no runner given)" and Path(rep.failed()[0].trace).exists()


def test_a_spec_without_safety_section_has_fault_safety_not_applicable(tmp_path: Path) -> None:
    text = (SPECS / "small_base.yaml").read_text()
    no_safety = tmp_path / "no_safety.yaml"
    no_safety.write_text(text.split("\nsafety:")[0] + "\n")
    rep = verify(load_spec(no_safety), runners=replay_runners(False), only=("fault_safety", "torque_rate"))
    verdicts = {r.prop: r.verdict for r in rep.results}
    assert verdicts == {"fault_safety": "n/a", "torque_rate": "n/a"} and rep.status == 0, rep.to_text()
    assert cli_main(["verify", str(no_safety), "--no-c", "-o", str(tmp_path / "cex")]) == 0


# ------------------------------------------------------------------ ramp bounds (CasADi)


def test_casadi_reproduces_the_known_peak_rates() -> None:
    for shape, (got, known) in ramp_bounds.known_peak_factors().items():
        assert got == pytest.approx(known, rel=1e-9), shape
    rate, second = ramp_bounds.peak_rates("minjerk", 0.5, 0.2)
    assert rate == pytest.approx(15 / 8 * 0.5 / 0.2) and second == pytest.approx(10 / math.sqrt(3) * 0.5 / 0.04, rel=1e-6)
    assert ramp_bounds.peak_rates("linear", 1.0, 0.1)[1] == math.inf  # the kink at the ends
    assert ramp_bounds.peak_rates("none", 1.0, 0.1) == (math.inf, math.inf)
    assert ramp_bounds.min_duration_s("cosine", 1.0, math.pi / 2) == pytest.approx(1.0)


# ------------------------------------------------------------------ Frama-C Eva on the generated C


GENERATED_C = ROOT / "generated_c" / "carry_assist.c"


@pytest.mark.skipif(not GENERATED_C.exists(), reason="generated_c/carry_assist.c not generated")
@pytest.mark.parametrize("mode", ["ranged", "any"])
def test_eva_finds_no_alarm_in_the_default_step(mode: str, tmp_path: Path) -> None:
    from gaitspec.verify.framac import run_eva

    # No skip when frama-c is missing: CI installs it, and a silent skip would hide the check.
    assert shutil.which("frama-c"), "frama-c is not installed (apt-get install frama-c-base)"
    res = run_eva(load_spec(DEFAULT_SPEC), GENERATED_C.parent, mode, work=tmp_path)
    assert res.ok, res.log[-3000:]
    assert res.alarms == 0, "\n".join(res.alarm_lines)


@pytest.mark.skipif(not GENERATED_C.exists(), reason="generated_c/carry_assist.c not generated")
def test_eva_harness_catches_a_seeded_out_of_bounds_access(tmp_path: Path) -> None:
    from gaitspec.verify.framac import run_eva

    assert shutil.which("frama-c"), "frama-c is not installed (apt-get install frama-c-base)"
    src = GENERATED_C.read_text()
    assert "in->fsr_l[7]" in src  # the last of the 8 insole sensors: [8] reads past the array
    (tmp_path / "carry_assist.c").write_text(src.replace("in->fsr_l[7]", "in->fsr_l[8]", 1))
    (tmp_path / "carry_assist.h").write_text((GENERATED_C.parent / "carry_assist.h").read_text())
    res = run_eva(load_spec(DEFAULT_SPEC), tmp_path, "ranged", work=tmp_path / "eva")
    assert res.alarms >= 1
