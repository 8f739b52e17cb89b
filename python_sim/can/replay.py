"""Replay a recorded bus log through the Python reference model and check every torque command.

The inputs are decoded from the log with the SYNC timing rule: a frame logged after SYNC k-1
and before SYNC k is stamped k * period, and SYNC k runs tick k at that time. Parameter
requests, wrong-DLC frames and the supervisor's rules are applied as the runtime applies them
(`Supervisor` around the model). The first command of each drive after SYNC k is tick k's: it
must equal, after the DBC's quantisation, what the model commands; any later command of that
drive before the next SYNC is the safe state and must be the zero-torque code.

Two faults of the runtime's port cannot be seen in a log: a tick that overran and a transport
that dropped. When tick k's commands are zero torque where the model commands torque, tick k
is run again with such a fault latched (as the supervisor latches it), and the next status
frame must carry the OVERRUN or TRANSPORT bit; otherwise that is a difference.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import can

from gaitspec import ir
from gaitspec.can import codec
from gaitspec.sim.can.inputs import InputTable
from gaitspec.sim.can.steppers import ModelStepper
from gaitspec.sim.can.supervisor import Supervisor, fault_bits


@dataclass
class Difference:
    frame: int  # index of the frame in the log
    tick: int
    drive: str
    recorded: float
    expected: float

    def __str__(self) -> str:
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


def replay_log(spec: ir.Spec, binding: Any, frames: list[can.Message]) -> ReplayResult:
    sup = Supervisor(spec, ModelStepper(spec), fault_bits(), binding.status_machine.name)
    port_bits = sup.bits.overrun | sup.bits.transport
    table = InputTable(spec)
    period_us = round(1e6 / spec.rate_hz)
    quantised = _Quantiser(binding)
    safe = quantised({o.name: o.safe for o in spec.outputs})
    cmd_ids = {int(d.command.frame_id) for d in binding.drives}
    status_id = int(binding.status.message.frame_id)
    # the controller's other frames (heartbeat, acks) carry nothing the replay needs
    skip = {int(m.frame_id) for m in binding.own_messages()} - cmd_ids - {status_id}
    res = ReplayResult()
    expected: dict[str, float] = {}
    seen: set[str] = set()
    tick = -1
    checkpoint: tuple[Any, ...] = ()
    unconfirmed: int | None = None  # tick at which a port fault was taken to latch, not yet in a status

    def run_tick() -> None:
        nonlocal expected
        r = sup.step(table.snapshot(), table.ages_ms(tick * period_us))
        expected = quantised(r.outputs)
        res.gait_states[-1:] = [r.status[0]]

    for n, msg in enumerate(frames):
        if msg.is_error_frame or msg.is_remote_frame:
            continue
        fid = int(msg.arbitration_id)
        if fid in skip:
            continue
        d = binding.decode_frame(fid, bytes(msg.data))
        if d.kind in (codec.INPUT, codec.ENABLE):
            table.store(d.inputs, sup.tick * period_us)
        elif d.kind == codec.PARAM and d.param_index is not None and d.param_value is not None:
            sup.param_request(d.param_index, d.param_value)
        elif d.kind == codec.BAD_LEN:
            sup.raise_fault(sup.bits.bad_frame)
        elif d.kind == codec.SYNC:
            if tick >= 0:
                res.missing += len([dr for dr in binding.drives if dr.name not in seen])
            tick = sup.tick
            checkpoint = sup.checkpoint()
            res.gait_states.append(0)
            run_tick()
            seen = set()
            res.ticks += 1
        elif d.kind == codec.STATUS and d.status is not None and tick >= 0:
            if unconfirmed is not None:
                if not d.status.fault_bits & port_bits:
                    res.differences.append(Difference(n, tick, "status", float(d.status.fault_bits), float(port_bits)))
                unconfirmed = None
        elif d.kind == codec.COMMAND:
            for drive, torque in d.torques.items():
                if tick < 0:
                    res.before_sync += 1
                    continue
                want = safe[drive] if drive in seen else expected[drive]
                if torque != want and torque == safe[drive] and not seen and not sup.latched & port_bits:
                    # The port saw an overrun or a lost transport (timing, not in the log): the
                    # tick again with that fault latched; a status frame must confirm it.
                    sup.restore(checkpoint)
                    sup.raise_fault(sup.bits.overrun)
                    run_tick()
                    res.port_faults.append(tick)
                    unconfirmed = tick
                    want = expected[drive]
                seen.add(drive)
                res.compared += 1
                if torque != want:
                    res.differences.append(Difference(n, tick, drive, torque, want))
    if tick >= 0:
        res.missing += len([dr for dr in binding.drives if dr.name not in seen])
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
