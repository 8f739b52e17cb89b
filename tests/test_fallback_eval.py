"""The sensor fallback measured: fault injection into any trace, the fallback report, the CLI's
--fault, and the composite recordings (real insoles with real hip velocity on the same strides)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gaitspec import ir
from gaitspec.cli import main
from gaitspec.errors import UsageError
from gaitspec.frontend import load_spec
from gaitspec.sim.evaluation.evaluate import evaluate
from gaitspec.sim.evaluation.fallback import fallback_report, fault_ticks, inject
from gaitspec.sim.evaluation.gaitstats import contact_mask, edges
from gaitspec.sim.synthetic import GaitParams, SensorFault, synthetic_trace, write_csv
from gaitspec.sim.traces.composite import composite_trace
from gaitspec.sim.traces.trace import Trace
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace

from .conftest import DEFAULT_SPEC


@pytest.fixture(scope="module")
def spec() -> ir.Spec:
    return load_spec(DEFAULT_SPEC)


@pytest.fixture(scope="module")
def walk(spec: ir.Spec) -> Trace:
    """20 s carrying 10 kg (a torque of a few Nm), fault free."""
    return synthetic_trace(spec, GaitParams(duration_s=20.0, load_kg=10.0), seed=3)


def _param(spec: ir.Spec, name: str) -> float:
    return next(p.default for p in spec.params if p.name == name)


def test_injection_per_kind(spec: ir.Spec, walk: Trace) -> None:
    before = {k: v.copy() for k, v in walk.values.items()}
    faults = {
        "dropout": SensorFault(5.0, 1.0, "fsr_l", "dropout"),
        "nan": SensorFault(5.0, 1.0, "fsr_l", "nan", element=2),
        "spike": SensorFault(5.0, 1.0, "fsr_l", "spike", element=6),
        "stuck": SensorFault(5.0, 1.0, "fsr_l", "stuck"),
        "stuck_value": SensorFault(5.0, 1.0, "fsr_l", "stuck", element=1, value=250.0),
        "zero": SensorFault(5.0, 1.0, "fsr_l", "zero"),
    }
    k0, k1 = fault_ticks(walk, faults["nan"])
    assert (k0, k1) == (500, 600)
    orig = walk.values["fsr_l"]
    for kind, f in faults.items():
        tr = inject(spec, walk, [f])
        v, age = tr.values["fsr_l"], tr.ages_ms["fsr_l"]
        assert np.array_equal(v[:k0], orig[:k0]) and np.array_equal(v[k1:], orig[k1:]), kind  # only the window
        assert np.array_equal(tr.values["fsr_r"], walk.values["fsr_r"])
        if kind == "dropout":  # held and ageing: stale after fresh_ms
            assert (v[k0:k1] == orig[k0 - 1]).all() and list(age[k0:k0 + 3]) == [10, 20, 30]
            continue
        assert (age == 0).all(), kind  # the other kinds stay fresh
        window = v[k0:k1]
        if kind == "nan":
            assert np.isnan(window[:, 2]).all() and not np.isnan(np.delete(window, 2, axis=1)).any()
        elif kind == "spike":
            assert (window[:, 6] == 6000.0).all() and (np.delete(window, 6, axis=1) == orig[k0:k1][:, [0, 1, 2, 3, 4, 5, 7]]).all()
        elif kind == "stuck":  # frozen at what it read at the onset: every element, every tick
            assert (window == orig[k0]).all() and np.ptp(orig[k0:k1], axis=0).max() > 10.0
        elif kind == "stuck_value":
            assert (window[:, 1] == 250.0).all() and np.array_equal(np.delete(window, 1, axis=1), np.delete(orig[k0:k1], 1, axis=1))
        else:
            assert (window == 0.0).all()
    for k, v in before.items():  # the trace given is left as it was
        assert np.array_equal(v, walk.values[k], equal_nan=True)
    for bad, message in ((SensorFault(25.0, 1.0, "fsr_l", "nan"), "starts outside the trace"),
                         (SensorFault(5.0, 1.0, "fsr_x", "nan"), "no such input")):
        with pytest.raises(UsageError, match=message):
            inject(spec, walk, [bad])


def test_report_on_a_known_nan_fault(spec: ir.Spec, walk: Trace) -> None:
    rep = fallback_report(spec, walk, [SensorFault(6.0, 6.0, "fsr_l", "nan", element=3)])
    f = rep.faults[0]
    left, right = f.legs
    assert left.leg == "left" and left.switch_ms is not None and left.switch_ms <= 1000.0 / spec.rate_hz  # within a tick
    assert right.switch_ms is None  # its insole is fine
    return_ms = _param(spec, "return_ms")
    assert left.return_ms is not None and return_ms <= left.return_ms <= return_ms + 2 * 1000.0 / spec.rate_hz
    assert f.fault_state_ms == 0.0  # no fault state in auto: the hips carry the leg
    assert f.fault_state_ms_fault_to_zero > 10_000.0  # foot_sensors faults and stays there
    assert f.assist_fault_to_zero == 0.0 and f.assist_fault_to_zero_after == 0.0
    assert f.assist_kept is not None and f.assist_kept > 0.8
    during = left.accuracy["during"]
    assert during.reference >= 8 and during.f1 is not None and during.f1 >= 0.9  # the hip rules find the events
    assert left.accuracy_no_fault["during"].f1 == 1.0
    assert left.accuracy["before"] == left.accuracy_no_fault["before"]  # the same run before the onset
    d = rep.to_dict()
    assert json.loads(json.dumps(d))["faults"][0]["legs"][0]["switch_ms"] == left.switch_ms
    assert "fsr_l:nan@6+6:3" in rep.format()


def test_report_on_a_frozen_insole(spec: ir.Spec, walk: Trace) -> None:
    """A zeroed insole is valid but still: the leg switches after about stuck_ms."""
    rep = fallback_report(spec, walk, [SensorFault(6.0, 5.0, "fsr_r", "zero")], {"ramp": "minjerk"})
    f = rep.faults[0]
    right = f.legs[1]
    stuck_ms = _param(spec, "stuck_ms")
    assert right.switch_ms is not None and stuck_ms - 500.0 <= right.switch_ms <= stuck_ms + 20.0
    assert f.fault_state_ms == 0.0 and f.assist_kept is not None and f.assist_kept > 0.8
    # With ramps, a switch is no steeper than the ramps' own steps of the fault-free walk.
    assert f.max_step_nm is not None and f.max_step_nm <= rep.no_fault_max_step_nm + 1e-6


@pytest.mark.parametrize("fault, where, message", [
    ("fsr_l:nan", 10, "expected INPUT:KIND"),
    ("fsr_x:nan@2+1", 1, "no input 'fsr_x'; did you mean"),
    ("fsr_l:melt@2", 7, "unknown fault kind 'melt'"),
    ("fsr_l:nan@30+1", 11, "START 30 s is outside the trace"),
    ("fsr_l:nan@2+9", 13, "the fault ends at 11 s, after the trace"),
    ("fsr_l:nan@2+1:8", 15, "ELEMENT must be an index 0 to 7"),
])
def test_cli_fault_errors_are_located(spec: ir.Spec, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                      fault: str, where: int, message: str) -> None:
    csv = tmp_path / "walk.csv"
    write_csv(spec, synthetic_trace(spec, GaitParams(duration_s=4.0), seed=1), csv)
    status = main(["evaluate", str(DEFAULT_SPEC), "--trace", str(csv), "--fault", "fsr_r:zero@1+1", "--fault", fault])
    err = capsys.readouterr().err
    assert status == 2 and "Traceback" not in err
    assert err.startswith(f"--fault:2:{where}: error: ") and message in err, err
    assert f"  {fault}\n" in err and err.rstrip().endswith("^")


def test_cli_reports_the_fallback(spec: ir.Spec, walk: Trace, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv = tmp_path / "walk.csv"
    write_csv(spec, walk, csv)
    assert main(["evaluate", str(DEFAULT_SPEC), "--trace", str(csv), "--fault", "fsr_l:nan@6+6:3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["legs"]["left"]["heel_strike"]["f1"] is not None  # the usual evaluation, then the fallback
    f = out["fallback"]["faults"][0]
    assert f["fault"] == "fsr_l:nan@6+6:3" and f["legs"][0]["switch_ms"] <= 10.0 and f["fault_state_ms"] == 0.0


def test_composite_strides_agree(spec: ir.Spec) -> None:
    """Insole contacts and hip events belong to the same strides, on every stride."""
    tr = composite_trace(spec, "gaitpdb_GaCo01_01.csv", "gaitprint_healthy_young.csv")
    assert "gaitpdb_GaCo01_01.csv" in tr.source and "gaitprint_healthy_young.csv" in tr.source
    ms = 1000.0 / tr.rate_hz
    for leg, other in (("l", "r"), ("r", "l")):
        hs = edges(contact_mask(tr.reference[f"contact_{leg}"]))[0]
        hip_hs = edges(contact_mask(tr.reference[f"hips_contact_{leg}"]))[0]
        inner = hs[(hs > 1) & (hs < tr.ticks - 2)]
        near = np.abs(hip_hs[:, None] - inner[None, :]).min(axis=0)
        assert near.max() <= 1, leg  # the GaitPrint heel contact lands on the gaitpdb one, stride by stride
        assert (tr.ages_ms[f"hip_vel_{leg}"] == 0).all() and np.isfinite(tr.values[f"hip_vel_{leg}"]).all()
        # The hip event of the rule that starts stance (the contralateral upward zero crossing)
        # falls within a few ticks of every gaitpdb heel strike of this leg.
        v = tr.values[f"hip_vel_{other}"]
        up = np.flatnonzero((v[:-1] <= 0) & (v[1:] > 0)) + 1
        off = np.array([np.abs(up - k).min() for k in inner]) * ms
        assert np.median(off) <= 40.0 and np.percentile(off, 90) <= 100.0, (leg, np.median(off))


def test_composite_hip_accuracy_is_gaitprints_own(spec: ir.Spec) -> None:
    """The hip-only rules on the composite, scored against the gaitpdb contact, come close to
    their accuracy on the GaitPrint walk itself (scored against its own contact)."""
    av = {"framework": "actuators_velocity"}
    comp = evaluate(spec, composite_trace(spec, "gaitpdb_GaCo01_01.csv", "gaitprint_healthy_young.csv"), av)["overall"]
    own = evaluate(spec, load_trace(spec, bundled_recording("gaitprint_healthy_young.csv"), warn=lambda _m: None), av)["overall"]
    assert own["f1"] >= 0.98 and comp["f1"] >= 0.95
    assert comp["error_ms"]["mae"] <= 2.0 * own["error_ms"]["mae"]
