"""Hand-computed expectations for every state and transition of spec/carry_assist.yaml."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from gaitspec import ir
from gaitspec.sim.traces.runner import run_python
from gaitspec.sim.traces.trace import RunResult, make_trace

LOADED, EMPTY = 100.0, 0.0  # per sensor: a cluster of four then carries 400 N or nothing


class Walk:
    """Per-tick inputs for the default spec, edited tick range by tick range."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.fsr_l = np.full((n, 8), LOADED)
        self.fsr_r = np.full((n, 8), LOADED)
        self.hip_l = np.zeros(n)
        self.hip_r = np.zeros(n)
        self.emg = np.full(n, 0.5)
        self.enable = np.ones(n)
        self.ages: dict[str, np.ndarray] = {}

    def age(self, name: str, start: int, stop: int, ms: int) -> None:
        a = self.ages.setdefault(name, np.zeros(self.n, dtype=np.uint32))
        a[start:stop] = ms

    def run(self, spec: ir.Spec, **params: Any) -> RunResult:
        cols: dict[str, np.ndarray] = {
            "fsr_l": self.fsr_l, "fsr_r": self.fsr_r, "hip_vel_l": self.hip_l, "hip_vel_r": self.hip_r,
            "emg": self.emg, "enable": self.enable,
        }
        cols.update({f"{k}_age_ms": v for k, v in self.ages.items()})
        return run_python(spec, make_trace(spec, cols), params)


def states(r: RunResult, machine: str) -> list[str]:
    names = r.state_names[machine]
    return [names[i] for i in r.states[machine]]


def first_tick(r: RunResult, machine: str, state: str, after: int = 0) -> int:
    seq = states(r, machine)
    return next(k for k in range(after, len(seq)) if seq[k] == state)


# ------------------------------------------------------------------ foot sensors


def test_startup_double_stance_and_torque(default_spec: ir.Spec) -> None:
    r = Walk(10).run(default_spec)
    # Tick 0: enable is held and both feet are loaded, so the gait machine leaves `disabled`
    # at once and outputs use the post-transition state.
    assert states(r, "gait")[0] == "double_stance"
    # tau_exo = 10 Nm * 0.5 = 5 Nm; each leg gets 0.5 of it
    assert r.outputs["tau_l"][0] == 2.5 and r.outputs["tau_r"][0] == 2.5
    assert r.outputs["k_l"][0] == 0.5


def test_toe_off_heel_strike_and_debounce(default_spec: ir.Spec) -> None:
    w = Walk(60)
    w.fsr_l[20:25] = EMPTY  # left toe-off at 20, reloaded at 25
    r = w.run(default_spec)
    leg = states(r, "leg_l")
    assert leg[19] == "stance" and leg[20] == "swing"
    assert states(r, "gait")[20] == "single_stance_r"
    assert r.outputs["tau_l"][20] == 0.0 and r.outputs["tau_r"][20] == 2.5
    # debounce 100 ms = 10 ticks in swing: entered at 20, so stance can return at tick 30 only
    assert leg[29] == "swing" and leg[30] == "stance"
    assert states(r, "gait")[30] == "double_stance"


def test_right_single_stance_and_single_factor(default_spec: ir.Spec) -> None:
    w = Walk(40)
    w.fsr_r[15:30] = EMPTY
    r = w.run(default_spec, k_single=1.0)
    assert states(r, "gait")[15] == "single_stance_l"
    assert r.outputs["tau_l"][15] == 5.0 and r.outputs["tau_r"][15] == 0.0  # k_single = 1: whole torque


def test_hysteresis_between_thresholds(default_spec: ir.Spec) -> None:
    w = Walk(80)
    w.fsr_l[10:30] = 13.0  # clusters 52 N, total 104 N: not above fsr_on 110, not below fsr_off 100
    w.fsr_l[30:50] = 12.0  # total 96 N: swing
    w.fsr_l[50:80] = 13.0  # 104 N again: stays in swing
    r = w.run(default_spec)
    leg = states(r, "leg_l")
    assert set(leg[10:30]) == {"stance"}
    assert leg[30] == "swing" and set(leg[30:80]) == {"swing"}


def test_either_cluster_starts_stance(default_spec: ir.Spec) -> None:
    for cluster in (slice(0, 4), slice(4, 8)):
        w = Walk(40)
        w.fsr_l[10:] = EMPTY
        w.fsr_l[25:, cluster] = 30.0  # one cluster at 120 N > fsr_on
        r = w.run(default_spec)
        assert states(r, "leg_l")[25] == "stance"


def test_two_sensor_variant_reads_heel_and_metatarsal_only(default_spec: ir.Spec) -> None:
    w = Walk(40)
    w.fsr_l[10:, :] = 200.0
    w.fsr_l[10:, 0] = 0.0  # heel sensor
    w.fsr_l[10:, 6] = 0.0  # metatarsal sensor
    assert states(w.run(default_spec, framework="foot_sensors_2"), "leg_l")[10] == "swing"
    assert states(w.run(default_spec, framework="foot_sensors"), "leg_l")[10] == "stance"
    # The thresholds follow the foot's mean load (fsr2_avg_ms 1000: alpha = 10 / 1010 per stage),
    # 200 N over ticks 0-9 then 0: at tick 30 it is ~196 N, so stance needs fsr2_on 0.4 of it, ~78 N.
    w.fsr_l[30:, 6] = 90.0
    assert states(w.run(default_spec, framework="foot_sensors_2"), "leg_l")[30] == "stance"
    w.fsr_l[30:, 6] = 70.0
    assert states(w.run(default_spec, framework="foot_sensors_2"), "leg_l")[30] == "swing"
    # Ten times the load, ten times the threshold: 700 N is not enough, 900 N is.
    w.fsr_l[:10, :] = 1000.0
    w.fsr_l[30:, 6] = 700.0
    assert states(w.run(default_spec, framework="foot_sensors_2"), "leg_l")[30] == "swing"
    w.fsr_l[30:, 6] = 900.0
    assert states(w.run(default_spec, framework="foot_sensors_2"), "leg_l")[30] == "stance"


# ------------------------------------------------------------------ faults and enable


@pytest.mark.parametrize("bad", ["nan", "inf", "range", "stale"])
def test_fault_gives_zero_torque_then_explicit_reenable(default_spec: ir.Spec, bad: str) -> None:
    w = Walk(70)
    if bad == "nan":
        w.fsr_l[40, 3] = np.nan
    elif bad == "inf":
        w.fsr_l[40, 3] = np.inf
    elif bad == "range":
        w.fsr_l[40, 3] = 3000.5
    else:
        w.age("fsr_l", 40, 41, 31)  # the deadline is 30 ms
    w.enable[50:55] = 0
    r = w.run(default_spec)
    g = states(r, "gait")
    assert g[39] == "double_stance" and g[40] == "fault"
    assert r.outputs["tau_l"][40] == 0.0 and r.outputs["tau_r"][40] == 0.0
    # inputs are good again at 41, but the fault holds until enable is released ...
    assert set(g[41:50]) == {"fault"} and set(r.outputs["tau_l"][41:50]) == {0.0}
    assert g[50] == "disabled"
    # ... and pressed again
    assert g[55] == "double_stance" and r.outputs["tau_l"][55] == 2.5


def test_boundary_values_are_valid(default_spec: ir.Spec) -> None:
    w = Walk(20)
    w.fsr_l[5, 3] = 3000.0
    w.age("fsr_l", 6, 7, 30)
    w.emg[8] = 1.0
    r = w.run(default_spec)
    assert "fault" not in states(r, "gait")


def test_framework_needs_only_its_own_inputs(default_spec: ir.Spec) -> None:
    w = Walk(20)
    w.age("hip_vel_l", 0, 20, 4294967295)  # no hip data at all
    assert "fault" not in states(w.run(default_spec), "gait")
    assert states(w.run(default_spec, framework="actuators_velocity"), "gait")[0] == "fault"
    w2 = Walk(20)
    w2.age("fsr_r", 0, 20, 4294967295)
    assert "fault" not in states(w2.run(default_spec, framework="actuators_velocity"), "gait")


def test_disabled_until_enabled(default_spec: ir.Spec) -> None:
    w = Walk(20)
    w.enable[:10] = 0
    r = w.run(default_spec)
    g = states(r, "gait")
    assert set(g[:10]) == {"disabled"} and g[10] == "double_stance"
    assert set(r.outputs["tau_l"][:10]) == {0.0}
    w.enable[15:] = 0
    assert states(w.run(default_spec), "gait")[15] == "disabled"


def test_emg_normalised_and_clamped(default_spec: ir.Spec) -> None:
    w = Walk(5)
    w.emg[:] = 0.8
    r = w.run(default_spec, emg_max=0.5)  # 0.8 / 0.5 clamps to 1 -> tau_exo = K_myo = 10
    assert r.outputs["tau_l"][0] == 5.0
    r = w.run(default_spec, k_myo=20.0)
    assert r.outputs["tau_l"][0] == pytest.approx(8.0, abs=1e-6)


# ------------------------------------------------------------------ actuators velocity

AV = {"framework": "actuators_velocity", "hip_lp_ms": 0.0, "debounce_ms": 0.0, "peak_min": 20.0}


def test_contralateral_upward_zero_crossing_starts_stance(default_spec: ir.Spec) -> None:
    w = Walk(30)
    w.hip_l[:] = [0, 10, 30, 50, 40] + [-20] * 25  # left peak at tick 3, seen at tick 4
    w.hip_r[:] = -30.0
    w.hip_r[12:] = 25.0  # right hip starts flexing at 12: upward zero crossing
    r = w.run(default_spec, **AV)
    leg = states(r, "leg_l")
    assert leg[3] == "stance" and leg[4] == "swing"  # the peak is known one tick late
    assert leg[11] == "swing" and leg[12] == "stance"


def test_peak_below_minimum_does_not_start_swing(default_spec: ir.Spec) -> None:
    w = Walk(10)
    w.hip_l[:] = [0, 5, 15, 10, 0, 0, 0, 0, 0, 0]  # 15 deg/s < peak_min 20
    assert "swing" not in states(w.run(default_spec, **AV), "leg_l")


def test_downward_crossing_and_sign_convention(default_spec: ir.Spec) -> None:
    w = Walk(30)
    w.hip_l[:] = [0, 10, 30, 50, 40] + [-20] * 25
    w.hip_r[:] = 30.0
    w.hip_r[12:] = -25.0
    r = w.run(default_spec, stance_cross="downward", **AV)
    assert states(r, "leg_l")[12] == "stance"
    # extension-positive encoders: the same motion recorded with the opposite sign
    w.hip_l *= -1
    w.hip_r *= -1
    r = w.run(default_spec, hip_sign="extension_positive", stance_cross="downward", **AV)
    leg = states(r, "leg_l")
    assert leg[4] == "swing" and leg[12] == "stance"


def test_hip_lowpass_coefficient(default_spec: ir.Spec) -> None:
    # hip_lp_ms 10 at 100 Hz: alpha = 10 / (10 + 10) = 0.5; a step of 40 is seen as 20, 30, 35
    w = Walk(4)
    w.hip_l[:] = [0, 40, 40, 40]
    w.hip_r[:] = [0, 0, 0, 0]
    params = {"framework": "actuators_velocity", "peak_min": 25.0, "debounce_ms": 0.0, "hip_lp_ms": 10.0}
    r = w.run(default_spec, **params)
    assert states(r, "leg_l") == ["stance"] * 4  # filtered 0, 20, 30, 35: rising, no peak
    w.hip_l[:] = [0, 40, 0, 0]  # filtered 0, 20, 10: a peak of 20 < 25
    assert "swing" not in states(w.run(default_spec, **params), "leg_l")
    w.hip_l[:] = [0, 60, 0, 0]  # filtered 0, 30, 15: a peak of 30 >= 25 at tick 1, seen at 2
    assert states(w.run(default_spec, **params), "leg_l")[2] == "swing"


# ------------------------------------------------------------------ ramps


def _ramp_down(default_spec: ir.Spec, shape: str, on_ms: float = 50, off_ms: float = 50) -> np.ndarray:
    w = Walk(40)
    w.fsr_l[10:] = EMPTY  # left swing from tick 10: k_l ramps 0.5 -> 0
    r = w.run(default_spec, ramp=shape, ramp_on_ms=on_ms, ramp_off_ms=off_ms, debounce_ms=0.0)
    return r.outputs["k_l"]


@pytest.mark.parametrize(("shape", "expected"), [
    # k_l = 0.5 - 0.5 * shape(s), s = 1/5 .. 5/5 for off_ms = 50 ms = 5 ticks
    ("none", [0.0, 0.0, 0.0, 0.0, 0.0]),
    ("linear", [0.4, 0.3, 0.2, 0.1, 0.0]),
    ("smoothstep", [0.448, 0.324, 0.176, 0.052, 0.0]),  # 3s^2 - 2s^3
    ("minjerk", [0.47104, 0.34128, 0.15872, 0.02896, 0.0]),  # 10s^3 - 15s^4 + 6s^5
    ("cosine", [0.452254, 0.327254, 0.172746, 0.047746, 0.0]),  # (1 - cos(pi s)) / 2
])
def test_ramp_shapes(default_spec: ir.Spec, shape: str, expected: list[float]) -> None:
    k = _ramp_down(default_spec, shape)
    assert k[9] == 0.5
    np.testing.assert_allclose(k[10:15], expected, atol=2e-6)
    assert k[14] == 0.0 and set(k[14:]) == {0.0}


def test_asymmetric_on_off(default_spec: ir.Spec) -> None:
    w = Walk(60)
    w.fsr_l[10:30] = EMPTY
    r = w.run(default_spec, ramp="linear", ramp_on_ms=100, ramp_off_ms=40, debounce_ms=0.0)
    k = r.outputs["k_l"]
    np.testing.assert_allclose(k[10:14], [0.375, 0.25, 0.125, 0.0], atol=1e-6)  # off: 4 ticks
    np.testing.assert_allclose(k[30:40], np.arange(1, 11) * 0.05, atol=1e-6)  # on: 10 ticks
    assert r.outputs["tau_l"][35] == pytest.approx(k[35] * 5.0, abs=1e-6)


def test_retarget_mid_ramp_starts_from_current_value(default_spec: ir.Spec) -> None:
    w = Walk(40)
    w.fsr_l[10:14] = EMPTY  # swing for 4 ticks only
    r = w.run(default_spec, ramp="linear", ramp_on_ms=50, ramp_off_ms=100, debounce_ms=0.0)
    k = r.outputs["k_l"]
    np.testing.assert_allclose(k[10:14], [0.45, 0.4, 0.35, 0.3], atol=1e-6)
    # back to stance at 14: from 0.3 to 0.5 over on_ms = 5 ticks
    np.testing.assert_allclose(k[14:19], [0.34, 0.38, 0.42, 0.46, 0.5], atol=1e-6)
    assert np.max(np.abs(np.diff(k))) <= 0.05 + 1e-6  # continuous: no jump


def test_swing_torque_zero_once_ramp_off_ends(default_spec: ir.Spec) -> None:
    w = Walk(40)
    w.fsr_r[10:] = EMPTY
    r = w.run(default_spec, ramp="minjerk", ramp_on_ms=100, ramp_off_ms=100, debounce_ms=0.0)
    tau_r = r.outputs["tau_r"]
    assert tau_r[10] > 0.0  # still ramping off
    assert set(tau_r[19:]) == {0.0}  # 10 ticks
    assert r.violated == []


# ------------------------------------------------------------------ every gait transition


def _into(default_spec: ir.Spec, state: str) -> Walk:
    """A walk whose gait machine is in `state` from tick 10 on (with debounce 0)."""
    w = Walk(40)
    if state == "single_stance_l":
        w.fsr_r[10:] = EMPTY
    elif state == "single_stance_r":
        w.fsr_l[10:] = EMPTY
    elif state == "disabled":
        w.enable[10:20] = 0
    elif state == "fault":
        w.emg[10] = np.nan
    return w


@pytest.mark.parametrize("source", ["double_stance", "single_stance_l", "single_stance_r", "disabled"])
def test_fault_from_every_state(default_spec: ir.Spec, source: str) -> None:
    w = _into(default_spec, source)
    w.age("emg", 15, 16, 101)
    r = w.run(default_spec, debounce_ms=0.0)
    g = states(r, "gait")
    assert g[14] == source and g[15] == "fault"


@pytest.mark.parametrize("source", ["double_stance", "single_stance_l", "single_stance_r"])
def test_disabled_from_every_active_state(default_spec: ir.Spec, source: str) -> None:
    w = _into(default_spec, source)
    w.enable[15:] = 0
    r = w.run(default_spec, debounce_ms=0.0)
    g = states(r, "gait")
    assert g[14] == source and g[15] == "disabled"
    assert r.outputs["tau_l"][15] == 0.0 and r.outputs["tau_r"][15] == 0.0  # ramp none: at once


@pytest.mark.parametrize(("unloaded", "target"), [("r", "single_stance_l"), ("l", "single_stance_r")])
def test_enable_straight_into_single_stance(default_spec: ir.Spec, unloaded: str, target: str) -> None:
    w = Walk(20)
    w.enable[:5] = 0
    getattr(w, f"fsr_{unloaded}")[:] = EMPTY
    g = states(w.run(default_spec, debounce_ms=0.0), "gait")
    assert g[4] == "disabled" and g[5] == target


def test_single_stance_swaps_sides_in_one_tick(default_spec: ir.Spec) -> None:
    w = Walk(30)
    w.fsr_r[5:15] = EMPTY
    w.fsr_l[15:] = EMPTY  # right heel strike and left toe-off in the same tick
    g = states(w.run(default_spec, debounce_ms=0.0), "gait")
    assert g[14] == "single_stance_l" and g[15] == "single_stance_r"
    w.fsr_l[15:] = LOADED
    w.fsr_l[16:] = EMPTY
    g = states(w.run(default_spec, debounce_ms=0.0), "gait")
    assert g[15] == "double_stance" and g[16] == "single_stance_r"
