"""Replay a recorded bus log through the Python reference model and check every torque command.

The inputs are decoded from the log with the SYNC timing rule: a frame logged after SYNC k-1
and before SYNC k is stamped k * period, and SYNC k runs tick k at that time. Parameter
requests, wrong-DLC frames and the supervisor's rules are applied as the runtime applies them
(`Supervisor` around the model). The first command of each drive after SYNC k is tick k's: it
must equal, after the DBC's quantisation, what the model commands; any later command of that
drive before the next SYNC is the safe state and must be the zero-torque code.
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

    @property
    def first(self) -> Difference | None:
        return self.differences[0] if self.differences else None


def _quantised(binding: Any, outputs: dict[str, float], tick: int) -> dict[str, float]:
    """Each drive's torque as the runtime's command frame carries it."""
    out: dict[str, float] = {}
    for fid, data in binding.encode_outputs(outputs, codec.CanStatus(0, 0, tick)):
        out.update(binding.decode_commands(fid, data))
    return out


def replay_log(spec: ir.Spec, binding: Any, frames: list[can.Message]) -> ReplayResult:
    sup = Supervisor(spec, ModelStepper(spec), fault_bits(), binding.status_machine.name)
    table = InputTable(spec)
    period_us = round(1e6 / spec.rate_hz)
    safe = _quantised(binding, {o.name: o.safe for o in spec.outputs}, 0)
    res = ReplayResult()
    expected: dict[str, float] = {}
    seen: set[str] = set()
    tick = -1
    for n, msg in enumerate(frames):
        if msg.is_error_frame or msg.is_remote_frame:
            continue
        d = binding.decode_frame(int(msg.arbitration_id), bytes(msg.data))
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
            r = sup.step(table.snapshot(), table.ages_ms(tick * period_us))
            expected = _quantised(binding, r.outputs, tick)
            seen = set()
            res.ticks += 1
            res.gait_states.append(r.status[0])
        elif d.kind == codec.COMMAND:
            for drive, torque in d.torques.items():
                if tick < 0:
                    res.before_sync += 1
                    continue
                want = safe[drive] if drive in seen else expected[drive]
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
    if res.before_sync:
        lines.append(f"  {res.before_sync} commands before the first SYNC were not compared")
    if res.first is not None:
        lines.append(f"  first difference: {res.first}")
    return lines
