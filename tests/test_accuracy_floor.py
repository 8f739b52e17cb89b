"""The default spec's detection accuracy on the bundled recordings does not regress.

Floors sit a little under what docs/evaluation.md reports for the test subjects (the subjects
the thresholds were not tuned on), so that a change to the spec or the evaluation that costs
accuracy fails here.
"""

from __future__ import annotations

import pytest

from gaitspec import ir
from gaitspec.sim.evaluation.accuracy import accuracy_rows

FLOORS = {  # framework -> (min F1, min recall, max MAE ms)
    "foot_sensors": (0.995, 0.995, 3.0),
    "foot_sensors_2": (0.99, 0.99, 8.0),
    "actuators_velocity": (0.99, 0.99, 25.0),
}


@pytest.fixture(scope="module")
def pooled(default_spec: ir.Spec) -> dict[str, dict[str, object]]:
    return {r.framework: r.events for r in accuracy_rows(default_spec) if r.role == "pooled"}


@pytest.mark.parametrize("framework", sorted(FLOORS))
def test_accuracy_on_test_subjects(pooled: dict[str, dict[str, object]], framework: str) -> None:
    f1_min, recall_min, mae_max = FLOORS[framework]
    ev = pooled[framework]
    assert ev["f1"] >= f1_min, ev
    assert ev["recall"] >= recall_min, ev
    assert ev["error_ms"]["mae"] <= mae_max, ev  # type: ignore[index]
