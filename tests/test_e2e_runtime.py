"""End to end: the C runtime process (gaitspec-rt, built from the spec and its CAN binding) and
the virtual exoskeleton (playback) over socketcand on loopback, with stock python-can.

SYNC mode: no lost command, and every torque command equals, after the DBC's quantisation,
what the Python model computes from the inputs decoded from the recorded log (the replay).
Timer mode: no lost command; deadline misses and the sensor-to-command latency are printed.
Faults are injected over the bus, each with the reaction the supervisor and the spec define.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import pytest

from gaitspec import ir
from gaitspec.can import load_can_binding
from gaitspec.frontend import load_spec
from gaitspec.sim.can.bus import open_bus
from gaitspec.sim.can.playback import Playback, PlaybackOptions, PlaybackResult
from gaitspec.sim.can.recorder import Recorder, read_log
from gaitspec.sim.can.replay import ReplayResult, replay_log
from gaitspec.sim.can.supervisor import fault_bits
from gaitspec.sim.synthetic import Enable, GaitParams, SensorFault, synthetic_trace
from gaitspec.sim.traces.trace import Trace
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace

from .conftest import ROOT
from .runtime_procs import Proc

BITS = fault_bits()
FAULT_STATE = 4  # the gait machine's fault state
DISABLED = 0


@dataclass
class Runtime:
    spec: ir.Spec
    binding: Any
    binary: Path


BUILDS = {  # name -> (spec, CAN binding), relative to the repository
    "own100": ("spec/carry_assist.yaml", "spec/bindings/can_carry_assist.yaml"),
    "ak1k": ("tests/specs/carry_assist_1khz.yaml", "tests/specs/can_carry_assist_1khz.yaml"),
}


@pytest.fixture(scope="module")
def runtimes(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Runtime]:
    """Each runtime built as a user builds it, `gaitspec build SPEC --can BINDING -o DIR` (in parallel)."""
    root = tmp_path_factory.mktemp("runtimes")
    procs = {name: subprocess.Popen([sys.executable, "-m", "gaitspec.cli", "build", spec, "--can", binding,
                                     "-o", str(root / name)], cwd=ROOT, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True)
             for name, (spec, binding) in BUILDS.items()}
    out: dict[str, Runtime] = {}
    for name, p in procs.items():
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        spec = load_spec(ROOT / BUILDS[name][0])
        out[name] = Runtime(spec, load_can_binding(spec, ROOT / BUILDS[name][1]), root / name / "gaitspec-rt")
    return out


@pytest.fixture(scope="module")
def rt100(runtimes: dict[str, Runtime]) -> Runtime:
    return runtimes["own100"]


@pytest.fixture
def started() -> Iterator[Any]:
    procs: list[Proc] = []

    def start(rt: Runtime, tick: str = "sync") -> Proc:
        p = Proc([str(rt.binary), "--transport", "socketcand", "--listen", "127.0.0.1:0", "--tick", tick])
        procs.append(p)
        return p

    yield start
    for p in procs:
        p.kill()


def play(rt: Runtime, proc: Proc, trace: Trace, log: Path | None, **options: Any) -> PlaybackResult:
    bus = open_bus("socketcand", f"127.0.0.1:{proc.port}")
    try:
        with Recorder(log) as rec:
            return Playback(rt.spec, rt.binding, trace, bus, rec, PlaybackOptions(**options)).run()
    finally:
        bus.shutdown()


def stop(proc: Proc) -> str:
    rc, out, err = proc.stop()
    assert rc == 0, err
    return out


def replay_port_faults(pb: PlaybackResult) -> list[int]:
    """Status ticks whose fault bits carry an overrun or a lost transport (the port's faults)."""
    return [s["tick"] for s in pb.statuses if s["fault_bits"] & (BITS.overrun | BITS.transport)]


def replayed(rt: Runtime, log: Path) -> ReplayResult:
    res = replay_log(rt.spec, rt.binding, read_log(log))
    assert res.first is None, str(res.first)
    return res


def synthetic(spec: ir.Spec, seconds: float, *events: Any) -> Trace:
    return synthetic_trace(spec, GaitParams(duration_s=seconds, load_kg=10.0, events=tuple(events)))


def first_tick(statuses: list[dict[str, Any]], pred: Any) -> int:
    return next(s["tick"] for s in statuses if pred(s))


# ---------------------------------------------------------------- 100 Hz, a whole recording


def report(what: str, pb: PlaybackResult, wall_s: float) -> None:
    frames = pb.stats.sent + pb.stats.received
    print(f"\n{what}: {pb.ticks} ticks in {wall_s:.1f} s, {frames} frames ({frames / pb.stats.elapsed_s:.0f} frames/s), "
          f"lost {pb.stats.lost} of {pb.stats.expected}; {pb.stats.latency_summary()}; {pb.lateness}")


def test_sync_whole_recording(rt100: Runtime, started: Any, tmp_path: Path) -> None:
    """A whole bundled recording (GaitPrint hip velocities, 50 s) as the drives' replies, the
    actuators-velocity framework chosen over the bus before tick 0."""
    rt = rt100
    trace = load_trace(rt.spec, bundled_recording("gaitprint_healthy_young.csv"))
    proc = started(rt)
    log = tmp_path / "whole.blf"
    t0 = time.perf_counter()
    pb = play(rt, proc, trace, log, sync=True, as_fast_as_possible=True,
              inject={0: [rt.binding.encode_param_set("framework", "actuators_velocity")]})
    out = stop(proc)
    report("100 Hz SYNC, whole GaitPrint record", pb, time.perf_counter() - t0)
    assert pb.ticks == trace.ticks >= 4_999 and not replay_port_faults(pb)
    assert pb.stats.lost == 0 and pb.stats.expected == 2 * trace.ticks
    assert [(a["result"]) for a in pb.acks] == [0] and "params: applied 1, refused 0" in out
    res = replayed(rt, log)
    assert res.ticks == trace.ticks and res.missing == 0
    assert {1, 2, 3} <= set(res.gait_states)  # it walked: double and both single stances
    assert max(max(c.values()) for c in pb.commands.values()) > 2.0


def test_sync_recording_foot_sensors(rt100: Runtime, started: Any, tmp_path: Path) -> None:
    trace = load_trace(rt100.spec, bundled_recording("gaitpdb_GaCo01_01.csv")).slice(0, 1500)
    proc = started(rt100)
    log = tmp_path / "sync.blf"
    t0 = time.perf_counter()
    pb = play(rt100, proc, trace, log, sync=True, as_fast_as_possible=True)
    out = stop(proc)
    report("100 Hz SYNC, own drive frames, gaitpdb GaCo01", pb, time.perf_counter() - t0)
    assert pb.stats.lost == 0 and pb.stats.expected == 2 * trace.ticks
    assert f"ticks: {trace.ticks}" in out and "frames dropped: 0" in out
    res = replayed(rt100, log)
    assert res.ticks == trace.ticks and res.compared >= 2 * trace.ticks and res.missing == 0
    assert {1, 2, 3} <= set(res.gait_states)


def test_1khz_sync_equals_the_model(runtimes: dict[str, Runtime], started: Any, tmp_path: Path) -> None:
    """The 1 kHz spec with AK drives in MIT mode: playback answers each command as the drive."""
    rt = runtimes["ak1k"]
    trace = synthetic(rt.spec, 2.0)
    proc = started(rt)
    log = tmp_path / "1k.blf"
    t0 = time.perf_counter()
    pb = play(rt, proc, trace, log, sync=True, as_fast_as_possible=True)
    stop(proc)
    report("1 kHz SYNC, synthetic walk", pb, time.perf_counter() - t0)
    assert pb.stats.lost == 0 and pb.stats.expected == 2 * trace.ticks
    res = replayed(rt, log)
    assert res.ticks == trace.ticks and {1, 2, 3} <= set(res.gait_states)
    print(f"overruns the runtime reported (zero torque from there): {res.port_faults or 'none'}")


def test_1khz_timer_loses_nothing(runtimes: dict[str, Runtime], started: Any) -> None:
    rt = runtimes["ak1k"]
    trace = synthetic(rt.spec, 2.0)
    proc = started(rt, "timer")
    t0 = time.perf_counter()
    pb = play(rt, proc, trace, None)
    out = stop(proc)
    report("1 kHz timer, synthetic walk", pb, time.perf_counter() - t0)
    print("runtime: " + "; ".join(line for line in out.splitlines() if line.startswith(("deadline", "latency", "wake"))))
    assert pb.stats.lost == 0 and pb.stats.expected > 0  # how many ticks ran is timing, not asserted


def test_timer_mode_loses_nothing(rt100: Runtime, started: Any, tmp_path: Path) -> None:
    trace = load_trace(rt100.spec, bundled_recording("gaitpdb_GaCo02_01.csv")).slice(0, 300)
    proc = started(rt100, "timer")
    pb = play(rt100, proc, trace, None)
    out = stop(proc)
    assert pb.stats.lost == 0 and pb.stats.expected > 0  # how many ticks ran is timing, not asserted
    report("100 Hz timer, gaitpdb GaCo02", pb, pb.stats.elapsed_s)
    print("runtime: " + "; ".join(line for line in out.splitlines() if line.startswith(("deadline", "latency", "wake"))))


# ---------------------------------------------------------------- faults injected over the bus


def tau(pb: PlaybackResult, k: int) -> float:
    return max(pb.commands[k].values())


def test_a_sensor_stream_that_stops_faults_to_zero_torque(rt100: Runtime, started: Any, tmp_path: Path) -> None:
    trace = synthetic(rt100.spec, 4.0, SensorFault(at_s=1.5, duration_s=0.5, input="fsr_l", kind="dropout"),
                      Enable(at_s=2.5, on=False), Enable(at_s=2.8, on=True))
    proc = started(rt100)
    log = tmp_path / "stop.log"
    pb = play(rt100, proc, trace, log, sync=True, as_fast_as_possible=True)
    stop(proc)
    assert pb.stats.lost == 0
    # fsr_l stops at tick 150; fresh for 30 ms: the tick when its age passes 30 ms faults
    hit = first_tick(pb.statuses, lambda s: s["gait_state"] == FAULT_STATE)
    assert hit == 150 + 3
    assert all(tau(pb, k) == 0.0 for k in range(hit, 250))  # held in fault past the dropout
    assert pb.statuses[hit]["fault_bits"] & BITS.step_fault
    assert max(tau(pb, k) for k in range(120, 150)) > 0 and max(tau(pb, k) for k in range(300, 400)) > 0
    replayed(rt100, log)


@pytest.mark.parametrize(("fault", "what"), [
    (SensorFault(at_s=1.0, duration_s=0.3, input="emg", kind="spike", value=1.4), "above the spec, inside the DBC"),
    (SensorFault(at_s=1.0, duration_s=0.3, input="fsr_r", kind="spike", element=5, value=5000.0), "beyond the DBC"),
])
def test_values_out_of_range_fault(rt100: Runtime, started: Any, tmp_path: Path, fault: SensorFault, what: str) -> None:
    trace = synthetic(rt100.spec, 2.0, fault)
    proc = started(rt100)
    log = tmp_path / "range.blf"
    pb = play(rt100, proc, trace, log, sync=True, as_fast_as_possible=True)
    stop(proc)
    assert pb.commands and pb.stats.lost == 0
    assert first_tick(pb.statuses, lambda s: s["gait_state"] == FAULT_STATE) == 100, what
    assert all(tau(pb, k) == 0.0 for k in range(100, 200))  # enable never released: stays in fault
    replayed(rt100, log)


def test_wrong_dlc_latches_until_enable_is_released(rt100: Runtime, started: Any, tmp_path: Path) -> None:
    trace = synthetic(rt100.spec, 3.0, Enable(at_s=2.0, on=False), Enable(at_s=2.2, on=True))
    emg_id = int(rt100.binding.inputs["emg"].message.frame_id)
    proc = started(rt100)
    log = tmp_path / "dlc.log"
    pb = play(rt100, proc, trace, log, sync=True, as_fast_as_possible=True, inject={100: [(emg_id, b"\x01")]})
    out = stop(proc)
    assert "(wrong length 1)" in out and pb.stats.lost == 0
    assert first_tick(pb.statuses, lambda s: s["fault_bits"] & BITS.bad_frame) == 100
    assert all(tau(pb, k) == 0.0 for k in range(100, 200))
    assert all(pb.statuses[k]["fault_bits"] & BITS.bad_frame for k in range(100, 200))
    assert pb.statuses[220]["fault_bits"] == 0 and max(tau(pb, k) for k in range(240, 300)) > 0
    replayed(rt100, log)


def test_unknown_ids_are_ignored(rt100: Runtime, started: Any, tmp_path: Path) -> None:
    trace = synthetic(rt100.spec, 2.0)
    proc = started(rt100)
    log = tmp_path / "unknown.log"
    junk = {k: [(0x7AB, b"\xde\xad"), (0x123, bytes(8))] for k in range(50, 150)}
    pb = play(rt100, proc, trace, log, sync=True, as_fast_as_possible=True, inject=junk)
    out = stop(proc)
    assert "unknown ids: 200" in out and pb.stats.lost == 0
    assert all(s["fault_bits"] == 0 for s in pb.statuses)
    assert max(tau(pb, k) for k in range(50, 150)) > 0
    replayed(rt100, log)


def test_parameter_sets_are_acked_and_out_of_range_refused(rt100: Runtime, started: Any, tmp_path: Path) -> None:
    b = rt100.binding
    trace = synthetic(rt100.spec, 2.0)
    proc = started(rt100)
    log = tmp_path / "params.blf"
    pb = play(rt100, proc, trace, log, sync=True, as_fast_as_possible=True,
              inject={60: [b.encode_param_set("k_myo", 99.0)], 120: [b.encode_param_set("k_myo", 20.0)]})
    out = stop(proc)
    k_myo = b.param_index("k_myo")
    assert [(a["index"], a["result"]) for a in pb.acks] == [(k_myo, -2), (k_myo, 0)]
    assert pb.statuses[60]["fault_bits"] == BITS.param_refused and pb.statuses[61]["fault_bits"] == 0
    assert "params: applied 1, refused 1" in out
    before = [tau(pb, k) for k in range(100, 120)]
    after = [tau(pb, k) for k in range(120, 140)]
    assert max(after) > max(before) * 1.5  # k_myo 10 -> 20, never 99
    replayed(rt100, log)


def test_disable_mid_walk_zeroes_the_torque(rt100: Runtime, started: Any, tmp_path: Path) -> None:
    trace = synthetic(rt100.spec, 3.0, Enable(at_s=1.5, on=False))
    proc = started(rt100)
    log = tmp_path / "disable.log"
    pb = play(rt100, proc, trace, log, sync=True, as_fast_as_possible=True)
    stop(proc)
    off = first_tick(pb.statuses, lambda s: s["tick"] > 100 and s["gait_state"] == DISABLED)
    assert off == 150
    assert all(tau(pb, k) == 0.0 for k in range(off, 300)) and max(tau(pb, k) for k in range(100, 150)) > 0
    replayed(rt100, log)


def test_client_disconnect_is_a_transport_fault(rt100: Runtime, started: Any) -> None:
    trace = synthetic(rt100.spec, 1.5)
    proc = started(rt100, "timer")
    watcher = open_bus("socketcand", f"127.0.0.1:{proc.port}")  # a second client sees what follows
    seen: list[can.Message] = []
    done = threading.Event()

    def watch() -> None:  # read all the time: a client that stops reading is dropped as slow
        while not done.is_set():
            m = watcher.recv(0.05)
            if m is not None:
                seen.append(m)

    th = threading.Thread(target=watch)
    th.start()
    try:
        play(rt100, proc, trace, None)
        time.sleep(0.5)
    finally:
        done.set()
        th.join(5)
        watcher.shutdown()
    out = stop(proc)
    b = rt100.binding
    cmd_ids = {int(d.command.frame_id) for d in b.drives}
    events: list[tuple[str, Any]] = []
    for m in seen:
        d = b.decode_frame(m.arbitration_id, bytes(m.data))
        if d.kind == "status":
            events.append(("status", d.status))
        elif m.arbitration_id in cmd_ids:
            events.append(("command", max(d.torques.values())))
    lost_at = next(i for i, (kind, st) in enumerate(events) if kind == "status" and st.fault_bits & BITS.transport)
    assert any(kind == "command" and t > 0 for kind, t in events[:lost_at])  # it was assisting
    after = [t for kind, t in events[lost_at:] if kind == "command"]
    assert after and all(t == 0.0 for t in after)
    assert "transport" in out


# ---------------------------------------------------------------- the lab host runtime, in its own process


def test_host_runtime_process_over_socketcand(rt100: Runtime, started: Any) -> None:
    """`gaitspec run` in its own process against playback, both clients of a socketcand bus (the
    C runtime in SYNC mode with no SYNC on the bus only forwards: it never ticks); SIGTERM makes
    the host runtime send its safe state before it exits."""
    hub = started(rt100)
    channel = f"127.0.0.1:{hub.port}"
    host = subprocess.Popen([sys.executable, "-m", "gaitspec.cli", "run", str(ROOT / "spec" / "carry_assist.yaml"),
                             "--interface", "socketcand", "--channel", channel, "--tick", "timer"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert host.stdout is not None
        assert "host runtime on socketcand" in host.stdout.readline()
        trace = synthetic(rt100.spec, 2.0)
        pb = play(rt100, hub, trace, None)
        watcher = open_bus("socketcand", channel)
        host.send_signal(signal.SIGTERM)
        out, err = host.communicate(timeout=20)
        seen = [m for m in iter(lambda: watcher.recv(0.5), None)]
        watcher.shutdown()
    finally:
        if host.poll() is None:
            host.kill()
    assert host.returncode == 0, err
    assert pb.stats.lost == 0 and pb.stats.expected > 0
    assert max(s["gait_state"] for s in pb.statuses) >= 1  # it walked, not only stood disabled
    b = rt100.binding
    safe = [b.decode_frame(m.arbitration_id, bytes(m.data)) for m in seen]
    statuses = [d.status for d in safe if d.kind == "status" and d.status is not None]
    assert statuses and statuses[-1].fault_bits & BITS.shutdown
    assert [t for d in safe if d.kind == "command" for t in d.torques.values()][-2:] == [0.0, 0.0]
    assert "faults: shutdown" in out or "shutdown" in out
    stop(hub)
