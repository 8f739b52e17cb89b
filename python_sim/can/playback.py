"""The virtual exoskeleton: a python-can node that plays a trace onto the bus in real time.

Each tick it sends the inputs that have a new sample in the trace (`frames_due`) as the DBC's
sensor frames, at their cycle times (`CanBinding.encode_inputs`), then, in SYNC mode, the SYNC
frame. It answers as the two drives: an AK drive replies to each MIT command with the trace's
hip velocity and angle (0 when the trace has none) of the tick the command leads into; drives
of the own protocol send their state frame as a sensor. Every frame on the bus goes to the recorder.

Loss: after each tick the controller owes one torque command per drive. In SYNC mode the
runtime answers the SYNCs in order, so the j-th command of a drive is tick j's; in timer mode a
command belongs to the controller tick its status frame names (with fewer than two status
frames, each tick played owes one). Commands owed and never seen are lost.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import can

from gaitspec import ir
from gaitspec.can import ak_mit, codec
from gaitspec.sim.can.bus import message
from gaitspec.sim.can.clock import Deadlines
from gaitspec.sim.can.recorder import Recorder
from gaitspec.sim.can.schedule import SyncSchedule
from gaitspec.sim.can.stats import BusStats
from gaitspec.sim.traces.trace import Trace

Frame = tuple[int, bytes]


@dataclass
class PlaybackOptions:
    sync: bool = False  # send a SYNC after each tick's sensor frames
    rate_scale: float = 1.0  # 2.0 plays twice as fast as the trace's time
    duration_s: float | None = None  # play only this much of the trace
    as_fast_as_possible: bool = False  # SYNC mode: the next tick as soon as this tick's commands came
    reply_timeout_s: float = 0.5  # how long to wait for a tick's commands (fast mode, and at the end)
    inject: dict[int, list[Frame]] = field(default_factory=dict)  # tick -> raw frames after its sensors
    progress: Callable[[int, int, BusStats], None] | None = None


@dataclass
class PlaybackResult:
    ticks: int
    stats: BusStats
    lateness: str
    late_ticks: int
    commands: dict[int, dict[str, float]]  # SYNC mode: tick -> drive name -> torque received
    statuses: list[dict[str, Any]]  # decoded status frames, in arrival order
    acks: list[dict[str, Any]]  # decoded parameter acknowledgements


class Playback:
    def __init__(self, spec: ir.Spec, binding: Any, trace: Trace, bus: can.BusABC, recorder: Recorder,
                 options: PlaybackOptions) -> None:
        self.spec, self.binding, self.trace, self.bus, self.rec, self.opt = spec, binding, trace, bus, recorder, options
        self.stats = BusStats()
        ticks = trace.ticks
        if options.duration_s is not None:
            ticks = min(ticks, max(0, round(options.duration_s * trace.rate_hz)))
        self.ticks = ticks
        self.schedule = SyncSchedule(spec, binding, trace)
        self.new = self.schedule.new
        self.command_ids = {int(d.command.frame_id): d for d in binding.drives}
        self.ak = {int(d.motor_id): d for d in binding.drives if d.protocol == "ak_mit"}
        self.tick = -1  # the tick whose sensor frames went out last
        self.syncs = 0  # SYNC mode: SYNC frames sent
        self.commands: dict[int, dict[str, float]] = {}
        self._cmd_count: dict[str, int] = {d.name: 0 for d in binding.drives}  # commands per drive so far
        self._sent_ns: list[int] = []  # SYNC mode: when each tick's sensor frames went out
        self.statuses: list[dict[str, Any]] = []
        self.acks: list[dict[str, Any]] = []
        self._status_marks: list[tuple[int, int]] = []  # (status tick counter, commands seen before it)
        self._commands_seen = 0
        self._sensor_sent_ns = 0
        self._latency_open = False

    # ------------------------------------------------------------ sending

    def _send(self, frame_id: int, data: bytes) -> None:
        msg = message(frame_id, data)
        self.bus.send(msg)
        self.rec.record(msg, rx=False)
        self.stats.sent += 1

    def _ak_reply(self, drive: Any, k: int) -> None:
        """The drive's reply with the trace's hip velocity and angle at tick k (none in a dropout)."""
        frame = self.schedule.drive_reply(drive, k)
        if frame is not None:
            self._send(*frame)

    def send_tick(self, k: int) -> None:
        for frame_id, data in self.schedule.sensor_frames(k):  # AK drives reply to commands, below
            self._send(frame_id, data)
        for frame_id, data in self.opt.inject.get(k, []):
            self._send(frame_id, data)
        self.tick = k
        self._sensor_sent_ns = time.perf_counter_ns()
        self._latency_open = True
        if self.opt.sync:
            self._send(*self.binding.encode_sync())
            self.syncs += 1
            self._sent_ns.append(self._sensor_sent_ns)
            self.commands.setdefault(k, {})

    # ------------------------------------------------------------ receiving

    def receive(self, timeout_s: float) -> None:
        msg = self.bus.recv(timeout=max(timeout_s, 0.0))
        if msg is None or msg.is_error_frame:
            return
        now = time.perf_counter_ns()
        self.rec.record(msg, rx=True)
        self.stats.received += 1
        fid, data = int(msg.arbitration_id), bytes(msg.data)
        decoded = self.binding.decode_frame(fid, data)
        self.stats.by_kind[decoded.kind] += 1
        if decoded.kind == codec.COMMAND:
            self._on_command(self.command_ids[fid], decoded.torques, now)
        elif decoded.kind == codec.AK_SPECIAL and data == ak_mit.ENTER and fid in self.command_ids:
            self._ak_reply(self.command_ids[fid], max(self.tick, 0))  # a drive answers enter-motor-mode
        elif decoded.kind == codec.STATUS and decoded.status is not None:
            st = decoded.status
            self.statuses.append({"gait_state": st.gait_state, "fault_bits": st.fault_bits, "tick": st.tick})
            self._status_marks.append((st.tick, self._commands_seen))
        elif decoded.kind == codec.PARAM_ACK:
            self.acks.append({"index": decoded.param_index, "result": decoded.param_result, "value": decoded.param_value})

    def _on_command(self, drive: Any, torques: dict[str, float], now_ns: int) -> None:
        self._commands_seen += 1
        if self.opt.sync:
            # The runtime answers the SYNCs in order with one command per drive: the j-th
            # command of a drive is tick j's, however late it comes (later ones: the safe state).
            k = self._cmd_count[drive.name]
            self._cmd_count[drive.name] = k + 1
            if k < self.syncs:
                got = self.commands.setdefault(k, {})
                if not got:
                    self.stats.latency_ns.append(now_ns - self._sent_ns[k])
                got.update(torques)
        elif self._latency_open:
            self.stats.latency_ns.append(now_ns - self._sensor_sent_ns)
            self._latency_open = False
        if drive.protocol == "ak_mit":
            self._ak_reply(drive, self.tick + 1)

    def _tick_complete(self, k: int) -> bool:
        return len(self.commands.get(k, {})) >= len(self.command_ids)

    def _drain(self, until: Callable[[], bool], timeout_s: float) -> None:
        end = time.perf_counter_ns() + int(timeout_s * 1e9)
        while not until() and (left := end - time.perf_counter_ns()) > 0:
            self.receive(left / 1e9)

    # ------------------------------------------------------------ the run

    def run(self) -> PlaybackResult:
        period_ns = max(1, round(1e9 / (self.trace.rate_hz * self.opt.rate_scale)))
        clock = Deadlines(period_ns)
        fast = self.opt.sync and self.opt.as_fast_as_possible
        for drive in self.ak.values():
            self._ak_reply(drive, 0)  # a drive reports its state once when the bus comes up
        t_start = time.perf_counter_ns()
        clock.start(t_start)
        for k in range(self.ticks):
            if fast:
                if k > 0:
                    self._drain(partial(self._tick_complete, k - 1), self.opt.reply_timeout_s)
            else:
                clock.wait(k, self.receive)
            self.send_tick(k)
            if self.opt.progress is not None:
                self.opt.progress(k, self.ticks, self.stats)
        if self.opt.sync and self.ticks:
            self._drain(lambda: self._tick_complete(self.ticks - 1), self.opt.reply_timeout_s)
        else:
            self._drain(lambda: False, min(self.opt.reply_timeout_s, 5 * period_ns / 1e9))
        self.stats.elapsed_s = (time.perf_counter_ns() - t_start) / 1e9
        self.count_lost()
        return PlaybackResult(self.ticks, self.stats, clock.lateness.summary() if not fast else "paced by the replies",
                              clock.lateness.late if not fast else 0, self.commands, self.statuses, self.acks)

    def count_lost(self) -> None:
        """Count the commands owed and lost in `stats` (again after more frames were received)."""
        n = len(self.command_ids)
        if self.opt.sync:
            self.stats.expected = self.ticks * n
            got = sum(min(len(self.commands.get(k, {})), n) for k in range(self.ticks))
            self.stats.lost = self.stats.expected - got
            return
        # Timer mode: the controller ticks on its own and numbers its status frames (mod 2^16);
        # a tick's commands go out before its status, so those between the first and the last
        # status seen belong to the ticks after the first.
        marks = self._status_marks
        if len(marks) < 2:
            # no tick numbers to go by: one command per drive per tick played is owed
            self.stats.expected = self.ticks * n
            self.stats.lost = max(0, self.stats.expected - self._commands_seen)
            return
        span = sum((b[0] - a[0]) % 65536 for a, b in itertools.pairwise(marks))
        self.stats.expected = span * n
        self.stats.lost = max(0, self.stats.expected - (marks[-1][1] - marks[0][1]))
