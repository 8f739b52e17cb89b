"""The default spec's detection accuracy on the bundled recordings (whole records) does not regress.

Floors sit a little under what docs/evaluation.md reports for the test subjects (the subjects
the defaults were not tuned on), so that a change to the spec or the evaluation that costs
accuracy fails here. The 2-sensor variant must also hold its accuracy, per leg and event, on
insoles that read half or twice the recorded forces: its thresholds follow the foot's own load.
"""

from __future__ import annotations

from typing import Any

import pytest

from gaitspec import ir
from gaitspec.sim.evaluation.accuracy import SPLITS, TraceLoader, bundled_loader
from gaitspec.sim.evaluation.evaluate import EVENTS, evaluate, pool_blocks
from gaitspec.sim.evaluation.robustness import PERTURBATIONS, robustness_rows

FLOORS = {  # framework -> (min F1, min recall, max MAE ms), test subjects pooled
    "foot_sensors": (0.995, 0.995, 2.5),
    "foot_sensors_2": (0.995, 0.995, 5.0),
    "actuators_velocity": (0.99, 0.99, 25.0),
}
PER_LEG_F1 = {"foot_sensors": 0.995, "foot_sensors_2": 0.99}  # every leg and event of every test subject


@pytest.fixture(scope="module")
def load(default_spec: ir.Spec) -> TraceLoader:
    return bundled_loader(default_spec)


@pytest.fixture(scope="module")
def test_runs(default_spec: ir.Spec, load: TraceLoader) -> dict[str, list[dict[str, Any]]]:
    return {s.framework: [evaluate(default_spec, load(r), {"framework": s.framework}) for r in s.test] for s in SPLITS}


def _pooled(evs: list[dict[str, Any]]) -> dict[str, Any]:
    return pool_blocks([ev["legs"][s][k] for ev in evs for s in ("left", "right") for k, _ in EVENTS])


@pytest.mark.parametrize("framework", sorted(FLOORS))
def test_accuracy_on_test_subjects(test_runs: dict[str, list[dict[str, Any]]], framework: str) -> None:
    f1_min, recall_min, mae_max = FLOORS[framework]
    ev = _pooled(test_runs[framework])
    assert ev["f1"] >= f1_min, ev
    assert ev["recall"] >= recall_min, ev
    assert ev["error_ms"]["mae"] <= mae_max, ev


@pytest.mark.parametrize("framework", sorted(PER_LEG_F1))
def test_every_leg_and_event_on_test_subjects(test_runs: dict[str, list[dict[str, Any]]], framework: str) -> None:
    for ev in test_runs[framework]:
        for side in ("left", "right"):
            for kind, _ in EVENTS:
                block = ev["legs"][side][kind]
                assert block["f1"] >= PER_LEG_F1[framework], (ev["trace"], side, kind, block)


def test_two_sensor_variant_holds_on_scaled_insoles(default_spec: ir.Spec, load: TraceLoader) -> None:
    scaled = tuple(p for p in PERTURBATIONS if p.name in ("all forces x0.5", "all forces x2"))
    assert len(scaled) == 2
    rows = robustness_rows(default_spec, ("foot_sensors_2",), perturbations=scaled, load=load)
    for r in rows:
        assert r.worst_f1 >= 0.99, r
        assert r.events["error_ms"]["mae"] <= 5.0, r
