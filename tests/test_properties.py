"""Properties of the default spec's reference model over random parameters and traces."""

from __future__ import annotations

from typing import Any

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from gaitspec import ir
from gaitspec.frontend import load_spec
from gaitspec.semantics import ms_to_ticks
from gaitspec.sim.traces.runner import run_python
from gaitspec.sim.traces.trace import Trace

from .conftest import DEFAULT_SPEC
from .strategies import params_for, traces_for

SPEC = load_spec(DEFAULT_SPEC)


def _input_bad(spec: ir.Spec, trace: Trace, params: dict[str, Any]) -> np.ndarray:
    """Ticks where an input the chosen framework needs is stale, NaN or out of range (auto: a
    leg's insole and the hips both; a stuck insole, also a fault there, is not modelled)."""
    invalid = {i.name: _invalid(i, trace) for i in spec.inputs}
    bad = invalid["emg"] | invalid["enable"]
    hips = invalid["hip_vel_l"] | invalid["hip_vel_r"]
    if params["framework"] == "actuators_velocity":
        return bad | hips
    if params["framework"] == "auto":
        return bad | (invalid["fsr_l"] & hips) | (invalid["fsr_r"] & hips)
    return bad | invalid["fsr_l"] | invalid["fsr_r"]


def _invalid(i: ir.Input, trace: Trace) -> np.ndarray:
    bad = trace.ages_ms[i.name] > i.fresh_ms
    if i.kind is ir.Ty.REAL:
        v = trace.values[i.name].astype(np.float32)
        v = v if v.ndim == 2 else v[:, None]
        with np.errstate(invalid="ignore"):
            bad |= ~np.all((v >= np.float32(i.lo)) & (v <= np.float32(i.hi)), axis=1)
    return bad


@given(st.data())
def test_torque_properties(data: st.DataObject) -> None:
    params = data.draw(params_for(SPEC))
    trace = data.draw(traces_for(SPEC))
    r = run_python(SPEC, trace, params)
    k_l, k_r = r.outputs["k_l"], r.outputs["k_r"]
    tau_l, tau_r = r.outputs["tau_l"], r.outputs["tau_r"]
    k_myo = float(np.float32(params["k_myo"]))
    # allocation factors within [0, 1]; |torque| <= K_myo
    assert np.all((k_l >= 0) & (k_l <= 1) & (k_r >= 0) & (k_r <= 1))
    assert np.all(np.abs(tau_l) <= k_myo) and np.all(np.abs(tau_r) <= k_myo)
    # a stale, NaN or out-of-range input that the framework needs gives zero torque at once
    bad = _input_bad(SPEC, trace, params)
    assert np.all(tau_l[bad] == 0) and np.all(tau_r[bad] == 0)
    gait = r.states["gait"]
    names = r.state_names["gait"]
    assert np.all(gait[bad] == names.index("fault"))
    # the swing leg's torque is 0 once its ramp-off has ended (K_swing = 0)
    if params["k_swing"] == 0:
        off = ms_to_ticks(float(np.float32(params["ramp_off_ms"])), SPEC.rate_hz) if params["ramp"] != "none" else 0
        for state, tau in (("single_stance_l", tau_r), ("single_stance_r", tau_l)):
            run = 0
            for k in range(trace.ticks):
                run = run + 1 if gait[k] == names.index(state) else 0
                if run > off:
                    assert tau[k] == 0, (state, k)
    # and the spec's own invariants hold on every tick
    assert r.violated == []
