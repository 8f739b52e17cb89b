"""The firmware with CubeMars AK drives: the hip velocities come from the drives' replies, which
answer the controller's commands. The SYNC schedule models them as playback sends them (checked
against playback itself, playing onto the Linux runtime), and the firmware's frames under QEMU
equal the Python model's commands and the Linux runtime's frames on that schedule."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import can
import pytest

from gaitspec.backends import firmware_build as fb
from gaitspec.backends.runtime_build import build_runtime
from gaitspec.can import ak_mit, load_can_binding
from gaitspec.cli import main
from gaitspec.frontend import load_spec
from gaitspec.sim.can.playback import Playback, PlaybackOptions
from gaitspec.sim.can.recorder import Recorder, read_log
from gaitspec.sim.can.schedule import SyncSchedule
from gaitspec.sim.native import firmware_run as fr
from gaitspec.sim.traces.trace import Trace
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace

from .conftest import DEFAULT_SPEC, ROOT
from .runtime_procs import Proc

AK = ROOT / "spec" / "bindings" / "can_carry_assist_ak.yaml"
TICKS = 600
Setup = tuple[Any, Any, Trace, Path, Path]  # spec, binding, trace, firmware, Linux runtime


@pytest.fixture(scope="module")
def setup(tmp_path_factory: pytest.TempPathFactory) -> Setup:
    fb.require("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size", "qemu-system-arm")
    root = tmp_path_factory.mktemp("fw-ak")
    spec = load_spec(DEFAULT_SPEC, {"framework": "actuators_velocity"})
    binding = load_can_binding(spec, AK)
    assert main(["firmware", str(DEFAULT_SPEC), "--target", "mps2-an386", "--can", str(AK),
                 "--set", "framework=actuators_velocity", "-o", str(root / "fw")]) == 0
    rt = build_runtime(spec, binding, "carry_assist.yaml", "can_carry_assist_ak.yaml", root / "rt").binary
    trace = load_trace(spec, bundled_recording("gaitprint_healthy_young.csv")).slice(0, TICKS)
    return spec, binding, trace, root / "fw" / f"{spec.name}.elf", rt


def test_ak_firmware_equals_model_and_linux_runtime(setup: Setup) -> None:
    spec, binding, trace, elf, rt = setup
    ticks = list(SyncSchedule(spec, binding, trace).ticks())
    ak_reply = int(binding.drives[0].reply.frame_id)
    assert sum(fid == ak_reply for fid, _ in ticks[5]) == 2  # a reply per drive before each SYNC
    run = fr.run_qemu(elf, fb.TARGETS["mps2-an386"], ticks)
    assert run.status == 0, run.stdout
    res = fr.compare_with_model(spec, binding, run)
    assert res.ticks == TICKS and res.missing == 0 and res.first is None, str(res.first)
    names = {s.index: s.name for s in binding.status_machine.states}
    assert {"single_stance_l", "single_stance_r"} <= {names[g] for g in res.gait_states}  # velocities used
    log = fr.by_tick(run.records, binding)
    assert len(log.start) == 2 and all(data == ak_mit.ENTER for _, data in log.start)
    linux = fr.run_linux_sync(rt, binding, ticks)
    assert fr.first_frame_difference(log, linux) is None


def test_schedule_is_what_playback_sends(setup: Setup, tmp_path: Path) -> None:
    """Playback in SYNC mode against the Linux runtime: the frames it sent between SYNCs are the
    schedule's. The reply to enter-motor-mode goes out when the runtime's frame arrives, before
    SYNC 0 or (the runtime holds its first frames for a new client) before SYNC 1: the first
    two ticks are compared together."""
    spec, binding, trace, _, rt = setup
    proc = Proc([str(rt), "--tick", "sync", "--listen", "127.0.0.1:0"])
    bus = can.Bus(interface="socketcand", host="127.0.0.1", port=proc.port, channel="can0")
    try:
        with Recorder(tmp_path / "bus.log") as rec:
            Playback(spec, binding, trace, bus, rec, PlaybackOptions(sync=True, as_fast_as_possible=True)).run()
    finally:
        proc.stop()
        bus.shutdown()
    sent: list[list[tuple[int, bytes]]] = [[]]
    sync_id = binding.sync_id
    for m in read_log(tmp_path / "bus.log"):
        if m.is_rx:
            continue
        sent[-1].append((int(m.arbitration_id), bytes(m.data)))
        if m.arbitration_id == sync_id:
            sent.append([])
    assert sent[-1] == [] or all(fid != sync_id for fid, _ in sent[-1])
    played = [t for t in sent if t and t[-1][0] == sync_id]
    want = list(SyncSchedule(spec, binding, trace).ticks())
    assert len(played) == TICKS
    assert Counter(played[0] + played[1]) == Counter(want[0] + want[1])
    for k in range(2, TICKS):
        assert Counter(played[k]) == Counter(want[k]), k
