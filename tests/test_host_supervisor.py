"""The host side's supervisor follows the C core's rules, around the compiled C and the model."""

from __future__ import annotations

from typing import Any

import pytest

from gaitspec import ir
from gaitspec.sim.can.steppers import CStepper, ModelStepper
from gaitspec.sim.can.supervisor import PARAM_QUEUE, Supervisor, fault_bits, fault_names

BITS = fault_bits()


def walking(enable: bool = True, emg: float = 0.5) -> tuple[dict[str, Any], dict[str, int]]:
    values: dict[str, Any] = {"fsr_l": [200.0] * 8, "fsr_r": [200.0] * 8, "hip_vel_l": 0.0, "hip_vel_r": 0.0,
                              "emg": emg, "enable": 1.0 if enable else 0.0}
    return values, dict.fromkeys(values, 0)


@pytest.fixture(params=["model", "c"])
def sup(request: pytest.FixtureRequest, default_spec: ir.Spec) -> Supervisor:
    stepper = ModelStepper(default_spec) if request.param == "model" else CStepper(default_spec)
    return Supervisor(default_spec, stepper, BITS)


def test_torque_flows_when_enabled_and_inputs_good(sup: Supervisor) -> None:
    r = sup.step(*walking())
    assert r.outputs["tau_l"] == r.outputs["tau_r"] == 2.5  # 0.5 * k_myo 10 * emg 0.5
    assert r.status == (1, 0, 0)  # double stance, no fault, tick 0
    assert sup.step(*walking()).status[2] == 1


def test_bad_frame_latches_zero_torque_until_enable_is_released(sup: Supervisor) -> None:
    sup.step(*walking())
    sup.raise_fault(BITS.bad_frame)
    for _ in range(3):
        r = sup.step(*walking())
        assert r.outputs["tau_l"] == r.outputs["tau_r"] == 0.0
        assert fault_names(r.status[1]) == ["bad_frame"]
    r = sup.step(*walking(enable=False))  # released: the latch clears
    assert r.status[1] == 0 and r.outputs["tau_l"] == 0.0 and r.status[0] == 0  # disabled
    r = sup.step(*walking())
    assert r.outputs["tau_l"] == 2.5 and r.status[1] == 0
    assert sup.n.faults == 1 and sup.n.ticks_safe == 3


def test_a_stale_enable_does_not_release_the_latch(sup: Supervisor) -> None:
    sup.raise_fault(BITS.transport)
    values, ages = walking(enable=False)
    ages["enable"] = 1000  # not fresh: the operator's release was not seen
    r = sup.step(values, ages)
    assert fault_names(r.status[1]) == ["step_fault", "transport"]  # stale enable: the step faults too


def test_parameters_between_steps_with_acks(sup: Supervisor, default_spec: ir.Spec) -> None:
    k_myo = next(p.index for p in default_spec.params if p.name == "k_myo")
    sup.step(*walking())
    sup.param_request(k_myo, 20.0)
    r = sup.step(*walking())
    assert r.acks == [(k_myo, 0, 20.0)] and r.outputs["tau_l"] == 5.0 and r.status[1] == 0
    sup.param_request(k_myo, 99.0)  # out of range: refused, never applied
    sup.param_request(500, 1.0)  # no such parameter
    r = sup.step(*walking())
    assert r.acks == [(k_myo, -2, 20.0), (500, -1, 1.0)] and r.outputs["tau_l"] == 5.0  # the value in effect
    assert fault_names(r.status[1]) == ["param_refused"]
    assert sup.step(*walking()).status[1] == 0  # the bit says "since the last tick" only
    framework = next(p.index for p in default_spec.params if p.name == "framework")
    sup.step(*walking(enable=False))  # framework is not live: it changes only while torque is disabled
    sup.param_request(framework, 1.5)  # an enum takes a member index
    assert sup.step(*walking(enable=False)).acks == [(framework, -2, 0.0)]


def test_requests_beyond_the_queue_are_refused(sup: Supervisor, default_spec: ir.Spec) -> None:
    for _ in range(PARAM_QUEUE + 1):
        sup.param_request(1, 12.0)
    r = sup.step(*walking())
    assert len(r.acks) == PARAM_QUEUE and sup.n.params_refused == 1 and fault_names(r.status[1]) == ["param_refused"]


def test_out_of_range_input_faults_the_step_and_nan_never_reaches_the_torque(sup: Supervisor) -> None:
    sup.step(*walking())
    values, ages = walking(emg=2.5)
    r = sup.step(values, ages)
    assert r.outputs["tau_l"] == 0.0 and fault_names(r.status[1]) == ["step_fault"] and r.status[0] == 4
    values, ages = walking(emg=float("nan"))
    assert sup.step(values, ages).outputs["tau_r"] == 0.0


def test_shutdown_is_safe_and_says_so(sup: Supervisor) -> None:
    sup.step(*walking())
    outputs, status = sup.shutdown()
    assert outputs["tau_l"] == outputs["tau_r"] == 0.0 and fault_names(status[1]) == ["shutdown"]


def test_after_a_fault_torque_waits_for_the_enable_held_again(sup: Supervisor, default_spec: ir.Spec) -> None:
    """With a ramp, the release that ends a fault gives no torque (the ramp-down the fault cut
    short would run out in disabled): zero until the enable is held again, for a latched fault
    and for the step's own."""
    idx = {p.name: p.index for p in default_spec.params}
    sup.param_request(idx["ramp"], 1.0)  # linear, 200 ms down: applied before the first tick
    sup.param_request(idx["ramp_off_ms"], 200.0)
    for fault in ("latched", "step"):
        rising = [sup.step(*walking()).outputs["tau_l"] for _ in range(13)]  # after a fault, ramp_on_ms 100: 10 ticks up
        assert rising[-3:] == [2.5] * 3, rising
        values, ages = walking()
        if fault == "latched":
            sup.raise_fault(BITS.bad_frame)
        else:
            ages["fsr_l"] = 1000  # a stale insole: the step's fault
        assert sup.step(values, ages).outputs["tau_l"] == 0.0
        # released: the fault ends (the step's own after the 200 ms its ramps need to run out);
        # disabled, a supervisor fault leaves the step's ramp still running down
        states = []
        for _ in range(25):
            r = sup.step(*walking(enable=False))
            assert r.outputs["tau_l"] == r.outputs["tau_r"] == 0.0
            states.append(r.status[0])
        assert states[-1] == 0 and (fault == "latched") == (states[0] == 0)
        assert sup.step(*walking()).outputs["tau_l"] > 0.0  # held again: torque


def test_reported_outputs_are_the_steps_under_a_fault_and_at_shutdown(sup: Supervisor, default_spec: ir.Spec) -> None:
    """What the status reports (`TickResult.reported`: the binding's status outputs) is the step's
    decision, saturated, also while a latched fault sends the safe values and in the shutdown
    status (`last_outputs`), as the C core copies them before its safe outputs."""
    fw = next(p for p in default_spec.params if p.name == "framework")
    sup.step(*walking(enable=False))  # framework is not live: set while disabled
    sup.param_request(fw.index, float(fw.members.index("auto")))
    assert sup.step(*walking(enable=False)).acks[0][:2] == (fw.index, 0)
    values, ages = walking()
    ages["fsr_l"] = 1000  # the left insole stale, the hips valid: auto puts the left leg on them
    r = sup.step(values, ages)
    assert r.reported["source_l"] == r.outputs["source_l"] == 1.0 and r.reported["source_r"] == 0.0
    assert r.status[1] == 0 and r.outputs["tau_l"] > 0
    sup.raise_fault(BITS.bad_frame)
    r = sup.step(values, ages)
    assert r.outputs["tau_l"] == r.outputs["source_l"] == 0.0  # the safe values go out as commands
    assert r.reported["source_l"] == 1.0 and sup.last_outputs == r.reported
    _, status = sup.shutdown()
    assert fault_names(status[1]) == ["bad_frame", "shutdown"] and sup.last_outputs["source_l"] == 1.0
