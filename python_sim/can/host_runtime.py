"""The lab host runtime: the C runtime's loop on python-can, stepping the compiled C through cffi.

Frames are decoded by the binding's codec and kept in an `InputTable` with their arrival time;
the `Supervisor` runs the tick with the C runtime's rules. Two tick sources, as gaitspec-rt:
`timer` (absolute deadlines on the monotonic clock; a tick that ends after the next deadline
is a deadline miss, an OVERRUN fault, and the missed ticks are skipped) and `sync` (each SYNC
frame runs one tick; frames are stamped k * period). A bus error is a TRANSPORT fault. On exit
(duration, SIGINT, SIGTERM) the safe state goes out: zero-torque commands, the status with
SHUTDOWN and the drives' stop frames.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TextIO

import can

from gaitspec import ir
from gaitspec.can import codec
from gaitspec.sim.can.bus import message
from gaitspec.sim.can.inputs import InputTable
from gaitspec.sim.can.recorder import Recorder
from gaitspec.sim.can.supervisor import Stepper, Supervisor, TickResult, fault_bits, fault_names


@dataclass
class HostOptions:
    tick: str = "timer"  # timer | sync
    duration_s: float | None = None
    progress: TextIO | None = None  # a terminal for the progress line, or None
    should_stop: Callable[[], bool] = lambda: False


@dataclass
class HostResult:
    ticks: int = 0
    received: int = 0
    sent: int = 0
    dropped: int = 0  # wrong DLC
    unknown: int = 0
    deadline_misses: int = 0
    transport_errors: int = 0
    faults_seen: list[str] = field(default_factory=list)
    params_applied: int = 0
    params_refused: int = 0
    transport_failed: bool = False  # a receive error ended the run (gaitspec-rt exits 1 then too)

    def lines(self) -> list[str]:
        return [f"ticks: {self.ticks}", f"frames received: {self.received}", f"frames sent: {self.sent}",
                f"frames dropped: {self.dropped} (wrong DLC), unknown ids ignored: {self.unknown}",
                f"deadline misses: {self.deadline_misses}",
                f"faults: {', '.join(self.faults_seen) or 'none'}",
                f"parameters applied: {self.params_applied}, refused: {self.params_refused}"]


class HostRuntime:
    def __init__(self, spec: ir.Spec, binding: Any, bus: can.BusABC, recorder: Recorder, options: HostOptions,
                 stepper: Stepper) -> None:
        self.spec, self.binding, self.bus, self.rec, self.opt = spec, binding, bus, recorder, options
        self.bits = fault_bits()
        self.sup = Supervisor(spec, stepper, self.bits, binding.status_machine.name)
        self.table = InputTable(spec)
        self.period_us = round(1e6 / spec.rate_hz)
        self.t0_ns = time.perf_counter_ns()
        self.result = HostResult()
        self.last: TickResult | None = None
        self._last_progress = 0.0
        self._broken = False

    def _now_us(self) -> int:
        return ((time.perf_counter_ns() - self.t0_ns) // 1000) & 0xFFFFFFFF

    def _send(self, frames: list[tuple[int, bytes]]) -> None:
        for fid, data in frames:
            msg = message(fid, data)
            try:
                self.bus.send(msg)
            except (can.CanError, OSError):
                self.result.transport_errors += 1
                self.sup.raise_fault(self.bits.transport)
                continue
            self.rec.record(msg, rx=False)
            self.result.sent += 1

    def receive(self, timeout_s: float) -> None:
        try:
            msg = self.bus.recv(timeout=max(timeout_s, 0.0))
        except (can.CanError, OSError):
            self.result.transport_errors += 1
            self.sup.raise_fault(self.bits.transport)
            self._broken = True
            return
        if msg is None:
            return
        if msg.is_error_frame:
            self.sup.raise_fault(self.bits.transport)
            return
        self.rec.record(msg, rx=True)
        self.result.received += 1
        stamp = self.sup.tick * self.period_us if self.opt.tick == "sync" else self._now_us()
        d = self.binding.decode_frame(int(msg.arbitration_id), bytes(msg.data))
        if d.kind in (codec.INPUT, codec.ENABLE):
            self.table.store(d.inputs, stamp)
        elif d.kind == codec.SYNC:
            if self.opt.tick == "sync":
                self.run_tick(self.sup.tick * self.period_us)
        elif d.kind == codec.PARAM and d.param_index is not None and d.param_value is not None:
            self.sup.param_request(d.param_index, d.param_value)
        elif d.kind == codec.BAD_LEN:
            self.result.dropped += 1
            self.sup.raise_fault(self.bits.bad_frame)
        elif d.kind == codec.UNKNOWN_ID:
            self.result.unknown += 1

    def run_tick(self, now_us: int) -> None:
        r = self.sup.step(self.table.snapshot(), self.table.ages_ms(now_us & 0xFFFFFFFF))
        frames = [self.binding.encode_param_ack(i, rc, v) for i, rc, v in r.acks]
        frames += self.binding.encode_outputs(r.outputs, codec.CanStatus(*r.status, outputs=r.reported))
        self._send(frames)
        self.last = r
        self.result.ticks += 1
        self._show_progress()

    def _show_progress(self, force: bool = False) -> None:
        out = self.opt.progress
        if out is None or self.last is None:
            return
        now = time.monotonic()
        if not force and now - self._last_progress < 0.2:
            return
        self._last_progress = now
        r = self.last
        m = self.binding.status_machine
        state = m.states[r.status[0]].name if 0 <= r.status[0] < len(m.states) else str(r.status[0])
        torques = "  ".join(f"{d.output.name} {r.outputs.get(d.output.name, 0.0):6.2f} Nm" for d in self.binding.drives)
        faults = ",".join(fault_names(r.status[1])) or "none"
        reported = "".join(f"  {n} {r.reported.get(n, 0.0):g}" for n in self.binding.status.outputs)  # e.g. the legs' sources
        out.write(f"\rtick {r.status[2]:>8}  gait {state:<16} {torques}  faults {faults:<24}{reported}")
        out.flush()

    def _expired(self) -> bool:
        return self.opt.duration_s is not None and time.perf_counter_ns() - self.t0_ns >= self.opt.duration_s * 1e9

    def run(self) -> HostResult:
        self.t0_ns = time.perf_counter_ns()
        self._send(self.binding.drive_start_frames())
        try:
            if self.opt.tick == "sync":
                while not (self._broken or self.opt.should_stop() or self._expired()):
                    self.receive(0.05)
            else:
                self._timer_loop()
        except KeyboardInterrupt:
            pass
        finally:
            self.safe_state()
        self.result.transport_failed = self._broken
        self.result.faults_seen = fault_names(self.sup.seen)
        self.result.params_applied = self.sup.n.params_applied
        self.result.params_refused = self.sup.n.params_refused
        return self.result

    def _timer_loop(self) -> None:
        period_ns = self.period_us * 1000
        deadline = self.t0_ns + period_ns
        while not (self._broken or self.opt.should_stop() or self._expired()):
            while (now := time.perf_counter_ns()) < deadline:
                self.receive((deadline - now) / 1e9)
            wake = time.perf_counter_ns()
            self.run_tick(self._now_us())
            done = time.perf_counter_ns()
            if done - wake > period_ns:
                self.sup.raise_fault(self.bits.overrun)  # the tick's work took longer than a tick
            deadline += period_ns
            if done > deadline:
                missed = (done - deadline) // period_ns + 1  # skip, never a burst of late ticks
                self.result.deadline_misses += missed
                deadline += missed * period_ns
                self.sup.raise_fault(self.bits.overrun)

    def safe_state(self) -> None:
        outputs, status = self.sup.shutdown()
        st = codec.CanStatus(*status, outputs=self.sup.last_outputs)  # the last step's reported outputs
        self._send(self.binding.encode_safe(st) + self.binding.drive_stop_frames())
        if self.opt.progress is not None and self.last is not None:
            self.last = TickResult(outputs, self.last.states, status, [], self.last.reported)  # the line ends on what went out last
            self._show_progress(force=True)
            self.opt.progress.write("\n")


def progress_stream() -> TextIO | None:
    """Standard output when it is a terminal (the progress line), else None."""
    return sys.stdout if sys.stdout.isatty() else None
