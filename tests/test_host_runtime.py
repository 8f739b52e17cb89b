"""`gaitspec run` (the compiled C on python-can) against playback on python-can's virtual bus,
and the replay of the recorded log through the Python model."""

from __future__ import annotations

import io
import re
from pathlib import Path

import can
import pytest

from gaitspec import ir
from gaitspec.can import load_can_binding
from gaitspec.frontend import load_spec
from gaitspec.sim.can.recorder import read_log
from gaitspec.sim.can.replay import replay_log
from gaitspec.sim.synthetic import GaitParams, SensorFault, synthetic_trace
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace

from .can_nodes import host_and_playback
from .conftest import ROOT

BINDINGS = ROOT / "spec" / "bindings"


@pytest.mark.parametrize("binding_file", ["can_carry_assist.yaml", "can_carry_assist_ak.yaml"])
def test_sync_run_loses_nothing_and_replays_equal(tmp_path: Path, default_spec: ir.Spec, binding_file: str) -> None:
    binding = load_can_binding(default_spec, BINDINGS / binding_file)
    trace = load_trace(default_spec, bundled_recording("gaitpdb_GaCo01_01.csv")).slice(0, 600)
    log = tmp_path / "bus.blf"
    pb, host = host_and_playback(default_spec, binding, trace, log, as_fast_as_possible=True)
    assert pb.stats.lost == 0 and pb.stats.expected == 2 * 600
    assert host.ticks == 600 and host.dropped == 0 and host.unknown == 0
    torques = [t for k in range(600) for t in pb.commands[k].values()]
    assert max(torques) > 2.0  # the walk was assisted, not a run of zeros
    res = replay_log(default_spec, binding, read_log(log))
    assert res.ticks == 600 and res.compared == 1200 and res.missing == 0
    assert res.first is None, str(res.first)
    if "ak" in binding_file:
        assert pb.stats.by_kind["input"] == 0  # AK replies go from playback, never back to it


def test_replay_names_the_first_changed_command(tmp_path: Path, default_spec: ir.Spec) -> None:
    binding = load_can_binding(default_spec, BINDINGS / "can_carry_assist.yaml")
    trace = load_trace(default_spec, bundled_recording("gaitpdb_GaCo02_01.csv")).slice(0, 200)
    log = tmp_path / "bus.log"
    host_and_playback(default_spec, binding, trace, log, as_fast_as_possible=True)
    frames = read_log(log)
    cmd_id = int(binding.drives[0].command.frame_id)
    idx = [i for i, m in enumerate(frames) if m.arbitration_id == cmd_id][150]
    data = bytearray(frames[idx].data)
    data[0] ^= 0x01  # one LSB (0.01 Nm) off
    frames[idx] = can.Message(arbitration_id=cmd_id, data=bytes(data), is_extended_id=False)
    res = replay_log(default_spec, binding, frames)
    assert res.first is not None and res.first.frame == idx and res.first.drive == "left"
    assert abs(res.first.recorded - res.first.expected) == pytest.approx(0.01)
    assert len(res.differences) == 1


def test_timer_mode_counts_no_loss(tmp_path: Path, default_spec: ir.Spec) -> None:
    binding = load_can_binding(default_spec, BINDINGS / "can_carry_assist.yaml")
    trace = load_trace(default_spec, bundled_recording("gaitpdb_GaCo01_01.csv")).slice(0, 150)
    pb, host = host_and_playback(default_spec, binding, trace, None, tick="timer")
    assert pb.stats.expected > 0 and pb.stats.lost == 0  # how many ticks ran is timing, not asserted
    assert pb.stats.latency_ns and host.ticks > 0
    print(pb.stats.latency_summary(), pb.lateness, f"host deadline misses {host.deadline_misses}")


def test_progress_line_shows_tick_gait_torque_and_faults(default_spec: ir.Spec) -> None:
    binding = load_can_binding(default_spec, BINDINGS / "can_carry_assist.yaml")
    trace = load_trace(default_spec, bundled_recording("gaitpdb_GaCo01_01.csv")).slice(0, 100)
    line = io.StringIO()
    host_and_playback(default_spec, binding, trace, None, progress=line, as_fast_as_possible=True)
    shown = line.getvalue().split("\r")
    assert shown[0] == "" and shown[-1].endswith("\n")  # rewritten in place, ended on exit
    last = shown[-1]
    assert re.match(r"tick +\d+  gait \w+ +tau_l +\d+\.\d\d Nm  tau_r +\d+\.\d\d Nm  faults shutdown", last), last
    assert any("gait double_stance" in s or "gait single_stance" in s for s in shown)
    assert last.rstrip().endswith("source_l 0  source_r 0")  # the status's reported outputs: both legs on their insoles


def test_replay_checks_the_reported_sources(tmp_path: Path, default_spec: ir.Spec) -> None:
    """Framework auto, the left insole's stream stopping for a second of a synthetic walk: the host
    runtime's status frames report source_l 1 while the left leg is on the hips, the replay finds
    every status equal to the model's, and names a status whose SourceL bit was flipped."""
    spec = load_spec(default_spec.file, {"framework": "auto"})
    binding = load_can_binding(spec, BINDINGS / "can_carry_assist.yaml")
    trace = synthetic_trace(spec, GaitParams(duration_s=4.0, events=(
        SensorFault(at_s=1.5, duration_s=1.0, input="fsr_l", kind="dropout"),)))
    log = tmp_path / "bus.log"
    host_and_playback(spec, binding, trace, log, as_fast_as_possible=True)
    frames = read_log(log)
    sid = int(binding.status.message.frame_id)
    reports = [binding.decode_frame(sid, bytes(m.data)).status for m in frames if m.arbitration_id == sid]
    hips = [st.tick for st in reports if st is not None and st.outputs["source_l"] == 1.0]
    assert hips and hips[0] > 150 and hips[-1] < 400  # on the hips during the dropout and return_ms after it
    res = replay_log(spec, binding, frames)
    assert res.first is None, str(res.first)
    idx = [i for i, m in enumerate(frames) if m.arbitration_id == sid][hips[0]]
    data = bytearray(frames[idx].data)
    data[0] ^= 0x40  # SourceL (bit 6) off
    frames[idx] = can.Message(arbitration_id=sid, data=bytes(data), is_extended_id=False)
    res = replay_log(spec, binding, frames)
    assert [(d.frame, d.drive, d.recorded, d.expected) for d in res.differences] == [(idx, "status:source_l", 0.0, 1.0)]
    assert "the status reports source_l = 0.0, the model 1.0" in str(res.first)
