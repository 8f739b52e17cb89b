"""Replay a recorded bus log through the Python reference model and check every torque command.

The inputs are decoded from the log with the SYNC timing rule: a frame logged after SYNC k-1
and before SYNC k is stamped k * period, and SYNC k runs tick k at that time. Parameter
requests, wrong-DLC frames and the supervisor's rules are applied as the runtime applies them
(`Supervisor` around the model). The runtime answers the SYNCs in order with one command per
drive, so the j-th command of a drive in the log is tick j's, however late it came: it must
equal, after the DBC's quantisation, what the model commands. Commands beyond the number of
SYNCs are the safe state and must be the zero-torque code. A status frame that reports outputs
(the binding's `status.outputs`, such as each leg's phase source) must carry the model's values
of the tick it names, as its signals code them.

Two faults of the runtime's port cannot be seen in a log: a tick that overran and a transport
that dropped. When tick k's commands are zero torque where the model commands torque, ticks k..
are run again with such a fault latched before tick k (as the supervisor latches it), and the
next status frame must carry the OVERRUN or TRANSPORT bit; otherwise that is a difference.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import can

from gaitspec import ir
from gaitspec.can import codec
from gaitspec.sim.can.inputs import InputTable
from gaitspec.sim.can.steppers import ModelStepper
from gaitspec.sim.can.supervisor import Checkpoint, Supervisor, fault_bits


@dataclass
class Difference:
    frame: int  # index of the frame in the log
    tick: int
    drive: str
    recorded: float
    expected: float

    def __str__(self) -> str:
        if self.drive.startswith("status:"):
            return (f"frame {self.frame} (tick {self.tick}): the status reports {self.drive[7:]} = {self.recorded!r}, "
                    f"the model {self.expected!r}")
        if self.drive == "status":
            return (f"frame {self.frame} (tick {self.tick}): zero torque without a cause: the status's fault bits "
                    f"{int(self.recorded):#x} show no overrun or transport fault")
        return (f"frame {self.frame} (tick {self.tick}): drive {self.drive} commanded {self.recorded!r} Nm, "
                f"the model commands {self.expected!r} Nm")


@dataclass
class ReplayResult:
    ticks: int = 0
    compared: int = 0
    missing: int = 0  # ticks x drives with no command in the log
    before_sync: int = 0  # commands logged before the first SYNC (not compared)
    differences: list[Difference] = field(default_factory=list)
    gait_states: list[int] = field(default_factory=list)
    port_faults: list[int] = field(default_factory=list)  # ticks where an overrun or transport loss latched

    @property
    def first(self) -> Difference | None:
        return self.differences[0] if self.differences else None


class _Reported:
    """The outputs a status frame reports, as its signals code them, per output values."""

    def __init__(self, binding: Any) -> None:
        self.binding = binding
        self.memo: dict[tuple[float, ...], dict[str, float]] = {}

    def __call__(self, reported: dict[str, float]) -> dict[str, float]:
        names = self.binding.status.outputs
        key = tuple(reported.get(n, 0.0) for n in names)
        got = self.memo.get(key)
        if got is None:
            frame = next(f for f in self.binding.encode_safe(codec.CanStatus(outputs=dict(zip(names, key, strict=True))))
                         if f[0] == self.binding.status.message.frame_id)
            status = self.binding.decode_frame(*frame).status
            got = self.memo[key] = dict(status.outputs) if status is not None else {}
        return got


class _Quantiser:
    """Each drive's torque as the runtime's command frame carries it (the codec's encoding
    decoded back), remembered per output values: a walk repeats a few torques many times."""

    def __init__(self, binding: Any) -> None:
        self.binding = binding
        self.names = [d.output.name for d in binding.drives]
        self.memo: dict[tuple[float, ...], dict[str, float]] = {}

    def __call__(self, outputs: dict[str, float]) -> dict[str, float]:
        key = tuple(outputs[n] for n in self.names)
        got = self.memo.get(key)
        if got is None:
            got = {}
            for fid, data in self.binding.encode_outputs(outputs, codec.CanStatus(0, 0, 0)):
                got.update(self.binding.decode_commands(fid, data))
            self.memo[key] = got
        return got


@dataclass
class _Tick:
    checkpoint: Checkpoint  # the supervisor before the tick's step
    values: dict[str, Any]
    ages: dict[str, int]
    expected: dict[str, float] = field(default_factory=dict)
    state: int = 0
    reported: dict[str, float] = field(default_factory=dict)  # what its status must report


class _Replayer:
    def __init__(self, spec: ir.Spec, binding: Any) -> None:
        self.binding = binding
        self.sup = Supervisor(spec, ModelStepper(spec), fault_bits(), binding.status_machine.name)
        self.port_bits = self.sup.bits.overrun | self.sup.bits.transport
        self.table = InputTable(spec)
        self.period_us = round(1e6 / spec.rate_hz)
        self.quantised = _Quantiser(binding)
        self.reported = _Reported(binding)
        self.safe = self.quantised({o.name: o.safe for o in spec.outputs})
        self.ticks: list[_Tick] = []
        self.count: dict[str, int] = {d.name: 0 for d in binding.drives}  # commands seen per drive
        self.res = ReplayResult()
        self.unconfirmed: int | None = None

    def _step(self, t: _Tick) -> None:
        r = self.sup.step(t.values, t.ages)
        t.expected, t.state = self.quantised(r.outputs), r.status[0]
        if self.binding.status.outputs:
            t.reported = self.reported(r.reported)

    def sync(self) -> None:
        k = self.sup.tick
        t = _Tick(self.sup.checkpoint(), self.table.snapshot(), self.table.ages_ms(k * self.period_us))
        self._step(t)
        self.ticks.append(t)

    def rerun_with_port_fault(self, k: int) -> None:
        """Ticks k.. again, with an overrun latched before tick k (what the port reported)."""
        self.sup.restore(self.ticks[k].checkpoint)
        self.sup.raise_fault(self.sup.bits.overrun)
        for i in range(k, len(self.ticks)):
            if i > k:  # what arrived between the ticks: parameter requests, faults
                cp = self.ticks[i].checkpoint
                self.sup.queue = list(cp.queue)
                self.sup.pending |= cp.pending
                self.sup.refused_since_tick = self.sup.refused_since_tick or cp.refused_since_tick
            self._step(self.ticks[i])
        self.res.port_faults.append(k)
        self.unconfirmed = k

    def command(self, n: int, drive: str, torque: float) -> None:
        k = self.count[drive]
        self.count[drive] = k + 1
        if not self.ticks:
            self.res.before_sync += 1
            return
        if k >= len(self.ticks):  # beyond the SYNCs: the safe state
            want = self.safe[drive]
        else:
            want = self.ticks[k].expected[drive]
            if torque != want and torque == self.safe[drive] and not self.sup.latched & self.port_bits:
                self.rerun_with_port_fault(k)
                want = self.ticks[k].expected[drive]
        self.res.compared += 1
        if torque != want:
            self.res.differences.append(Difference(n, min(k, len(self.ticks) - 1), drive, torque, want))

    def status(self, n: int, st: codec.CanStatus) -> None:
        if self.unconfirmed is not None:
            if not st.fault_bits & self.port_bits:
                self.res.differences.append(Difference(n, self.unconfirmed, "status", float(st.fault_bits), 0.0))
            self.unconfirmed = None
        k = self._tick_of(st.tick)
        if k is None:
            return
        for name, want in self.ticks[k].reported.items():
            if st.outputs.get(name) != want:
                self.res.differences.append(Difference(n, k, f"status:{name}", float(st.outputs.get(name, 0.0)), want))

    def _tick_of(self, tick16: int) -> int | None:
        """The replayed tick a status names (its tick counter is modulo 65536); the safe state's
        status names the tick after the last and reports the last step's outputs."""
        last = len(self.ticks) - 1
        if last < 0:
            return None
        if tick16 == (last + 1) & 0xFFFF:
            return last
        back = (last - tick16) & 0xFFFF
        return last - back if back <= last else None


def replay_log(spec: ir.Spec, binding: Any, frames: list[can.Message]) -> ReplayResult:
    rp = _Replayer(spec, binding)
    cmd_ids = {int(d.command.frame_id) for d in binding.drives}
    status_id = int(binding.status.message.frame_id)
    # the controller's other frames (heartbeat, acks) carry nothing the replay needs
    skip = {int(m.frame_id) for m in binding.own_messages()} - cmd_ids - {status_id}
    sup = rp.sup
    for n, msg in enumerate(frames):
        if msg.is_error_frame or msg.is_remote_frame:
            continue
        fid = int(msg.arbitration_id)
        if fid in skip:
            continue
        d = binding.decode_frame(fid, bytes(msg.data))
        if d.kind in (codec.INPUT, codec.ENABLE):
            rp.table.store(d.inputs, sup.tick * rp.period_us)
        elif d.kind == codec.PARAM and d.param_index is not None and d.param_value is not None:
            sup.param_request(d.param_index, d.param_value)
        elif d.kind == codec.BAD_LEN:
            sup.raise_fault(sup.bits.bad_frame)
        elif d.kind == codec.SYNC:
            rp.sync()
        elif d.kind == codec.STATUS and d.status is not None:
            rp.status(n, d.status)
        elif d.kind == codec.COMMAND:
            for drive, torque in d.torques.items():
                rp.command(n, drive, torque)
    res = rp.res
    res.ticks = len(rp.ticks)
    res.gait_states = [t.state for t in rp.ticks]
    res.missing = sum(max(0, res.ticks - c) for c in rp.count.values())
    return res


def format_replay(res: ReplayResult, source: str) -> list[str]:
    lines = [f"{source}: {res.ticks} ticks replayed, {res.compared} torque commands compared, "
             f"{len(res.differences)} differ, {res.missing} missing"]
    if res.port_faults:
        lines.append(f"  the runtime's port reported an overrun or a lost transport before tick(s) "
                     f"{', '.join(map(str, res.port_faults[:5]))}: zero torque from there, as the supervisor requires")
    if res.before_sync:
        lines.append(f"  {res.before_sync} commands before the first SYNC were not compared")
    if res.first is not None:
        lines.append(f"  first difference: {res.first}")
    return lines
