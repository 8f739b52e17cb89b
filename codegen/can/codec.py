"""The Python frame codec of a checked CAN binding: sensor frames from input values (for
playback), inputs, commands and status from frames (for the host runtime and replay), and the
controller's frames from outputs. It follows the generated C glue rule for rule: values
are coded with the DBC's scale and offset by cantools; the controller saturates what it sends
to each signal's [min, max]; received values are never clamped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import cantools

from . import ak_mit
from .dbc import raw_limits, signal_range
from .model import BindingModel, DriveBind

Frame = tuple[int, bytes]

# Fault bits of the status message (the C glue's CARRY_ASSIST_CAN_FAULT_*, by position).
FAULT_BITS = ("STEP_FAULT", "OVERRUN", "TRANSPORT", "BAD_FRAME", "PARAM_REFUSED", "SHUTDOWN")
FAULT_MASK = 0xFF  # the status carries the low 8 bits
HEARTBEAT_OPERATIONAL, HEARTBEAT_STOPPED = 5, 4
# Result codes of a parameter acknowledge: the setter's, and the runtime's refusal of a parameter
# that is not `live` while torque is enabled.
PARAM_OK, PARAM_EUNKNOWN, PARAM_ERANGE, PARAM_ELOCKED = 0, -1, -2, -3

# What a frame is, seen from the controller (the C glue's rx events in capitals).
INPUT, ENABLE, SYNC, PARAM = "input", "enable", "sync", "param"
UNKNOWN_ID, BAD_LEN = "unknown_id", "bad_len"
COMMAND, STATUS, HEARTBEAT, PARAM_ACK, AK_SPECIAL = "command", "status", "heartbeat", "param_ack", "ak_special"
OWN_KINDS = (COMMAND, STATUS, HEARTBEAT, PARAM_ACK, AK_SPECIAL)


@dataclass
class CanStatus:
    gait_state: int = 0
    fault_bits: int = 0
    tick: int = 0
    # the outputs the binding reports in the status (`status.outputs`), by name; one left out is
    # sent as 0. Decoded: the physical values the frame carries.
    outputs: dict[str, float] = field(default_factory=dict)


@dataclass
class DecodedFrame:
    """One frame as the controller reads it. `inputs` holds scalar inputs by name and array
    inputs as {element: value} for the elements the frame's page carries, in spec units."""

    kind: str
    message: str | None = None
    page: int | None = None
    signals: dict[str, float] = field(default_factory=dict)  # DBC physical values
    inputs: dict[str, float | dict[int, float]] = field(default_factory=dict)
    torques: dict[str, float] = field(default_factory=dict)  # commands: drive -> Nm
    param_index: int | None = None
    param_value: float | None = None
    param_result: int | None = None
    status: CanStatus | None = None

    @property
    def own(self) -> bool:
        """A frame the controller itself sends (the C glue ignores it as _OWN)."""
        return self.kind in OWN_KINDS


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def raw_code(sig: Any, x: float) -> int | float:
    """The raw value of physical x as the cantools C encoders (--use-round) compute it:
    round((x - offset) / scale), halves away from zero (C round(), not Python's round)."""
    if sig.is_float:
        return float(x)
    r = float((x - sig.offset) / sig.scale)
    a = abs(r)
    f = math.floor(a)
    if a - f >= 0.5:
        f += 1
    return -f if r < 0 else f


class CanBinding(BindingModel):
    """A checked CAN binding with its frame codec (see the module docstring)."""

    # ------------------------------------------------------------ helpers

    def _encode(self, msg: Any, values: dict[str, float], saturate_to_dbc: bool, page: int | None = None) -> bytes:
        """Code a message; every value is first saturated to the signal's DBC range (what the
        controller sends) or only to what its bits can code (sensor frames, which playback may
        send out of range on purpose)."""
        full: dict[str, float] = {}
        for sig in msg.signals:
            if sig.multiplexer_ids and page not in sig.multiplexer_ids:
                continue  # a signal of another page
            if sig.is_multiplexer:
                full[sig.name] = int(page if page is not None else 0)
                continue
            x = float(values.get(sig.name, 0.0))
            if math.isnan(x):
                raise ValueError(f"{msg.name}.{sig.name}: NaN cannot be coded in a CAN signal")
            lo, hi = signal_range(sig) if saturate_to_dbc else raw_limits(sig)
            full[sig.name] = raw_code(sig, _clamp(x, lo, hi))
        return bytes(msg.encode(full, scaling=False, strict=False, padding=False))

    def _due(self, msg: Any, tick: int) -> bool:
        return tick % self.cycle_ticks(msg) == 0

    def _drive(self, drive: str) -> DriveBind:
        for d in self.drives:
            if d.name == drive:
                return d
        raise KeyError(f"no drive '{drive}' (drives: {', '.join(d.name for d in self.drives)})")

    # ------------------------------------------------------------ sensors (playback)

    def encode_inputs(self, values: dict[str, float | list[float]], tick: int) -> list[Frame]:
        """The sensor frames due at `tick` (each message by its cycle time), pages in order.
        An input missing from `values` is not sent (its stream stops); values are in spec
        units, converted and coded by the DBC, not clamped to the DBC range (only to what
        the signal's bits can code)."""
        frames: list[Frame] = []
        for msg in self.input_messages():
            if not self._due(msg, tick):
                continue
            binds = [b for b in self.inputs.values() if b.message.name == msg.name]
            for page in self.pages(msg):
                sigs: dict[str, float] = {}
                complete = True
                for b in binds:
                    for k, (sname, p) in enumerate(zip(b.signals, b.pages, strict=True)):
                        if p != page:
                            continue
                        if b.input.name not in values:
                            complete = False
                            continue
                        v = values[b.input.name]
                        x = float(v[k]) if isinstance(v, (list, tuple)) else float(v)
                        sigs[sname] = (1.0 if x else 0.0) if b.is_bool else x / b.factor
                if not complete or not sigs:
                    continue
                frames.append((int(msg.frame_id), self._encode(msg, sigs, saturate_to_dbc=False, page=page)))
        return frames

    def encode_sync(self) -> Frame:
        return int(self.sync.frame_id), bytes(self.sync.length)

    def encode_enable(self, on: bool) -> Frame:
        """The frame of the (first) bool input, such as the operator's enable."""
        for b in self.inputs.values():
            if b.is_bool:
                return int(b.message.frame_id), self._encode(b.message, {b.signals[0]: 1.0 if on else 0.0}, False)
        raise KeyError("the binding has no bool input")

    def encode_drive_reply(self, drive: str, velocity: float, position: float = 0.0) -> Frame:
        """A drive's reply as the drive sends it: `velocity` in the spec unit of the input bound
        to it, `position` in the DBC unit of the drive's position signal (deg own, rad AK)."""
        d = self._drive(drive)
        if d.reply is None:
            raise KeyError(f"drive '{drive}' has no reply message")
        page = d.motor_id if d.reply.is_multiplexed() else None
        sigs: dict[str, float] = {}
        for b in self.inputs.values():
            if b.message.name == d.reply.name and b.pages[0] == page:
                sigs[b.signals[0]] = velocity / b.factor
        if d.position is not None:
            sigs[d.position] = position
        return int(d.reply.frame_id), self._encode(d.reply, sigs, saturate_to_dbc=False, page=page)

    # ------------------------------------------------------------ the controller's frames

    def encode_outputs(self, outputs: dict[str, float], status: CanStatus) -> list[Frame]:
        """The frames the controller sends after the step of tick `status.tick`: each drive's
        command (torque saturated to the drive's range; NaN or a missing output sends 0),
        then status and heartbeat when due by their cycle times."""
        frames = [self._command(d, outputs.get(d.output.name, 0.0), status.tick) for d in self.drives]
        if self._due(self.status.message, status.tick):
            frames.append(self._status(status))
        if self._due(self.heartbeat.message, status.tick):
            frames.append(self._heartbeat(status, HEARTBEAT_OPERATIONAL))
        return frames

    def encode_safe(self, status: CanStatus) -> list[Frame]:
        """Zero-torque commands, the status with its fault bits and a 'stopped' heartbeat."""
        return [*(self._command(d, 0.0, status.tick) for d in self.drives), self._status(status),
                self._heartbeat(status, HEARTBEAT_STOPPED)]

    def _command(self, d: DriveBind, torque: float, tick: int) -> Frame:
        t = 0.0 if math.isnan(torque) else torque
        lo, hi = d.torque_range()
        t = _clamp(t, lo, hi)
        if d.protocol == "ak_mit":
            values = {"P_des": 0.0, "V_des": 0.0, "Kp": 0.0, "Kd": 0.0, "T_ff": t}
        else:
            values = {d.torque: t}
            if d.counter is not None:
                values[d.counter] = float(tick & 0xFF)
        return int(d.command.frame_id), self._encode(d.command, values, saturate_to_dbc=True)

    def _status(self, st: CanStatus) -> Frame:
        s = self.status.signals
        values = {s["gait_state"]: float(st.gait_state), s["fault_bits"]: float(st.fault_bits & FAULT_MASK),
                  s["tick"]: float(st.tick & 0xFFFF), s["spec_hash"]: float(self.spec_hash32)}
        for name, sig in self.status.outputs.items():  # saturated to the signal's range; NaN sends 0, as the glue
            x = float(st.outputs.get(name, 0.0))
            values[sig] = 0.0 if math.isnan(x) else x
        return int(self.status.message.frame_id), self._encode(self.status.message, values, saturate_to_dbc=True)

    def _heartbeat(self, st: CanStatus, state: int) -> Frame:
        s = self.heartbeat.signals
        values = {s["state"]: float(state), s["tick"]: float(st.tick & 0xFFFFFFFF)}
        return int(self.heartbeat.message.frame_id), self._encode(self.heartbeat.message, values, saturate_to_dbc=True)

    def drive_start_frames(self) -> list[Frame]:
        """AK enter-motor-mode frames (none for drives on the own protocol)."""
        return [(int(d.command.frame_id), ak_mit.ENTER) for d in self.drives if d.protocol == "ak_mit"]

    def drive_stop_frames(self) -> list[Frame]:
        """AK exit-motor-mode frames (none for drives on the own protocol)."""
        return [(int(d.command.frame_id), ak_mit.EXIT) for d in self.drives if d.protocol == "ak_mit"]

    def drive_zero_frames(self) -> list[Frame]:
        """AK set-zero-position frames."""
        return [(int(d.command.frame_id), ak_mit.ZERO) for d in self.drives if d.protocol == "ak_mit"]

    # ------------------------------------------------------------ parameters

    def param_index(self, name_or_index: str | int) -> int:
        if isinstance(name_or_index, int):
            return name_or_index
        for p in self.spec.params:
            if p.name == name_or_index:
                return p.index
        raise KeyError(f"no parameter '{name_or_index}'")

    def encode_param_set(self, name_or_index: str | int, value: float | str) -> Frame:
        """A parameter-set request: by name or index; an enum by member name or index."""
        index = self.param_index(name_or_index)
        if isinstance(value, str):
            p = self.spec.params[index]
            value = float(p.members.index(value))
        s = self.param_set.signals
        msg = self.param_set.message
        return int(msg.frame_id), bytes(msg.encode({s["index"]: index, s["value"]: float(value)}, strict=False))

    def decode_param_set(self, data: bytes) -> tuple[int, float]:
        d = self.param_set.message.decode(data, decode_choices=False)
        s = self.param_set.signals
        return int(d[s["index"]]), float(d[s["value"]])

    def encode_param_ack(self, index: int, result: int, value: float) -> Frame:
        s = self.param_ack.signals
        msg = self.param_ack.message
        return int(msg.frame_id), bytes(msg.encode({s["index"]: index, s["result"]: result, s["value"]: float(value)}, strict=False))

    def decode_param_ack(self, data: bytes) -> tuple[int, int, float]:
        """(index, result code, value in effect)."""
        d = self.param_ack.message.decode(data, decode_choices=False)
        s = self.param_ack.signals
        return int(d[s["index"]]), int(d[s["result"]]), float(d[s["value"]])

    # ------------------------------------------------------------ decoding

    def decode_commands(self, frame_id: int, data: bytes) -> dict[str, float]:
        """The torque (Nm, as quantised on the bus) of each drive commanded by this frame."""
        out: dict[str, float] = {}
        for d in self.drives:
            if d.command.frame_id == frame_id and len(data) == d.command.length and data not in (ak_mit.ENTER, ak_mit.EXIT, ak_mit.ZERO):
                out[d.name] = float(d.command.decode(data, decode_choices=False)[d.torque])
        return out

    def decode_frame(self, frame_id: int, data: bytes) -> DecodedFrame:
        """Classify and decode one (classic, 11-bit) frame as the controller's glue does."""
        data = bytes(data)
        if frame_id == self.sync.frame_id:
            return DecodedFrame(SYNC if len(data) == self.sync.length else BAD_LEN, self.sync.name)
        for msg in self.input_messages():
            if msg.frame_id == frame_id:
                return self._decode_input(msg, data)
        if frame_id == self.param_set.message.frame_id:
            if len(data) != self.param_set.message.length:
                return DecodedFrame(BAD_LEN, self.param_set.message.name)
            index, value = self.decode_param_set(data)
            return DecodedFrame(PARAM, self.param_set.message.name, param_index=index, param_value=value)
        return self._decode_own(frame_id, data)

    def _decode_input(self, msg: Any, data: bytes) -> DecodedFrame:
        if len(data) != msg.length:
            return DecodedFrame(BAD_LEN, msg.name)
        # An AK reply of another motor is not ours; a sensor page we do not know is malformed.
        ak = any(d.reply is not None and d.reply.name == msg.name and d.motor_id is not None for d in self.drives)
        try:
            decoded = msg.decode(data, decode_choices=False, scaling=True, allow_truncated=False)
        except cantools.database.errors.DecodeError:  # a multiplexer value the DBC does not know
            return DecodedFrame(UNKNOWN_ID if ak else BAD_LEN, msg.name)
        signals = {k: float(v) for k, v in decoded.items()}
        page: int | None = None
        if msg.is_multiplexed():
            mux = next(s for s in msg.signals if s.is_multiplexer)
            page = int(signals[mux.name])
            if page not in self.pages(msg):
                return DecodedFrame(UNKNOWN_ID if ak else BAD_LEN, msg.name, page, signals)
        inputs: dict[str, float | dict[int, float]] = {}
        kind = INPUT
        for b in self.inputs.values():
            if b.message.name != msg.name:
                continue
            elems = {k: signals[s] * b.factor for k, (s, p) in enumerate(zip(b.signals, b.pages, strict=True)) if p == page}
            if not elems:
                continue
            if b.input.size is None:
                inputs[b.input.name] = elems[0]
            else:
                inputs[b.input.name] = elems
            if b.is_bool:
                kind = ENABLE
        return DecodedFrame(kind, msg.name, page, signals, inputs)

    def _decode_own(self, frame_id: int, data: bytes) -> DecodedFrame:
        for d in self.drives:
            if d.command.frame_id == frame_id:
                if data in (ak_mit.ENTER, ak_mit.EXIT, ak_mit.ZERO) and d.protocol == "ak_mit":
                    return DecodedFrame(AK_SPECIAL, d.command.name)
                if len(data) != d.command.length:
                    return DecodedFrame(BAD_LEN, d.command.name)
                return DecodedFrame(COMMAND, d.command.name, torques=self.decode_commands(frame_id, data))
        st = self.status.message
        if frame_id == st.frame_id:
            if len(data) != st.length:
                return DecodedFrame(BAD_LEN, st.name)
            v = st.decode(data, decode_choices=False)
            s = self.status.signals
            outs = {name: float(v[sig]) for name, sig in self.status.outputs.items()}
            return DecodedFrame(STATUS, st.name, signals={k: float(x) for k, x in v.items()},
                                status=CanStatus(int(v[s["gait_state"]]), int(v[s["fault_bits"]]), int(v[s["tick"]]), outs))
        hb = self.heartbeat.message
        if frame_id == hb.frame_id:
            if len(data) != hb.length:
                return DecodedFrame(BAD_LEN, hb.name)
            return DecodedFrame(HEARTBEAT, hb.name, signals={k: float(x) for k, x in hb.decode(data, decode_choices=False).items()})
        ack = self.param_ack.message
        if frame_id == ack.frame_id:
            if len(data) != ack.length:
                return DecodedFrame(BAD_LEN, ack.name)
            index, result, value = self.decode_param_ack(data)
            return DecodedFrame(PARAM_ACK, ack.name, param_index=index, param_value=value, param_result=result)
        return DecodedFrame(UNKNOWN_ID)
