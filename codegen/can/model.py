"""What a CAN binding says, once it is checked: which DBC message and signal carries each spec
input and output, and the drives, status, heartbeat and parameter messages. The loader
(binding.py) builds it; the frame codec (codec.py) and the C glue generator read it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from gaitspec import ir
from gaitspec.errors import Loc

from .ak_mit import AkRanges
from .dbc import Dbc

PROTOCOLS = ("gaitspec", "ak_mit")


@dataclass
class InputBind:
    """A spec input carried by a message: one signal per element, each on a page (the
    multiplexer value of its signal, None when the message is not multiplexed)."""

    input: ir.Input
    message: Any  # cantools Message
    signals: list[str]
    pages: list[int | None]
    factor: float  # spec value = DBC physical value * factor (1 unless a unit conversion is declared)
    loc: Loc

    @property
    def is_bool(self) -> bool:
        return self.input.kind == ir.Ty.BOOL


@dataclass
class DriveBind:
    """A hip drive: its protocol, the spec output it is commanded with, its frames."""

    name: str
    protocol: str  # one of PROTOCOLS
    output: ir.Output
    command: Any  # cantools Message
    torque: str  # the torque signal of the command (T_ff for AK)
    counter: str | None  # own protocol: the command counter signal (tick modulo 256)
    reply: Any | None  # the drive's reply message
    position: str | None  # the reply's position signal, when bound
    motor_id: int | None  # AK: the motor id (command frame id and reply multiplexer value)
    ranges: AkRanges | None  # AK: the drive's P, V, T ranges
    loc: Loc

    def torque_range(self) -> tuple[float, float]:
        if self.ranges is not None:
            return self.ranges.t
        sig = self.command.get_signal_by_name(self.torque)
        return float(sig.minimum), float(sig.maximum)


@dataclass
class RoleMessage:
    """A message whose signals play fixed roles (status: gait_state, fault_bits, ...); the status
    may also report spec outputs, each on a signal of its own (`outputs`)."""

    message: Any
    signals: dict[str, str]  # role -> signal name
    outputs: dict[str, str] = field(default_factory=dict)  # spec output -> signal name, in binding order


@dataclass
class BindingModel:
    spec: ir.Spec
    file: str
    dbc: Dbc
    bitrate: int
    sync: Any  # cantools Message
    inputs: dict[str, InputBind]
    drives: list[DriveBind]
    status: RoleMessage
    status_machine: ir.Machine
    heartbeat: RoleMessage
    param_set: RoleMessage
    param_ack: RoleMessage
    warnings: list[str] = field(default_factory=list)
    locs: dict[str, Loc] = field(default_factory=dict)  # top-level key -> where it is written

    @property
    def db(self) -> Any:
        return self.dbc.db

    @property
    def sync_id(self) -> int:
        return int(self.sync.frame_id)

    @property
    def period_ms(self) -> float:
        return 1000.0 / self.spec.rate_hz

    @property
    def spec_hash32(self) -> int:
        return int(self.spec.source_hash[:8], 16)

    def input_messages(self) -> list[Any]:
        """Messages that carry inputs, in order of first use."""
        seen: dict[str, Any] = {}
        for b in self.inputs.values():
            seen.setdefault(b.message.name, b.message)
        return list(seen.values())

    def own_messages(self) -> list[Any]:
        """Messages the controller sends."""
        out = [d.command for d in self.drives] + [self.status.message, self.heartbeat.message, self.param_ack.message]
        return list({m.name: m for m in out}.values())

    def messages(self) -> list[Any]:
        """Every message of the bound set: what the bus load counts."""
        ms = [self.sync, *self.input_messages(), *[d.reply for d in self.drives if d.reply is not None],
              *self.own_messages(), self.param_set.message]
        return list({m.name: m for m in ms}.values())

    def pages(self, message: Any) -> list[int | None]:
        """The multiplexer values the binding uses on a message ([None] if not multiplexed)."""
        used: set[int] = set()
        for b in self.inputs.values():
            if b.message.name == message.name:
                used.update(p for p in b.pages if p is not None)
        for d in self.drives:
            if d.reply is not None and d.reply.name == message.name and d.motor_id is not None and message.is_multiplexed():
                used.add(d.motor_id)
        pages: list[int | None] = [*sorted(used)]
        return pages if pages else [None]

    def cycle_ticks(self, message: Any) -> int:
        """The message's cycle in ticks (1: every tick); checked to be whole by the loader."""
        return max(1, round(float(message.cycle_time) / self.period_ms))
