"""Committed generated files must be exactly what the committed spec generates today."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gaitspec import GENERATOR_FORMAT
from gaitspec.backends.python_model import generate_python
from gaitspec.frontend import load_spec
from gaitspec.sim.traces.runner import load_model_file, run_python
from gaitspec.sim.traces.tracefile import load_trace

from .conftest import DEFAULT_SPEC, ROOT

MODEL = ROOT / "python_sim" / "models" / "carry_assist.py"


def test_committed_python_model_is_current() -> None:
    spec = load_spec(DEFAULT_SPEC)
    assert MODEL.read_text() == generate_python(spec, "spec/carry_assist.yaml"), (
        "python_sim/models/carry_assist.py is stale: run "
        "`gaitspec generate spec/carry_assist.yaml --c-dir generated_c --py-dir python_sim/models`")


def test_committed_model_runs_like_the_fresh_one(tmp_path: Path) -> None:
    spec = load_spec(DEFAULT_SPEC)
    trace = load_trace(spec, ROOT / "python_sim" / "data" / "gaitpdb_GaCo02_01.csv").slice(0, 800)
    committed = run_python(spec, trace, model=load_model_file(MODEL))
    fresh = run_python(spec, trace)
    for name in committed.outputs:
        assert np.array_equal(committed.outputs[name], fresh.outputs[name])


def test_model_of_another_format_is_refused(tmp_path: Path) -> None:
    import pytest

    old = tmp_path / "old_model.py"
    old.write_text(MODEL.read_text().replace(f"GENERATOR_FORMAT = {GENERATOR_FORMAT}", "GENERATOR_FORMAT = 0"))
    with pytest.raises(RuntimeError, match="regenerate"):
        load_model_file(old)


def test_controller_api_steps_one_tick_at_a_time() -> None:
    model = load_model_file(MODEL)
    ctl = model.Controller(k_myo=20.0, framework="foot_sensors")
    loaded = {"fsr_l": [100.0] * 8, "fsr_r": [100.0] * 8, "hip_vel_l": 0.0, "hip_vel_r": 0.0, "emg": 0.5, "enable": True}
    out, states = ctl.step(loaded)
    assert states == {"src_l": "feet", "src_r": "feet", "leg_l": "stance", "leg_r": "stance", "gait": "double_stance"}
    assert out["tau_l"] == 5.0 and out["tau_r"] == 5.0
    out, states = ctl.step({**loaded, "emg_age_ms": 500})
    assert states["gait"] == "fault" and out["tau_l"] == 0.0
    ctl.reset()
    assert ctl.step(loaded)[1]["gait"] == "double_stance"
