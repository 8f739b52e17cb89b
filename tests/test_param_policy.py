"""Parameter policy: a parameter marked `live: true` may change while torque is enabled, every
other one only while it is disabled (the enable input not fresh and true in the inputs of the
last step). A request for a locked parameter is refused, never applied, acked -3 (ELOCKED) with
the value in effect, counted and flagged PARAM_REFUSED for one tick; the C runtime core and the
Python supervisor (host runtime, replay) apply the same rule and give the same acks."""

from __future__ import annotations

import random
import re
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import jsonschema
import pytest
import yaml

from gaitspec import ir
from gaitspec.backends import firmware_build as fb
from gaitspec.backends.c_model import generate_c
from gaitspec.can import CanBinding, CanStatus, load_can_binding
from gaitspec.can.codec import PARAM_ELOCKED, PARAM_ERANGE, PARAM_EUNKNOWN, PARAM_OK
from gaitspec.cli import main
from gaitspec.frontend import load_spec
from gaitspec.sim.can.inputs import InputTable
from gaitspec.sim.can.schedule import SyncSchedule
from gaitspec.sim.can.steppers import CStepper, ModelStepper
from gaitspec.sim.can.supervisor import Stepper, Supervisor, fault_bits, fault_names
from gaitspec.sim.native import firmware_run as fr
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace

from .conftest import DEFAULT_SPEC, ROOT, spec_from
from .runtime_peer import FAULT, ModelPeer, RtPeer, build_rt, run_compared, walk
from .test_host_supervisor import walking
from .test_spec_errors import BASE, _expected_loc, headers

BINDING = ROOT / "spec" / "bindings" / "can_carry_assist.yaml"
SCHEMA = ROOT / "spec" / "gaitspec.schema.json"
LIVE_BASE = BASE.replace("th: {unit: N, range: [0, 100], default: 50}",
                         "th: {unit: N, range: [0, 100], default: 50, live: true}")


# ---------------------------------------------------------------- the spec key


def test_live_key_is_read_and_defaults_to_false() -> None:
    spec = spec_from(LIVE_BASE)
    assert {p.name: p.live for p in spec.params} == {"th": True, "mode": False, "wait": False}
    assert {p.name for p in load_spec(DEFAULT_SPEC).params if p.live} == {"k_myo"}
    explicit = spec_from(BASE.replace("mode: {enum: [one, two], default: one}",
                                      "mode: {enum: [one, two], default: one, live: false}"))
    assert not any(p.live for p in explicit.params)


@pytest.mark.parametrize("value", ["1", '"true"', "[true]", "maybe"])
def test_bad_live_value_is_located(tmp_path: Path, capsys: pytest.CaptureFixture[str], value: str) -> None:
    text = LIVE_BASE.replace("live: true}", f"live: {value}}}")
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    line, col = _expected_loc(text, f"live: |{value}")
    want = "live must be a single value" if value.startswith("[") else "live must be true or false"
    assert headers(err) == [f"{path}:{line}:{col}: error: {want}"]
    assert "Traceback" not in err


def test_schema_knows_the_key() -> None:
    schema = yaml.safe_load(SCHEMA.read_text())
    jsonschema.validate(yaml.safe_load(LIVE_BASE), schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(yaml.safe_load(LIVE_BASE.replace("live: true}", "live: 1}")), schema)


@pytest.mark.parametrize("live", [(), ("th",), ("th", "mode", "wait")])
def test_generated_header_says_which_are_live(tmp_path: Path, live: tuple[str, ...]) -> None:
    """<NAME>_LIVE_PARAM(id) for none, one or every parameter, compiled with warnings as errors."""
    text = BASE
    for name in live:
        text = re.sub(rf"^(  {name}: \{{.*)\}}$", r"\1, live: true}", text, flags=re.M)
    spec = spec_from(text)
    assert {p.name for p in spec.params if p.live} == set(live)
    for name, src in generate_c(spec, "t.yaml").items():
        (tmp_path / name).write_text(src)
    checks = "\n".join(f"    if (T_LIVE_PARAM(T_PARAM_{p.name.upper()}) != {int(p.live)}) return 1;" for p in spec.params)
    (tmp_path / "main.c").write_text(f'#include "t.h"\nint main(void)\n{{\n{checks}\n'
                                     "    if (T_LIVE_PARAM(T_PARAM_COUNT)) return 2;\n"
                                     "    return T_ELOCKED == -3 ? 0 : 3;\n}\n")
    flags = ["-std=c99", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Werror"]
    exe = tmp_path / "a.out"
    cc = subprocess.run(["gcc", *flags, "-o", str(exe), str(tmp_path / "main.c"), str(tmp_path / "t.c")],
                        capture_output=True, text=True)
    assert cc.returncode == 0, cc.stderr
    assert subprocess.run([str(exe)]).returncode == 0


# ---------------------------------------------------------------- the C runtime


@pytest.fixture(scope="module")
def binding() -> CanBinding:
    return load_can_binding(load_spec(DEFAULT_SPEC), BINDING)


@pytest.fixture(scope="module")
def rt_bin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_rt(tmp_path_factory.mktemp("rt"), DEFAULT_SPEC, BINDING)


@pytest.fixture()
def rt(rt_bin: Path, binding: CanBinding) -> Iterator[RtPeer]:
    s = RtPeer(rt_bin, binding)
    yield s
    s.proc.kill()


def _request(binding: CanBinding, k: int, name: str, value: float | str) -> Any:
    return lambda j: [binding.encode_param_set(name, value)] if j == k else []


def test_runtime_locks_non_live_parameters_while_walking(rt: RtPeer, binding: CanBinding) -> None:
    spec = load_spec(DEFAULT_SPEC)
    model = ModelPeer(spec, binding)
    idx = {p.name: p.index for p in spec.params}
    run_compared(rt, model, walk, range(60))
    # a non-live threshold while walking: refused, the value in effect acked, the step unchanged
    rows = run_compared(rt, model, walk, range(60, 62), extra=_request(binding, 60, "fsr_on", 150.0))
    t60, t61 = rows[0][1], rows[1][1]
    assert t60.acks == [(idx["fsr_on"], PARAM_ELOCKED, 110.0)]
    assert t60.status is not None and t60.status.fault_bits == FAULT["PARAM_REFUSED"]
    assert t61.acks == [] and t61.status is not None and t61.status.fault_bits == 0  # one tick only
    assert max(t60.torques.values()) > 1.0  # torque unaffected
    # an enum the same
    t = run_compared(rt, model, walk, range(62, 63), extra=_request(binding, 62, "ramp", "minjerk"))[0][1]
    assert t.acks == [(idx["ramp"], PARAM_ELOCKED, 0.0)]
    # the live gain within its range: applied while walking; outside it: ERANGE
    t = rt.tick([*binding.encode_inputs(walk(63), 63), binding.encode_param_set("k_myo", 15.0)])
    model.ctl.params.set("k_myo", 15.0)
    model.saw(binding.encode_inputs(walk(63), 63), 63)
    outs, _ = model.step(63)
    assert t.acks == [(idx["k_myo"], PARAM_OK, 15.0)] and t.torques == model.commands(outs)
    t = run_compared(rt, model, walk, range(64, 65), extra=_request(binding, 64, "k_myo", 99.0))[0][1]
    assert t.acks == [(idx["k_myo"], PARAM_ERANGE, 15.0)]
    # released: the step that saw the enable released unlocks the next tick's requests
    off = lambda k: walk(k, enable=False)  # noqa: E731
    run_compared(rt, model, off, range(65, 70))
    t = rt.tick([*binding.encode_inputs(off(70), 70), binding.encode_param_set("fsr_on", 150.0)])
    model.ctl.params.set("fsr_on", 150.0)
    model.saw(binding.encode_inputs(off(70), 70), 70)
    model.step(70)
    assert t.acks == [(idx["fsr_on"], PARAM_OK, 150.0)]
    assert t.status is not None and t.status.fault_bits == 0
    run_compared(rt, model, walk, range(71, 130))  # walking again on the new threshold, as the model
    status, out, _ = rt.close()
    assert status == 0
    assert re.search(r"^params: applied 2, refused 3$", out, re.M)


def test_runtime_stale_enable_does_not_lock(rt: RtPeer, binding: CanBinding) -> None:
    """Only a fresh enable locks: with the enable frame stopped, the parameter applies."""
    spec = load_spec(DEFAULT_SPEC)
    fresh_ticks = int(next(i.fresh_ms for i in spec.inputs if i.name == "enable") * spec.rate_hz / 1000)
    for k in range(20):
        rt.tick(binding.encode_inputs(walk(k), k))
    silent = [f for f in binding.encode_inputs(walk(20), 20) if binding.decode_frame(*f).kind != "enable"]
    for k in range(20, 22 + fresh_ticks):
        rt.tick([f for f in binding.encode_inputs(walk(k), k) if binding.decode_frame(*f).kind != "enable"])
    t = rt.tick([*silent, binding.encode_param_set("debounce_ms", 80.0)])
    assert t.acks == [(binding.param_index("debounce_ms"), PARAM_OK, 80.0)]


def test_firmware_core_locks_as_the_linux_runtime(rt_bin: Path, binding: CanBinding, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """The Cortex-M4F firmware links the same core: under QEMU, mid-walk, the same acks and every
    frame equal to the Linux runtime's; its commands equal the Python model's (replay)."""
    fb.require("arm-none-eabi-gcc", "qemu-system-arm")  # fails naming the package
    spec = load_spec(DEFAULT_SPEC)
    board = "mps2-an386"
    assert main(["firmware", str(DEFAULT_SPEC), "--target", board, "--can", str(BINDING), "-o", str(tmp_path)]) == 0
    capsys.readouterr()
    trace = load_trace(spec, bundled_recording("gaitpdb_GaCo01_01.csv")).slice(0, 300)
    at = 200
    inject = {at: [binding.encode_param_set("fsr_on", 150.0), binding.encode_param_set("k_myo", 15.0)]}
    ticks = list(SyncSchedule(spec, binding, trace).ticks(inject=inject))
    run = fr.run_qemu(tmp_path / f"{spec.name}.elf", fb.TARGETS[board], ticks)
    assert run.status == 0, (run.status_text, run.stdout)
    log = fr.by_tick(run.records, binding)
    ack_id = int(binding.param_ack.message.frame_id)
    before = [binding.decode_frame(*f) for f in log.ticks[at - 1]]
    assert any(d.kind == "status" and d.status is not None and d.status.gait_state in (1, 2, 3) for d in before)
    acks = [binding.decode_param_ack(data) for fid, data in log.ticks[at] if fid == ack_id]
    idx = {p.name: p.index for p in spec.params}
    assert acks == [(idx["fsr_on"], PARAM_ELOCKED, 110.0), (idx["k_myo"], PARAM_OK, 15.0)]
    res = fr.compare_with_model(spec, binding, run)
    assert res.ticks == trace.ticks and res.first is None, str(res.first)
    diff = fr.first_frame_difference(log, fr.run_linux_sync(rt_bin, binding, ticks))
    assert diff is None, diff


# ---------------------------------------------------------------- the Python supervisor


@pytest.fixture(params=["model", "c"])
def sup(request: pytest.FixtureRequest, default_spec: ir.Spec) -> Supervisor:
    stepper = ModelStepper(default_spec) if request.param == "model" else CStepper(default_spec)
    return Supervisor(default_spec, stepper, fault_bits())


def test_supervisor_locks_non_live_parameters_while_walking(sup: Supervisor, default_spec: ir.Spec) -> None:
    idx = {p.name: p.index for p in default_spec.params}
    sup.param_request(idx["fsr_on"], 150.0)  # before the first tick: disabled
    assert sup.step(*walking()).acks == [(idx["fsr_on"], PARAM_OK, 150.0)]
    sup.param_request(idx["fsr_on"], 120.0)
    sup.param_request(idx["ramp"], 3.0)
    sup.param_request(idx["k_myo"], 20.0)
    sup.param_request(idx["k_myo"], 41.0)
    sup.param_request(777, 1.0)
    r = sup.step(*walking())
    assert r.acks == [(idx["fsr_on"], PARAM_ELOCKED, 150.0), (idx["ramp"], PARAM_ELOCKED, 0.0),
                      (idx["k_myo"], PARAM_OK, 20.0), (idx["k_myo"], PARAM_ERANGE, 20.0), (777, PARAM_EUNKNOWN, 1.0)]
    assert r.outputs["tau_l"] == 5.0  # 0.5 * k_myo 20 * emg 0.5: the live gain took effect (2.5 before)
    assert fault_names(r.status[1]) == ["param_refused"] and sup.n.params_refused == 4
    assert sup.step(*walking()).status[1] == 0
    sup.step(*walking(enable=False))
    sup.param_request(idx["fsr_on"], 120.0)
    r = sup.step(*walking(enable=False))
    assert r.acks == [(idx["fsr_on"], PARAM_OK, 120.0)] and r.status[1] == 0
    assert sup.n.params_applied == 3


def test_supervisor_checkpoint_keeps_the_lock(sup: Supervisor, default_spec: ir.Spec) -> None:
    """The replay runs a tick again from a checkpoint: the lock state is part of it."""
    fsr_on = next(p.index for p in default_spec.params if p.name == "fsr_on")
    sup.step(*walking())
    cp = sup.checkpoint()
    sup.step(*walking(enable=False))
    sup.restore(cp)
    sup.param_request(fsr_on, 150.0)
    assert sup.step(*walking()).acks == [(fsr_on, PARAM_ELOCKED, 110.0)]


# ---------------------------------------------------------------- C and Python agree


def _random_session(spec: ir.Spec, seed: int, ticks: int) -> list[tuple[bool, list[tuple[int, float]]]]:
    """Per tick: the enable, and parameter requests (index, value) in and out of range, known and not."""
    rng = random.Random(seed)
    out: list[tuple[bool, list[tuple[int, float]]]] = []
    enable = False
    for _ in range(ticks):
        if rng.random() < 0.08:
            enable = not enable
        reqs: list[tuple[int, float]] = []
        for _ in range(rng.choice([0, 0, 0, 1, 2])):
            if rng.random() < 0.1:
                reqs.append((rng.choice([len(spec.params), 999]), 1.0))
                continue
            p = rng.choice(spec.params)
            if p.kind is ir.Ty.REAL:
                span = p.hi - p.lo
                reqs.append((p.index, round(rng.uniform(p.lo - 0.2 * span, p.hi + 0.2 * span), 2)))
            else:
                reqs.append((p.index, float(rng.choice([-1, 0.5, *range(int(p.hi) + 2)]))))
        out.append((enable, reqs))
    return out


def test_c_runtime_and_python_supervisor_give_identical_acks(rt: RtPeer, binding: CanBinding) -> None:
    spec = load_spec(DEFAULT_SPEC)
    session = _random_session(spec, seed=12, ticks=160)
    period_us = round(1e6 / spec.rate_hz)
    sides: dict[str, tuple[Supervisor, InputTable]] = {}
    steppers: list[tuple[str, Stepper]] = [("c", CStepper(spec)), ("model", ModelStepper(spec))]
    for name, stepper in steppers:
        sides[name] = (Supervisor(spec, stepper, fault_bits(), binding.status_machine.name), InputTable(spec))
    codes: set[int] = set()
    for k, (enable, reqs) in enumerate(session):
        frames = [*binding.encode_inputs(walk(k, enable=enable), k),
                  *(binding.encode_param_set(i, v) for i, v in reqs)]
        got = rt.tick(frames)
        for name, (sup, table) in sides.items():
            for fid, data in frames:
                d = binding.decode_frame(fid, data)
                if d.kind in ("input", "enable"):
                    table.store(d.inputs, k * period_us)
                elif d.kind == "param" and d.param_index is not None and d.param_value is not None:
                    sup.param_request(d.param_index, d.param_value)
            r = sup.step(table.snapshot(), table.ages_ms(k * period_us))
            acks = [binding.decode_param_ack(binding.encode_param_ack(*a)[1]) for a in r.acks]
            assert acks == got.acks, f"tick {k} ({name}): runtime {got.acks}, supervisor {acks}"
            commands: dict[str, float] = {}
            for fid, data in binding.encode_outputs(r.outputs, CanStatus(*r.status)):
                commands.update(binding.decode_commands(fid, data))
            assert commands == got.torques, f"tick {k} ({name})"
            assert got.status is not None and got.status.fault_bits == r.status[1], f"tick {k} ({name})"
        codes |= {rc for _, rc, _ in got.acks}
    assert codes == {PARAM_OK, PARAM_EUNKNOWN, PARAM_ERANGE, PARAM_ELOCKED}  # every code was exercised
    status, out, _ = rt.close()
    c_sup = sides["c"][0]
    assert status == 0 and f"params: applied {c_sup.n.params_applied}, refused {c_sup.n.params_refused}" in out
