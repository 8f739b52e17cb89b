"""gaitspec-rt built by `gaitspec build`, driven tick by tick in SYNC mode by a stock python-can
socketcand client: commands against the reference model, status, heartbeat, parameter acks,
and the supervisor's reactions (disable, a stopped stream, wrong DLC, unknown ids, a client
that disconnects, SIGTERM); the per-tick log through its pandas reader."""

from __future__ import annotations

import re
import signal
import socket
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import can
import numpy as np
import pytest

from gaitspec.can import CanBinding, load_can_binding
from gaitspec.frontend import load_spec
from gaitspec.sim.native.rtlog import read_runtime_log

from .runtime_peer import FAULT, ModelPeer, RtPeer, build_rt, gait_index, run_compared, socketcand_bus, walk
from .runtime_procs import Proc

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "spec" / "carry_assist.yaml"
BINDING = ROOT / "spec" / "bindings" / "can_carry_assist.yaml"


@pytest.fixture(scope="module")
def rt_bin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_rt(tmp_path_factory.mktemp("rt"), SPEC, BINDING)


@pytest.fixture(scope="module")
def binding() -> CanBinding:
    return load_can_binding(load_spec(SPEC), BINDING)


@pytest.fixture()
def rt(rt_bin: Path, binding: CanBinding, tmp_path: Path) -> Iterator[RtPeer]:
    s = RtPeer(rt_bin, binding, log=tmp_path / "rt.log")
    yield s
    s.proc.kill()


def test_walk_commands_equal_the_model_with_status_heartbeat_and_disable(rt: RtPeer, binding: CanBinding) -> None:
    spec = load_spec(SPEC)
    model = ModelPeer(spec, binding)
    rows = run_compared(rt, model, lambda k: walk(k, enable=k < 250), range(320))
    torque = [max(t.torques.values()) for _, t, _, _ in rows]
    states = {st[binding.status_machine.name] for _, _, _, st in rows}
    assert max(torque[:250]) > 1.0  # assistance flowed while enabled
    assert {"double_stance", "single_stance_l", "single_stance_r"} <= states
    assert torque[-1] == 0.0 and rows[-1][3]["gait"] == "disabled"  # disabled mid-walk: ramped to zero
    hb = [k for k, t, _, _ in rows if t.heartbeat is not None]
    assert hb == [k for k in range(320) if k % rt.hb_ticks == 0]
    assert all(t.status is not None and t.status.tick == k and t.status.fault_bits == 0 for k, t, _, _ in rows[:250])
    status, out, _ = rt.close()
    assert status == 0
    assert re.search(r"^ticks: 320$", out, re.M) and re.search(r"^deadline misses: 0$", out, re.M)
    assert re.search(r"^frames dropped: 0$", out, re.M)


def test_no_torque_until_enabled(rt: RtPeer, binding: CanBinding) -> None:
    for k in range(40):
        t = rt.tick(binding.encode_inputs(walk(k, enable=False), k))
        assert t.torques == {"left": 0.0, "right": 0.0}
        assert t.status is not None and t.status.gait_state == gait_index(binding, "disabled")


def test_parameter_set_applied_refused_and_acked(rt: RtPeer, binding: CanBinding) -> None:
    spec = load_spec(SPEC)
    model = ModelPeer(spec, binding)
    run_compared(rt, model, walk, range(60))
    k_myo = binding.param_index("k_myo")
    # in range: applied before the step of the tick it arrived for, acked OK with the new value
    f = binding.encode_param_set("k_myo", 12.5)
    model.ctl.params.set("k_myo", 12.5)
    model.saw(binding.encode_inputs(walk(60), 60), 60)
    t = rt.tick([*binding.encode_inputs(walk(60), 60), f])
    outs, _ = model.step(60)
    assert t.acks == [(k_myo, 0, 12.5)]
    assert t.torques == model.commands(outs)
    assert t.status is not None and not t.status.fault_bits & FAULT["PARAM_REFUSED"]
    # out of range: refused (never applied), acked ERANGE with the value still in effect
    t = rt.tick([*binding.encode_inputs(walk(61), 61), binding.encode_param_set("k_myo", 99.0)])
    model.saw(binding.encode_inputs(walk(61), 61), 61)
    outs, _ = model.step(61)
    assert t.acks == [(k_myo, -2, 12.5)]
    assert t.torques == model.commands(outs)
    assert t.status is not None and t.status.fault_bits & FAULT["PARAM_REFUSED"]
    # an index the spec does not have: EUNKNOWN
    t = rt.tick([*binding.encode_inputs(walk(62), 62), binding.encode_param_set(999, 1.0)])
    assert [(i, r) for i, r, _ in t.acks] == [(999, -1)]
    model.saw(binding.encode_inputs(walk(62), 62), 62)
    model.step(62)
    run_compared(rt, model, walk, range(63, 120))  # k_myo 12.5 still in effect, 99 never was
    status, out, _ = rt.close()
    assert status == 0
    assert re.search(r"^params: applied 1, refused 2$", out, re.M)


def test_sensor_stream_stopping_faults_after_fresh_ms(rt: RtPeer, binding: CanBinding) -> None:
    spec = load_spec(SPEC)
    model = ModelPeer(spec, binding)
    last = 80
    rows = run_compared(rt, model, lambda k: walk(k, emg=k <= last), range(120))
    fresh_ticks = int(next(i.fresh_ms for i in spec.inputs if i.name == "emg") / 10)
    faulted = [k for k, t, _, _ in rows if t.status is not None and t.status.fault_bits & FAULT["STEP_FAULT"]]
    assert faulted and faulted[0] == last + fresh_ticks + 1  # age 100 ms still fresh, 110 ms is not
    assert all(t.torques == {"left": 0.0, "right": 0.0} for k, t, _, _ in rows if k >= faulted[0])


def _walk_until_torque(s: RtPeer, b: CanBinding, ticks: int = 60) -> None:
    for k in range(ticks):
        t = s.tick(b.encode_inputs(walk(k), k))
    assert max(t.torques.values()) > 1.0


def test_wrong_dlc_latches_zero_torque_until_enable_released(rt: RtPeer, binding: CanBinding) -> None:
    _walk_until_torque(rt, binding)
    emg_id = binding.inputs["emg"].message.frame_id
    k = rt.k
    t = rt.tick([*binding.encode_inputs(walk(k), k), (emg_id, b"\x01")])  # Emg is 2 bytes
    assert t.torques == {"left": 0.0, "right": 0.0}
    assert t.status is not None and t.status.fault_bits & FAULT["BAD_FRAME"]
    for _ in range(20):  # good frames again: still latched while the enable is held
        k = rt.k
        t = rt.tick(binding.encode_inputs(walk(k), k))
        assert t.torques == {"left": 0.0, "right": 0.0} and t.status is not None and t.status.fault_bits & FAULT["BAD_FRAME"]
    for _ in range(10):  # released (the enable frame comes at its own cycle time): re-armed
        k = rt.k
        t = rt.tick(binding.encode_inputs(walk(k, enable=False), k))
    assert t.status is not None and not t.status.fault_bits & FAULT["BAD_FRAME"]
    for _ in range(60):
        k = rt.k
        t = rt.tick(binding.encode_inputs(walk(k), k))
    assert max(t.torques.values()) > 1.0 and t.status is not None and t.status.fault_bits == 0
    status, out, _ = rt.close()
    assert status == 0
    assert re.search(r"wrong length 1\)", out) and re.search(r"^faults: 1 \(bad_frame\)$", out, re.M)


def test_unknown_ids_are_ignored_and_counted(rt: RtPeer, binding: CanBinding) -> None:
    _walk_until_torque(rt, binding)
    k = rt.k
    t = rt.tick([*binding.encode_inputs(walk(k), k), (0x7AB, b"\x00"), (0x1234567, b"\x01\x02")])
    assert t.status is not None and t.status.fault_bits == 0 and max(t.torques.values()) > 1.0
    status, out, _ = rt.close()
    assert status == 0
    assert re.search(r"unknown ids: 2,", out)


def test_client_disconnect_is_a_transport_fault_with_zero_torque(rt: RtPeer, binding: CanBinding) -> None:
    _walk_until_torque(rt, binding)
    other = socketcand_bus(rt.proc.port)
    other.send(can.Message(arbitration_id=0x7AC, data=b"", is_extended_id=False))
    rt.recv_frames(lambda got: any(m.arbitration_id == 0x7AC for m in got))  # forwarded: it is on the bus
    other.shutdown()
    for _ in range(5):
        k = rt.k
        t = rt.tick(binding.encode_inputs(walk(k), k))
        if t.status is not None and t.status.fault_bits & FAULT["TRANSPORT"]:
            break
    assert t.status is not None and t.status.fault_bits & FAULT["TRANSPORT"]
    assert t.torques == {"left": 0.0, "right": 0.0}
    status, out, _ = rt.close()
    assert status == 0
    assert re.search(r"^faults: \d+ \(.*transport", out, re.M)


def test_sigterm_sends_zero_torque_before_exit(rt: RtPeer, binding: CanBinding) -> None:
    _walk_until_torque(rt, binding)
    rt.proc.p.send_signal(signal.SIGTERM)
    msgs = rt.recv_frames(lambda got: rt.decode(got).heartbeat is not None)
    t = rt.decode(msgs)
    assert t.torques == {"left": 0.0, "right": 0.0}
    assert t.status is not None and t.status.fault_bits & FAULT["SHUTDOWN"]
    assert t.heartbeat == 4  # stopped: the drives stop on their own if anything else is lost
    status, out, _ = rt.close()
    assert status == 0
    for line in ("frames received", "frames sent", "frames dropped", "deadline misses", "faults"):
        assert re.search(rf"^{line}: \d+", out, re.M), line


def test_log_read_by_pandas_matches_the_run(rt: RtPeer, binding: CanBinding, tmp_path: Path) -> None:
    spec = load_spec(SPEC)
    model = ModelPeer(spec, binding)
    rows = run_compared(rt, model, walk, range(100))
    rt.close()
    df = read_runtime_log(tmp_path / "rt.log")
    assert df.attrs["spec"] == "carry_assist" and df.attrs["tick"] == "sync" and df.attrs["period_us"] == 10000
    assert list(df["tick"]) == list(range(100))
    assert list(df["time_us"]) == [k * 10000 for k in range(100)]
    tau = np.array([float(outs["tau_l"]) for _, _, outs, _ in rows], np.float32)
    assert np.array_equal(df["tau_l"].to_numpy(), tau)  # the step's float32 output, bit for bit
    assert (df["emg_age_ms"] == 0).all() and (df["enable"] == 1).all()
    assert list(df["state_gait"]) == [gait_index(binding, st["gait"]) for _, _, _, st in rows]


def test_bad_options_and_missing_socketcan(rt_bin: Path) -> None:
    res = subprocess.run([str(rt_bin), "--transport", "can9"], capture_output=True, text=True)
    assert res.returncode == 2 and "--transport must be" in res.stderr
    res = subprocess.run([str(rt_bin), "--listen", "10.1.2.3:5000"], capture_output=True, text=True)
    assert res.returncode == 2 and "needs --allow-remote" in res.stderr
    res = subprocess.run([str(rt_bin), "--help"], capture_output=True, text=True)
    for opt in ("--transport socketcand|slcan|socketcan", "--listen", "--device", "--ifname", "--tick timer|sync",
                "--log", "--duration"):
        assert opt in res.stdout
    try:
        socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except OSError:
        res = subprocess.run([str(rt_bin), "--transport", "socketcan", "--ifname", "can0"], capture_output=True, text=True)
        assert res.returncode == 1 and "errno 97" in res.stderr


def test_timer_mode_runs_and_reports_misses_and_latency(rt_bin: Path, binding: CanBinding, tmp_path: Path) -> None:
    log = tmp_path / "timer.log"
    p = Proc([str(rt_bin), "--tick", "timer", "--listen", "127.0.0.1:0", "--duration", "1.5", "--log", str(log)])
    bus = socketcand_bus(p.port)
    try:
        t0 = time.monotonic()
        k = 0
        while time.monotonic() - t0 < 1.0:
            for fid, data in binding.encode_inputs(walk(k), k):
                bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
            k += 1
            time.sleep(0.01)
    finally:
        bus.shutdown()
    p.p.wait(timeout=10)  # --duration ends it
    status, out, _ = p.stop()
    assert status == 0
    assert re.search(r"^deadline misses: \d+$", out, re.M)
    assert re.search(r"^latency us \(sensor frame read to commands sent\): p50 \d+ p99 \d+ max \d+", out, re.M)
    df = read_runtime_log(log)
    assert df.attrs["tick"] == "timer" and len(df) > 50
    assert (np.diff(df["time_us"].to_numpy().astype(np.int64)) > 0).all()  # timing itself is benched
    ticks = int(re.search(r"^ticks: (\d+)$", out, re.M).group(1))  # type: ignore[union-attr]
    misses = int(re.search(r"^deadline misses: (\d+)$", out, re.M).group(1))  # type: ignore[union-attr]
    assert abs(ticks + misses - 150) <= 3 and len(df) == ticks  # each period ran or was counted missed
    assert (df["latency_us"] != 4294967295).any()


def test_a_malformed_protocol_line_is_a_bad_frame_fault(rt: RtPeer, binding: CanBinding) -> None:
    _walk_until_torque(rt, binding)
    raw = socket.create_connection(("127.0.0.1", rt.proc.port))
    raw.settimeout(2.0)
    assert raw.recv(256) == b"< hi >"
    raw.sendall(b"< open can0 >")
    assert raw.recv(256) == b"< ok >"
    raw.sendall(b"< rawmode >")
    assert raw.recv(256) == b"< ok >"
    raw.sendall(b"< send 210 2 1 >")  # two bytes announced, one given
    time.sleep(0.2)
    k = rt.k
    t = rt.tick(binding.encode_inputs(walk(k), k))
    assert t.status is not None and t.status.fault_bits & FAULT["BAD_FRAME"]
    assert t.torques == {"left": 0.0, "right": 0.0}
    raw.close()
    status, out, _ = rt.close()
    assert status == 0 and re.search(r"^frames malformed: 1 ", out, re.M)
