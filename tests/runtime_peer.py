"""A python-can peer that drives gaitspec-rt in SYNC mode tick by tick, and the reference model
fed the very values the runtime decodes, for the runtime tests.

`RtPeer.tick(frames)` sends the frames, then the SYNC, and collects what the runtime sends
for that tick (parameter acks, commands, status, heartbeat when due). `ModelPeer` keeps the
latest value and arrival tick of each input as the SYNC timing rule stamps them, and steps the
Python model with the same ages."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can

from gaitspec import ir
from gaitspec.can import CanBinding, CanStatus
from gaitspec.cli import main as gaitspec_main
from gaitspec.sim.traces.runner import load_model

from .runtime_procs import Proc

U32_MAX = 4294967295
FAULT = {"STEP_FAULT": 0x01, "OVERRUN": 0x02, "TRANSPORT": 0x04, "BAD_FRAME": 0x08, "PARAM_REFUSED": 0x10, "SHUTDOWN": 0x20}


@dataclass
class TickFrames:
    torques: dict[str, float] = field(default_factory=dict)
    status: CanStatus | None = None
    heartbeat: int | None = None  # the heartbeat's state, when one came
    acks: list[tuple[int, int, float]] = field(default_factory=list)


def build_rt(out: Path, spec: Path, binding: Path) -> Path:
    """`gaitspec build` into out; the binary."""
    assert gaitspec_main(["build", str(spec), "--can", str(binding), "-o", str(out)]) == 0
    return out / "gaitspec-rt"


def socketcand_bus(port: int) -> can.BusABC:
    return can.Bus(interface="socketcand", host="127.0.0.1", port=port, channel="can0")


class RtPeer:
    def __init__(self, binary: Path, binding: CanBinding, log: Path | None = None, extra: list[str] | None = None) -> None:
        argv = [str(binary), "--tick", "sync", "--listen", "127.0.0.1:0", *(extra or [])]
        if log is not None:
            argv += ["--log", str(log)]
        self.proc = Proc(argv)
        self.b = binding
        self.bus = socketcand_bus(self.proc.port)
        self.k = 0
        hb = binding.heartbeat
        self.hb_ticks = binding.cycle_ticks(hb.message) if hb is not None else 0
        self.status_ticks = binding.cycle_ticks(binding.status.message)

    def send(self, frames: list[tuple[int, bytes]]) -> None:
        for fid, data in frames:
            self.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=fid > 0x7FF))

    def recv_frames(self, until: Any, timeout: float = 5.0) -> list[can.Message]:
        got: list[can.Message] = []
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.bus.recv(0.05)
            if m is None:
                continue
            got.append(m)
            if until(got):
                return got
        raise AssertionError(f"tick {self.k}: the runtime's frames did not come: {got}")

    def decode(self, msgs: list[can.Message]) -> TickFrames:
        out = TickFrames()
        for m in msgs:
            d = self.b.decode_frame(m.arbitration_id, bytes(m.data))
            if d.kind == "command":
                out.torques.update(self.b.decode_commands(m.arbitration_id, bytes(m.data)))
            elif d.kind == "status":
                out.status = d.status
            elif d.kind == "heartbeat":
                out.heartbeat = int(d.signals[self.b.heartbeat.signals["state"]])
            elif d.kind == "param_ack":
                out.acks.append(self.b.decode_param_ack(bytes(m.data)))
        return out

    def tick(self, frames: list[tuple[int, bytes]]) -> TickFrames:
        """Frames, then the SYNC of tick k; what the runtime sent for tick k."""
        self.send([*frames, self.b.encode_sync()])
        k = self.k
        hb_due = self.hb_ticks > 0 and k % self.hb_ticks == 0
        st_due = k % self.status_ticks == 0

        def done(got: list[can.Message]) -> bool:
            t = self.decode(got)
            return (len(t.torques) == len(self.b.drives) and (not st_due or (t.status is not None and t.status.tick == k & 0xFFFF))
                    and (not hb_due or t.heartbeat is not None))

        t = self.decode(self.recv_frames(done))
        self.k += 1
        return t

    def close(self) -> tuple[int, str, str]:
        """SIGTERM while still connected (a disconnect first would be a transport fault)."""
        try:
            return self.proc.stop()
        finally:
            self.bus.shutdown()


class ModelPeer:
    """The reference model, stepped on the inputs decoded from the frames sent to the runtime."""

    def __init__(self, spec: ir.Spec, binding: CanBinding) -> None:
        self.spec = spec
        self.b = binding
        self.ctl = load_model(spec).Controller()
        self.values: dict[str, Any] = {i.name: ([0.0] * i.size if i.size else 0.0) for i in spec.inputs}
        self.page_tick: dict[tuple[str, int | None], int] = {}
        self.period_ms = 1000.0 / spec.rate_hz

    def saw(self, frames: list[tuple[int, bytes]], k: int) -> None:
        for fid, data in frames:
            d = self.b.decode_frame(fid, data)
            if d.kind not in ("input", "enable"):
                continue
            for name, v in d.inputs.items():
                if isinstance(v, dict):
                    for e, x in v.items():
                        self.values[name][e] = x
                else:
                    self.values[name] = v
                self.page_tick[(name, d.page)] = k

    def step(self, k: int) -> tuple[dict[str, Any], dict[str, str]]:
        inputs: dict[str, Any] = {}
        for i in self.spec.inputs:
            pages = self.b.inputs[i.name].pages
            ticks = [self.page_tick.get((i.name, p)) for p in dict.fromkeys(pages)]
            if any(t is None for t in ticks):
                age = U32_MAX
            else:
                oldest = min(t for t in ticks if t is not None)
                age = round((k - oldest) * self.period_ms * 1000) // 1000
            inputs[i.name] = self.values[i.name]
            inputs[f"{i.name}_age_ms"] = age
        return self.ctl.step(inputs)

    def commands(self, outputs: dict[str, Any]) -> dict[str, float]:
        """The model's torques as the command frames carry them (DBC quantisation)."""
        got: dict[str, float] = {}
        outs = {o.name: float(outputs[o.name]) for o in self.spec.outputs}
        for fid, data in self.b.encode_outputs(outs, CanStatus()):
            got.update(self.b.decode_commands(fid, data))
        return got


def walk(k: int, enable: bool = True, emg: bool = True, rate_hz: float = 100.0) -> dict[str, Any]:
    """A scripted walk: each foot loaded 60 % of a 1 s stride, half a stride apart."""
    load = 400.0
    stride = int(rate_hz)
    left = (k % stride) < 0.6 * stride
    right = ((k + stride // 2) % stride) < 0.6 * stride
    v: dict[str, Any] = {
        "fsr_l": [load if left else 0.0] * 8,
        "fsr_r": [load if right else 0.0] * 8,
        "hip_vel_l": 0.0,
        "hip_vel_r": 0.0,
        "enable": 1.0 if enable else 0.0,
    }
    if emg:
        v["emg"] = 0.5
    return v


def gait_index(binding: CanBinding, name: str) -> int:
    return next(s.index for s in binding.status_machine.states if s.name == name)


def run_compared(s: RtPeer, model: ModelPeer, values_of: Any, ticks: range, extra: Any = None) -> list[Any]:
    """Step runtime and model over ticks; every command and gait state must be equal."""
    rows = []
    for k in ticks:
        frames = s.b.encode_inputs(values_of(k), k)
        if extra is not None:
            frames += extra(k)
        model.saw(frames, k)
        t = s.tick(frames)
        outs, states = model.step(k)
        assert t.torques == model.commands(outs), f"tick {k}: runtime {t.torques}, model {model.commands(outs)}"
        if k % s.status_ticks == 0:  # the status comes at its own cycle time
            assert t.status is not None and t.status.gait_state == gait_index(s.b, states[s.b.status_machine.name]), k
        rows.append((k, t, outs, states))
    return rows
