"""Event matching and the evaluation JSON, on hand-made traces whose answers are worked out by hand."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gaitspec import ir
from gaitspec.errors import UsageError
from gaitspec.sim.evaluation.evaluate import (
    error_stats,
    evaluate,
    format_evaluation,
    match_events,
    pool_blocks,
    score_events,
)
from gaitspec.sim.traces.trace import Trace, make_trace

# Explicit thresholds, so the worked answers do not move with the spec's defaults.
FS = {"framework": "foot_sensors", "fsr_on": 60.0, "fsr_off": 30.0, "debounce_ms": 80.0}


def test_match_pairs_each_event_once() -> None:
    m = match_events(np.array([100, 200, 300]), np.array([103, 195, 260, 302, 400]), 15)
    assert list(m.ref) == [0, 1, 2] and list(m.det) == [0, 1, 3]
    assert list(m.missed) == [] and list(m.extra) == [2, 4]


def test_match_closest_first_and_ties() -> None:
    # Two detections near one reference: the closer one matches, the other is extra.
    m = match_events(np.array([100]), np.array([95, 104]), 15)
    assert list(m.det) == [1] and list(m.extra) == [0]
    # Two references competing for one detection: the closer reference wins, the other is missed.
    m = match_events(np.array([100, 110]), np.array([106]), 15)
    assert list(m.ref) == [1] and list(m.missed) == [0]
    # Equal distance: the earlier detection.
    m = match_events(np.array([100]), np.array([95, 105]), 15)
    assert list(m.det) == [0]
    # Farther than the window: no pair (the window edge itself still matches).
    m = match_events(np.array([100, 200]), np.array([116, 215]), 15)
    assert list(m.ref) == [1] and list(m.missed) == [0] and list(m.extra) == [0]
    # Greedy closest-first keeps the best pair even when a chain would match more loosely.
    m = match_events(np.array([100, 120]), np.array([110, 131]), 15)
    assert list(zip(m.ref, m.det, strict=True)) == [(0, 0), (1, 1)]
    empty = match_events(np.zeros(0), np.array([5]), 15)
    assert len(empty.ref) == 0 and list(empty.extra) == [0]


def test_error_statistics_by_hand() -> None:
    s = error_stats(np.array([10.0, -20.0, 30.0, 0.0]))
    # mean 5; SD sqrt((25 + 625 + 625 + 25) / 3); |e| = 0, 10, 20, 30: p95 = 20 + 0.85 * 10; MAE 15
    assert s == {"mean": 5.0, "sd": pytest.approx(20.817, abs=1e-3), "p95": 28.5, "mae": 15.0}
    assert error_stats(np.zeros(0)) == {"mean": None, "sd": None, "p95": None, "mae": None}


def test_scoring_window() -> None:
    scored = np.zeros(1000, dtype=bool)
    scored[100:985] = True
    ref = np.array([50, 150, 250, 990])
    det = np.array([52, 153, 700, 996])
    block, err = score_events(ref, det, scored, 100.0, 150.0)
    # 50 and 990 lie outside the scored ticks; 153 matches 150 (+30 ms); 700 is extra.
    assert (block["reference"], block["detected"], block["missed"], block["extra"]) == (2, 1, 1, 1)
    assert list(err) == [30.0]
    assert block["f1"] == pytest.approx(2 * 1 / (2 + 1 + 1), abs=1e-3)


def test_pooled_blocks_equal_direct_statistics() -> None:
    a, b = np.array([10.0, 20.0, 35.0]), np.array([-5.0, 0.0])
    blocks = [{"reference": len(x), "detected": len(x), "extra": 0, "error_ms": error_stats(x)} for x in (a, b)]
    p = pool_blocks(blocks)
    both = np.concatenate([a, b])
    assert p["error_ms"]["mean"] == pytest.approx(both.mean(), abs=1e-3)
    assert p["error_ms"]["sd"] == pytest.approx(both.std(ddof=1), abs=1e-2)
    assert p["error_ms"]["mae"] == pytest.approx(np.abs(both).mean(), abs=1e-3)
    assert p["f1"] == 1.0


def _square_walk(spec: ir.Spec) -> Trace:
    """10 s at 100 Hz, period 1 s. Left foot loaded on ticks [10, 70) of each period, its reference
    contact on [13, 68): heel strikes are seen 30 ms early, toe-offs 20 ms late. Right foot loaded on
    [60, 120), reference identical, plus a 100 ms load blip at ticks 530-539 (one extra heel strike
    and one extra toe-off)."""
    n = 1000
    k = np.arange(n) % 100
    left = (k >= 10) & (k < 70)
    right = (k >= 60) | (k < 20)
    right[:60] = False
    right[530:540] = True
    fsr_l = np.zeros((n, 8))
    fsr_r = np.zeros((n, 8))
    fsr_l[left, 0] = 400.0
    fsr_r[right, 6] = 400.0
    tr = make_trace(spec, {"fsr_l": fsr_l, "fsr_r": fsr_r, "emg": np.full(n, 0.5), "enable": np.ones(n)})
    ref_r = right.copy()
    ref_r[530:540] = False
    tr.reference = {"contact_l": ((k >= 13) & (k < 68)).astype(float), "contact_r": ref_r.astype(float)}
    tr.source = "square walk"
    return tr


def test_evaluate_hand_made_walk(default_spec: ir.Spec) -> None:
    ev = evaluate(default_spec, _square_walk(default_spec), FS)
    json.dumps(ev)  # JSON-able
    assert ev["framework"] == "foot_sensors"
    left, right = ev["legs"]["left"], ev["legs"]["right"]
    # Scored: ticks 100 .. 984. Left heel strikes at 113, 213, ..., 913 and toe-offs at 168 .. 968.
    hs, to = left["heel_strike"], left["toe_off"]
    assert (hs["reference"], hs["detected"], hs["missed"], hs["extra"]) == (9, 9, 0, 0)
    assert hs["error_ms"] == {"mean": -30.0, "sd": 0.0, "p95": 30.0, "mae": 30.0}
    assert (to["reference"], to["detected"], to["missed"], to["extra"]) == (9, 9, 0, 0)
    assert to["error_ms"] == {"mean": 20.0, "sd": 0.0, "p95": 20.0, "mae": 20.0}
    # 3 + 2 wrong ticks per 100-tick stride, over ticks 100 .. 999.
    assert left["phase_accuracy"] == pytest.approx(1 - 45 / 900, abs=1e-3)
    # Right: heel strikes 160 .. 960, toe-offs 120 .. 920, all exact; the blip adds one of each.
    hs, to = right["heel_strike"], right["toe_off"]
    assert (hs["reference"], hs["detected"], hs["missed"], hs["extra"]) == (9, 9, 0, 1)
    assert (to["reference"], to["detected"], to["missed"], to["extra"]) == (9, 9, 0, 1)
    assert hs["error_ms"]["mae"] == 0.0 and hs["f1"] == pytest.approx(18 / 19, abs=1e-3)
    assert right["phase_accuracy"] == pytest.approx(1 - 10 / 900, abs=1e-3)
    o = ev["overall"]
    assert (o["reference"], o["detected"], o["extra"]) == (36, 36, 2)
    assert o["error_ms"]["mae"] == pytest.approx((9 * 30 + 9 * 20) / 36, abs=1e-3)
    states = ev["gait_states"]
    assert set(states) == {"disabled", "double_stance", "single_stance_l", "single_stance_r", "fault"}
    assert sum(v["fraction"] for v in states.values()) == pytest.approx(1.0, abs=1e-2)
    assert states["fault"]["time_s"] == 0.0
    text = format_evaluation(ev)
    assert "heel strike" in text and "toe-off" in text and "square walk" in text


def test_evaluate_rules_out_bad_inputs(default_spec: ir.Spec) -> None:
    tr = _square_walk(default_spec)
    tr.rate_hz = 200.0
    with pytest.raises(UsageError, match="200 Hz"):
        evaluate(default_spec, tr, FS)
    tr = _square_walk(default_spec)
    tr.reference = {}
    with pytest.raises(UsageError, match="contact_l"):
        evaluate(default_spec, tr, FS)


def test_unknown_reference_is_not_scored(default_spec: ir.Spec) -> None:
    tr = _square_walk(default_spec)
    ref = tr.reference["contact_l"].copy()
    ref[400:600] = np.nan  # strides 4 and 5 unknown
    tr.reference["contact_l"] = ref
    left = evaluate(default_spec, tr, FS)["legs"]["left"]
    assert left["heel_strike"]["reference"] == 7 and left["heel_strike"]["extra"] == 0
    assert left["phase_accuracy"] == pytest.approx(1 - 35 / 700, abs=1e-3)
