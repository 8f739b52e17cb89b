"""The fault matrix (tests/fault_matrix.py), every row against both runtimes: gaitspec-rt in SYNC
mode over socketcand (timer mode for the overrun) and the lab host runtime (the supervisor and
the compiled C step) on python-can's virtual bus in SYNC mode (timer mode for the overrun, a
subprocess for SIGTERM).

One runtime process (one host runtime) serves every row in turn: each row starts from a reset
(the enable released until the gait is disabled with no fault bit, the framework the row needs
set while disabled, then a walk with torque), injects its fault mid-walk, measures the reaction
time in ticks, asserts it within the row's bound, and checks the recovery. Every tick of a
shared runtime is also stepped by the Python reference model on the frames sent: while no
supervisor fault (wrong frame, overrun, transport) is latched, every command equals the
model's; while one is, every command is zero torque.

The last test checks docs/robustness.md's table against the rows and the measured SYNC ticks;
`GAITSPEC_WRITE_DOCS=1 python -m pytest tests/test_fault_matrix.py` rewrites it from the run.
"""

from __future__ import annotations

import itertools
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import pytest

from gaitspec import ir
from gaitspec.can import CanBinding, CanStatus, load_can_binding
from gaitspec.frontend import load_spec
from gaitspec.semantics import ms_to_ticks
from gaitspec.sim.can.bus import open_bus
from gaitspec.sim.can.host_runtime import HostOptions, HostRuntime
from gaitspec.sim.can.recorder import Recorder
from gaitspec.sim.can.steppers import CStepper
from gaitspec.sim.can.supervisor import Supervisor, fault_bits

from . import fault_matrix as fm
from .conftest import ROOT
from .runtime_peer import FAULT, ModelPeer, RtPeer, TickFrames, build_rt, gait_index, socketcand_bus, walk
from .runtime_procs import Proc

SPEC = ROOT / "spec" / "carry_assist.yaml"
BINDINGS = {"own": ROOT / "spec" / "bindings" / "can_carry_assist.yaml",  # own drive frames (the default)
            "ak": ROOT / "spec" / "bindings" / "can_carry_assist_ak.yaml"}  # both hips AK80-9 in MIT mode
BINDING = BINDINGS["own"]
DOC = ROOT / "docs" / "robustness.md"
LATCHING = FAULT["OVERRUN"] | FAULT["TRANSPORT"] | FAULT["BAD_FRAME"]  # the supervisor's own faults
ZERO = {"left": 0.0, "right": 0.0}  # zero torque in the own drive frames (the timed rows use them)
RESULTS: dict[tuple[str, str], fm.Measured] = {}  # (runtime, row) -> measured, filled as the rows run
_channels = itertools.count()
STRIDE = 100  # ticks of one stride of the scripted walk (runtime_peer.walk at 100 Hz)

Frame = tuple[int, bytes]


def mask(names: tuple[str, ...]) -> int:
    return sum(FAULT[n] for n in names)


def values(k: int, enable: bool = True) -> dict[str, Any]:
    """The scripted walk of runtime_peer with hip velocities that walk too: each hip a 150 deg/s
    sine per 1 s stride, half a stride apart (the actuators-velocity framework steps on them)."""
    v = walk(k, enable=enable)
    phase = 2.0 * math.pi * (k % 100) / 100.0
    v["hip_vel_l"] = 150.0 * math.sin(phase)
    v["hip_vel_r"] = 150.0 * math.sin(phase + math.pi)
    return v


# ---------------------------------------------------------------- the host runtime as a peer sees it


class FlakyBus(can.BusABC):
    """A python-can bus whose sends fail while `down` is set: how a lost adapter shows to the
    host runtime (python-can raises on send)."""

    def __init__(self, inner: can.BusABC) -> None:
        super().__init__(channel="flaky")
        self.inner = inner
        self.down = False  # sends fail
        self.recv_down = False  # receives fail

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.down:
            raise can.CanOperationError("the adapter is gone")
        self.inner.send(msg, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self.recv_down:
            raise can.CanOperationError("the adapter is gone")
        return self.inner._recv_internal(timeout)  # type: ignore[no-any-return]

    def shutdown(self) -> None:
        self.inner.shutdown()
        super().shutdown()


class HostPeer(RtPeer):
    """The lab host runtime (HostRuntime, compiled C step) in a thread on a virtual bus, driven as
    RtPeer drives gaitspec-rt: frames, then the SYNC, then what it sent for that tick."""

    def __init__(self, spec: ir.Spec, binding: CanBinding, tick: str = "sync", stepper: Any = None) -> None:
        channel = f"fault-matrix-{next(_channels)}"
        self.flaky = FlakyBus(open_bus("virtual", channel))
        self.bus = open_bus("virtual", channel)
        self.b = binding
        self.k = 0
        self.hb_ticks = binding.cycle_ticks(binding.heartbeat.message) if binding.heartbeat is not None else 0
        self.status_ticks = binding.cycle_ticks(binding.status.message)
        self.stop_event = threading.Event()
        self.host = HostRuntime(spec, binding, self.flaky, Recorder(None),
                                HostOptions(tick=tick, should_stop=self.stop_event.is_set), stepper or CStepper(spec))
        self.thread = threading.Thread(target=self.host.run, daemon=True)
        self.thread.start()

    def close(self) -> tuple[int, str, str]:
        self.stop_event.set()
        self.thread.join(10)
        self.flaky.shutdown()
        self.bus.shutdown()
        return 0, "\n".join(self.host.result.lines()), ""


# ---------------------------------------------------------------- one runtime, its model, the rows' steps


@dataclass
class Tick:
    k: int
    torques: dict[str, float]
    bits: int
    state: str
    acks: list[tuple[int, int, float]]
    zero: dict[str, float]  # zero torque as the bus carries it (an AK drive's code nearest 0)
    sources: dict[str, float]  # the outputs the status reports (source_l, source_r), as decoded from it

    @property
    def safe(self) -> bool:
        return self.torques == self.zero


class Runner:
    """A runtime (either kind) and the reference model fed the same frames."""

    def __init__(self, kind: str, peer: RtPeer, spec: ir.Spec, binding: CanBinding, make: Callable[[], Runner]) -> None:
        self.kind, self.peer, self.spec, self.b = kind, peer, spec, binding
        self.make = make  # a fresh runtime of the same kind and binding
        self.zero = {k: v for fid, data in binding.encode_safe(CanStatus()) for k, v in
                     binding.decode_commands(fid, data).items()}
        self.model = ModelPeer(spec, binding)
        self.framework = "foot_sensors"
        self.states = [s.name for s in binding.status_machine.states]
        assert self.peer.status_ticks == 1  # a status every tick: each tick's bits are seen

    def frames(self, v: dict[str, Any] | None = None, enable: bool = True) -> list[Frame]:
        k = self.peer.k
        return self.b.encode_inputs(values(k, enable) if v is None else v, k)

    def id_of(self, inp: str) -> int:
        return int(self.b.inputs[inp].message.frame_id)

    def tick(self, frames: list[Frame], params: dict[str, Any] | None = None) -> Tick:
        k = self.peer.k
        self.model.saw(frames, k)
        t = self.peer.tick(frames)
        for name, value in (params or {}).items():  # applied before the step of this tick, when acked OK
            if any(a[0] == self.b.param_index(name) and a[1] == 0 for a in t.acks):
                self.model.ctl.params.set(name, value)
        outs, states = self.model.step(k)
        return self.check(k, t, outs, states)

    def check(self, k: int, t: TickFrames, outs: dict[str, Any], states: dict[str, str]) -> Tick:
        assert t.status is not None and t.status.tick == k & 0xFFFF, k
        bits = int(t.status.fault_bits)
        state = self.states[int(t.status.gait_state)]
        if bits & LATCHING:
            assert t.torques == self.zero, f"{self.kind} tick {k}: a latched fault {bits:#x} with torque {t.torques}"
        else:
            assert t.torques == self.model.commands(outs), f"{self.kind} tick {k}: {t.torques} vs the model"
        assert state == states["gait"], f"{self.kind} tick {k}: gait {state}, the model {states['gait']}"
        assert t.status.outputs == self.reported(outs), f"{self.kind} tick {k}: status {t.status.outputs} vs the model"
        return Tick(k, t.torques, bits, state, t.acks, self.zero, t.status.outputs)

    def reported(self, outs: dict[str, Any]) -> dict[str, float]:
        """The model's outputs the status reports, as the status frame codes them (whatever the
        supervisor does to the commands, the status says what the step decided)."""
        frame = self.b.encode_safe(CanStatus(outputs={n: float(outs[n]) for n in self.b.status.outputs}))[-2]
        status = self.b.decode_frame(*frame).status
        assert status is not None
        return status.outputs

    def unheard(self, frames: list[Frame]) -> None:
        """A tick whose frames the runtime cannot send (its transport is down): no reply awaited."""
        k = self.peer.k
        assert isinstance(self.peer, HostPeer)
        ran = self.peer.host.result.ticks
        self.model.saw(frames, k)
        self.peer.send([*frames, self.b.encode_sync()])
        end = time.monotonic() + 5
        while self.peer.host.result.ticks == ran and time.monotonic() < end:
            time.sleep(0.001)
        assert self.peer.host.result.ticks == ran + 1, "the host runtime did not run the tick"
        self.peer.k += 1
        self.model.step(k)

    def walk(self, n: int, transform: Callable[[int, list[Frame]], list[Frame]] | None = None,
             v: Callable[[int], dict[str, Any]] | None = None) -> list[Tick]:
        out = []
        for j in range(n):
            fr = self.frames(v(self.peer.k) if v is not None else None)
            out.append(self.tick(transform(j, fr) if transform is not None else fr))
        return out

    def reset(self, framework: str = "foot_sensors") -> None:
        """Release the enable until disabled with no fault bit, set the framework, walk with torque."""
        for j in range(60):
            t = self.tick(self.frames(enable=False))
            if j >= 2 and t.bits == 0 and t.state == "disabled":
                break
        else:
            raise AssertionError(f"{self.kind}: releasing the enable did not clear {t.bits:#x} ({t.state})")
        if framework != self.framework:
            t = self.tick([*self.frames(enable=False), self.b.encode_param_set("framework", framework)],
                          params={"framework": framework})
            assert [a[:2] for a in t.acks] == [(self.b.param_index("framework"), 0)], t.acks
            self.framework = framework
        for _ in range(60):
            t = self.tick(self.frames())
            if t.bits == 0 and not t.safe:
                break
        else:
            raise AssertionError(f"{self.kind}: no torque after a new enable ({t.bits:#x}, {t.state})")
        for t in self.walk(5):
            assert t.bits == 0
        # a leg a previous row left on the hip encoders returns to its insole (auto: once the insole
        # has moved again, which a stuck one may do only a stride later, and then after return_ms)
        for _ in range(3 * fm.terms_ticks(("param:return_ms",), self.spec) if self.b.status.outputs else 0):
            if not any(t.sources.values()):
                break
            t = self.tick(self.frames())
        assert not any(t.sources.values()), f"{self.kind}: a leg still on its fallback source: {t.sources}"


def reaction(ticks: list[Tick], k0: int, bits: int, state: str | None) -> int:
    """Ticks from k0 to the first tick with zero torque, the bits and (when given) the gait state."""
    hit = next((t for t in ticks if t.bits & bits == bits and t.safe and (state is None or t.state == state)), None)
    assert hit is not None, f"no reaction: {[(t.k, t.bits, t.state, t.torques) for t in ticks]}"
    after = [t for t in ticks if t.k >= hit.k]
    assert all(t.safe and t.bits & bits == bits for t in after), "the reaction did not hold"
    return hit.k - k0


def sync_measured(r: Runner, n: int) -> fm.Measured:
    return fm.Measured(n, n * 1000.0 / r.spec.rate_hz)


def no_fault(ticks: list[Tick]) -> fm.Measured:
    assert all(t.bits == 0 for t in ticks), [(t.k, t.bits) for t in ticks if t.bits]
    assert any(not t.safe for t in ticks)  # it kept assisting
    return fm.Measured(None, note="no fault, torque as the model")


def hold_then_recover(r: Runner, row: fm.Row, ticks: int = 10) -> None:
    """The stream is good again but the enable stays held: still the safe state; then the release."""
    for t in r.walk(ticks):
        assert t.safe and t.bits & mask(row.bits) == mask(row.bits), (t.k, t.bits, t.torques)
    r.reset(row.framework)


# ---------------------------------------------------------------- the scenarios


def drop_frames(r: Runner, inp: str, page: int | None) -> Callable[[int, list[Frame]], list[Frame]]:
    fid = r.id_of(inp)
    return lambda j, fr: [f for f in fr if not (f[0] == fid and (page is None or f[1][0] == page))]


def due_tick(r: Runner, inp: str) -> None:
    """Walk on to a tick when the input's frame is due, so the stop starts at the same phase of its cycle."""
    cycle = r.b.cycle_ticks(r.b.inputs[inp].message)
    while r.peer.k % cycle:
        r.tick(r.frames())


def run_stop(r: Runner, row: fm.Row) -> fm.Measured:
    bound = fm.bound_ticks(row, r.spec)
    due_tick(r, row.how["input"])
    k0 = r.peer.k
    drops = [drop_frames(r, inp, row.how["page"]) for inp in row.how.get("inputs", (row.how["input"],))]

    def dropped(j: int, fr: list[Frame]) -> list[Frame]:
        for d in drops:
            fr = d(j, fr)
        return fr

    ticks = r.walk(row.how.get("ticks", bound + 6), dropped)
    if not row.bits:
        return no_fault(ticks)
    n = reaction(ticks, k0, mask(row.bits), "fault")
    assert n <= bound
    assert all(not any(t.sources.values()) for t in ticks), "a leg fell back on a source that is not valid"
    hold_then_recover(r, row)
    return sync_measured(r, n)


def run_late(r: Runner, row: fm.Row) -> fm.Measured:
    fid, d = r.id_of(row.how["input"]), row.how["delay"]
    queue: deque[list[Frame]] = deque()

    def delayed(j: int, fr: list[Frame]) -> list[Frame]:
        queue.append([f for f in fr if f[0] == fid])
        return [f for f in fr if f[0] != fid] + (queue.popleft() if len(queue) > d else [])

    k0 = r.peer.k
    ticks = r.walk(20, delayed)
    flush = [f for q in queue for f in q]
    ticks.append(r.tick([*flush, *r.frames()]))  # the late frames, then the tick's own: the stream is whole again
    if not row.bits:
        return no_fault(ticks)
    n = reaction(ticks, k0, mask(row.bits), "fault")
    assert n <= fm.bound_ticks(row, r.spec)
    hold_then_recover(r, row)
    return sync_measured(r, n)


def run_duplicate(r: Runner, row: fm.Row) -> fm.Measured:
    return no_fault(r.walk(20, lambda j, fr: [f for f in fr for _ in (0, 1)]))


def run_reorder_tick(r: Runner, row: fm.Row) -> fm.Measured:
    return no_fault(r.walk(20, lambda j, fr: list(reversed(fr))))


def run_reorder_ticks(r: Runner, row: fm.Row) -> fm.Measured:
    fid = r.id_of(row.how["input"])
    held: list[Frame] = []

    def swap(j: int, fr: list[Frame]) -> list[Frame]:
        mine, rest = [f for f in fr if f[0] == fid], [f for f in fr if f[0] != fid]
        if j % 2 == 0:
            held[:] = mine
            return rest
        return rest + mine + held  # tick k+1's frames, then tick k's: the older value arrives last

    return no_fault(r.walk(20, swap))


def run_extra_frame(r: Runner, row: fm.Row) -> fm.Measured:
    inp, data = row.how["frame"]
    if not row.bits:  # a frame that is not ours: every tick, and nothing changes
        return no_fault(r.walk(20, lambda j, fr: [*fr, (r.id_of(inp), data)]))
    k0 = r.peer.k
    ticks = [r.tick([*r.frames(), (r.id_of(inp), data)])]
    ticks += r.walk(3)
    n = reaction(ticks, k0, mask(row.bits), None)
    assert n <= fm.bound_ticks(row, r.spec)
    hold_then_recover(r, row)
    return sync_measured(r, n)


def run_unknown_ids(r: Runner, row: fm.Row) -> fm.Measured:
    before = r.peer.host.result.unknown if isinstance(r.peer, HostPeer) else None
    ticks = r.walk(20, lambda j, fr: [*fr, (0x7AB, b"\xde\xad"), (0x1234567, b"\x01\x02")])
    if isinstance(r.peer, HostPeer) and before is not None:
        assert r.peer.host.result.unknown == before + 40
    return no_fault(ticks)


def overridden(r: Runner, changes: dict[str, Any]) -> Callable[[int], dict[str, Any]]:
    def v(k: int) -> dict[str, Any]:
        out = values(k)
        for key, x in changes.items():
            if m := re.fullmatch(r"(\w+)\[(\d+)\]", key):
                out[m[1]] = list(out[m[1]])
                out[m[1]][int(m[2])] = x
            else:
                out[key] = x
        return out

    return v


def run_values(r: Runner, row: fm.Row) -> fm.Measured:
    k0 = r.peer.k
    ticks = r.walk(row.how["ticks"], v=overridden(r, row.how["set"]))
    if row.bits:
        ticks += r.walk(3)
        n = reaction(ticks, k0, mask(row.bits), "fault")
        assert n <= fm.bound_ticks(row, r.spec)
        hold_then_recover(r, row)
        return sync_measured(r, n)
    ticks += r.walk(5)
    p = {p.name: p.default for p in r.spec.params}
    emg = min(float(overridden(r, row.how["set"])(0)["emg"]) / p["emg_max"], 1.0)
    limit = max(p["k_double"], p["k_single"], p["k_swing"]) * p["k_myo"] * emg + 0.005  # + half a DBC step
    assert all(x <= limit for t in ticks for x in t.torques.values()), limit
    if only := row.how.get("only"):  # once the leg's debounce (min_ms) has let it change phase
        held = ticks[ms_to_ticks(p["debounce_ms"], r.spec.rate_hz) + 1:row.how["ticks"]]
        if since := row.how.get("from"):
            held = held[next(j for j, t in enumerate(held) if t.state == since):]
        assert held and {t.state for t in held} <= set(only), {t.state for t in held}
    if row.how["set"].get("emg") == 1.0:  # saturated: the torque reaches factor x K_myo, never more
        assert max(x for t in ticks for x in t.torques.values()) == p["k_double"] * p["k_myo"]
    return no_fault(ticks)


def source_switch(ticks: list[Tick], k0: int, out: str, to: float) -> int:
    """Ticks from k0 to the first status whose `out` is `to`, held from then on; the other
    reported outputs unchanged throughout; no fault bit, and torque flows (as the model's, which
    Runner.check compares every tick)."""
    hit = next((t for t in ticks if t.sources[out] == to), None)
    assert hit is not None, f"{out} never {to:g}: {[(t.k, t.sources, t.bits, t.state) for t in ticks]}"
    assert all(t.sources[out] == to for t in ticks if t.k >= hit.k), f"{out} did not stay {to:g}"
    others = {n for n in ticks[0].sources if n != out}
    assert all(t.sources[n] == ticks[0].sources[n] for t in ticks for n in others), "the other leg changed source"
    assert all(t.bits == 0 and t.state != "fault" for t in ticks), [(t.k, t.bits, t.state) for t in ticks if t.bits]
    assert any(not t.safe for t in ticks if t.k >= hit.k), "the torque stopped"
    return hit.k - k0


def run_source(r: Runner, row: fm.Row) -> fm.Measured:
    """Framework auto: an insole unusable mid-walk, the hips valid. No fault: the leg's source bit
    goes to 1 within the row's bound and the torque continues; `return`: the stream flows again
    and the bit goes back to 0 within return_ms."""
    how, bound = row.how, fm.bound_ticks(row, r.spec)
    out = how["output"]
    if how["kind"] == "values":
        while r.peer.k % STRIDE != how.get("phase", r.peer.k % STRIDE):  # inject at this tick of the stride
            r.tick(r.frames())
        k0 = r.peer.k
        ticks = r.walk(how.get("ticks", bound + 5), v=overridden(r, how["set"]))
        n = source_switch(ticks, k0, out, 1.0)
        assert n <= bound
        return fm.Measured(n, n * 1000.0 / r.spec.rate_hz, note=f"{out} set, no fault")
    due_tick(r, how["input"])
    k0 = r.peer.k
    ticks = r.walk(how.get("ticks", fm.terms_ticks((f"fresh_ms:{how['input']}", "tick"), r.spec) + 5),
                   drop_frames(r, how["input"], None))
    n = source_switch(ticks, k0, out, 1.0)
    if how["kind"] == "stop":
        assert n <= bound
        return fm.Measured(n, n * 1000.0 / r.spec.rate_hz, note=f"{out} set, no fault")
    k1 = r.peer.k  # the stream flows again
    ticks = r.walk(bound + 3)
    n = source_switch(ticks, k1, out, 0.0)
    assert n <= bound
    return fm.Measured(n, n * 1000.0 / r.spec.rate_hz, note=f"{out} back to 0, no fault")


def run_source_nan(r: Runner, row: fm.Row) -> fm.Measured:
    """Framework auto, through the host runtime's supervisor and the compiled C step (the CAN side
    cannot carry a NaN): the status it sends, decoded by cantools, carries the source bit."""
    sup = Supervisor(r.spec, CStepper(r.spec), fault_bits())
    fw = next(p for p in r.spec.params if p.name == "framework")
    assert sup.stepper.set_param(fw.index, float(fw.members.index("auto"))) == 0
    ages = dict.fromkeys(values(0), 0)
    sig = r.b.status.outputs[row.how["output"]]

    def sent(res: Any) -> float:
        frames = r.b.encode_outputs(res.outputs, CanStatus(*res.status, outputs=res.reported))
        st = next(data for fid, data in frames if fid == r.b.status.message.frame_id)
        return float(r.b.status.message.decode(st, decode_choices=False)[sig])

    for k in range(30):
        res = sup.step(values(k), ages)
        assert sent(res) == 0.0
    torque = 0.0
    for k in range(30, 50):
        res = sup.step(overridden(r, {"fsr_l[2]": float("nan")})(k), ages)
        assert sent(res) == 1.0 and res.status[1] == 0 and gait_index(r.b, "fault") != res.status[0], (k, res.status)
        assert all(math.isfinite(x) for x in res.outputs.values())
        torque = max(torque, res.outputs["tau_l"], res.outputs["tau_r"])
    assert torque > 0, "the torque stopped"
    return fm.Measured(0, 0.0, note=f"{row.how['output']} set, no fault")


def run_param(r: Runner, row: fm.Row) -> fm.Measured:
    name, value, rc = row.how["param"], row.how["value"], row.how["rc"]
    index = r.b.param_index(name)
    default = next((p.default for p in r.spec.params if p.name == name), None)
    t = r.tick([*r.frames(), r.b.encode_param_set(name, value)], params={name: value} if rc == 0 else None)
    assert len(t.acks) == 1 and t.acks[0][:2] == (index, rc), t.acks
    if rc == 0:  # applied: the ack carries the new value, the torque follows it (as the model's)
        assert default is not None and t.acks[0][2] == value and t.bits == 0
        walked = r.walk(20)
        assert max(x for w in walked for x in w.torques.values()) > 0.5 * default * 0.5  # k_double x K_myo x EMG
        back = r.tick([*r.frames(), r.b.encode_param_set(name, default)], params={name: default})
        assert back.acks[0][:2] == (index, 0)
        return fm.Measured(None, note="applied in the tick it came for")
    if default is not None:  # the ack carries the value in effect: the old one
        assert t.acks[0][2] == default, t.acks
    assert t.bits == mask(row.bits) and not t.safe  # the torque goes on, as the model's
    assert all(x.bits == 0 for x in r.walk(3))  # the bit says "refused since the last tick" only
    if rc == -3:  # locked only while enabled: released, the same request applies
        assert default is not None
        for _ in range(4):
            r.tick(r.frames(enable=False))
        ok = r.tick([*r.frames(enable=False), r.b.encode_param_set(name, value)], params={name: value})
        assert ok.acks[0][:2] == (index, 0) and ok.acks[0][2] == pytest.approx(value)
        ok = r.tick([*r.frames(enable=False), r.b.encode_param_set(name, default)], params={name: default})
        assert ok.acks[0][:2] == (index, 0)
    return sync_measured(r, 0)  # acked and flagged in the tick the request came for


def run_nan(r: Runner, row: fm.Row) -> fm.Measured:
    """Through the host runtime's supervisor and the compiled C step (the CAN side cannot carry a NaN)."""
    sup = Supervisor(r.spec, CStepper(r.spec), fault_bits())
    fault_state = gait_index(r.b, "fault")
    ages = dict.fromkeys(values(0), 0)
    for k in range(30):
        res = sup.step(values(k), ages)
    assert res.outputs["tau_l"] > 0 or res.outputs["tau_r"] > 0
    for bad in ({"emg": float("nan")}, {"fsr_l[0]": float("inf")}):
        res = sup.step(overridden(r, bad)(30), ages)
        assert res.outputs["tau_l"] == res.outputs["tau_r"] == 0.0 and res.status[0] == fault_state
        assert res.status[1] & FAULT["STEP_FAULT"]
        for _ in range(3):  # good again, the enable held: stays in fault
            res = sup.step(values(31), ages)
            assert res.status[0] == fault_state
        wait = ms_to_ticks(next(p.default for p in r.spec.params if p.name == "ramp_off_ms"), r.spec.rate_hz)
        for _ in range(wait + 1):  # released: disabled once the ramp the fault cut short has run out
            res = sup.step(values(32, enable=False), ages)
        assert res.status[0] == gait_index(r.b, "disabled")
        for k in range(33, 40):
            res = sup.step(values(k), ages)
    return sync_measured(r, 0)


def run_enable_stale(r: Runner, row: fm.Row) -> fm.Measured:
    drop = drop_frames(r, row.how["input"], None)
    for _ in range(4):
        r.tick(r.frames(enable=False))
    fresh = next(i.fresh_ms for i in r.spec.inputs if i.name == row.how["input"])
    ticks = [r.tick(drop(0, r.frames(enable=False))) for _ in range(int(fresh * r.spec.rate_hz / 1000) + 2)]
    assert ticks[-1].state == "fault"  # stale while disabled is a fault too
    pressed = [r.tick(drop(0, r.frames())) for _ in range(5)]
    pressed += r.walk(10)  # the input is back, the enable still held
    assert all(t.safe and t.state == "fault" and t.bits & FAULT["STEP_FAULT"] for t in pressed)
    r.reset(row.framework)
    return fm.Measured(None, note=f"no torque in {len(pressed)} ticks held")


def run_enable_at_start(r: Runner, row: fm.Row) -> fm.Measured:
    """A fresh runtime of the same kind, so that the enable is held from its first tick."""
    fresh = r.make()
    try:
        missing = row.how["missing"]
        drop = drop_frames(fresh, missing, None) if missing else (lambda j, fr: fr)
        ticks = [fresh.tick(drop(0, fresh.frames())) for _ in range(20)]
        if missing is None:
            assert not ticks[0].safe and ticks[0].bits == 0 and ticks[0].state == "double_stance"
            return fm.Measured(None, note="torque from tick 0, as specified")
        ticks += fresh.walk(20)  # every input now, the enable still held
        n = reaction(ticks, 0, mask(row.bits), "fault")
        fresh.reset()  # released and pressed: torque
        return sync_measured(r, n)
    finally:
        fresh.peer.close()


def run_enable_stale_latch(r: Runner, row: fm.Row) -> fm.Measured:
    k0 = r.peer.k
    ticks = [r.tick([*r.frames(), (r.id_of("emg"), b"\x01")])]
    ticks += r.walk(3)
    ticks += r.walk(15, drop_frames(r, "enable", None))  # the operator's frames stop: no release seen
    ticks += r.walk(6)  # enable 1 again
    n = reaction(ticks, k0, mask(row.bits), None)
    assert any(t.bits & FAULT["STEP_FAULT"] for t in ticks)  # stale enable: the step faults as well
    r.reset()
    return sync_measured(r, n)


def run_transport(r: Runner, row: fm.Row) -> fm.Measured:
    if isinstance(r.peer, HostPeer):
        r.peer.flaky.down = True
        for _ in range(3):
            r.unheard(r.frames())
        r.peer.flaky.down = False
    else:
        port = r.peer.proc.port
        r.peer.bus.shutdown()
        time.sleep(0.1)  # the runtime sees the peer gone
        r.peer.bus = socketcand_bus(port)
    k0 = r.peer.k
    ticks = r.walk(5)
    n = reaction(ticks, k0, mask(row.bits), None)
    assert n <= fm.bound_ticks(row, r.spec)
    hold_then_recover(r, row)
    return sync_measured(r, n)


def run_recv_error(r: Runner, row: fm.Row) -> fm.Measured:
    """A fresh host runtime (this one does not come back)."""
    fresh = r.make()
    try:
        assert isinstance(fresh.peer, HostPeer)
        fresh.reset()
        ran = fresh.peer.host.result.ticks
        fresh.peer.flaky.recv_down = True
        t = fresh.peer.decode(fresh.peer.recv_frames(lambda got: fresh.peer.decode(got).heartbeat is not None))
        fresh.peer.thread.join(5)
        assert not fresh.peer.thread.is_alive()  # the run ended
        assert t.torques == fresh.zero and t.status is not None and t.status.fault_bits & mask(row.bits)
        assert t.heartbeat == 4  # stopped
        res = fresh.peer.host.result
        assert res.ticks == ran and res.transport_failed and "transport" in res.faults_seen
    finally:
        fresh.peer.close()
    return fm.Measured(0, note="no tick after the error")


def run_sync_stops(r: Runner, row: fm.Row) -> fm.Measured:
    k = r.peer.k
    heard: list[can.Message] = []
    for j in range(30):  # the sensors keep sending at their rate, the SYNC master is gone
        fr = r.frames(values(k + j))
        r.model.saw(fr, k)  # stamped with the tick they come before, as any frame before a SYNC
        r.peer.send(fr)
        end = time.monotonic() + 1.0 / r.spec.rate_hz
        while (left := end - time.monotonic()) > 0:
            m = r.peer.bus.recv(left)
            if m is not None:
                heard.append(m)
    assert not heard, f"frames without a SYNC: {heard[:3]}"
    return no_fault(r.walk(10))  # the next SYNC ticks as before


def run_sync_overrun(r: Runner, row: fm.Row) -> fm.Measured:
    n_ticks = 3
    k0 = r.peer.k
    sent = []
    r.peer.proc.p.send_signal(signal.SIGSTOP)
    try:
        for _ in range(n_ticks):
            fr = r.frames()
            r.model.saw(fr, r.peer.k)
            r.peer.send([*fr, r.b.encode_sync()])
            sent.append(r.peer.k)
            r.peer.k += 1
        time.sleep(0.05)  # all of it waits in the socket
    finally:
        r.peer.proc.p.send_signal(signal.SIGCONT)
    msgs = r.peer.recv_frames(lambda got: sum(r.b.decode_frame(m.arbitration_id, bytes(m.data)).kind == "status"
                                              for m in got) == n_ticks)
    ticks: list[Tick] = []
    group: list[can.Message] = []
    for m in msgs:  # a tick's commands come before its status
        group.append(m)
        if r.b.decode_frame(m.arbitration_id, bytes(m.data)).kind == "status":
            k = sent[len(ticks)]
            outs, states = r.model.step(k)
            ticks.append(r.check(k, r.peer.decode(group), outs, states))
            group = []
    assert not ticks[0].bits & FAULT["OVERRUN"]  # the tick the SYNC was due for, late but not behind
    n = reaction(ticks, k0, mask(row.bits), None)
    assert n <= fm.bound_ticks(row, r.spec)
    hold_then_recover(r, row)
    return sync_measured(r, n)


ScenarioFn = Callable[[Runner, fm.Row], fm.Measured]
SCENARIOS: dict[str, ScenarioFn] = {
    "stop": run_stop, "late": run_late, "duplicate": run_duplicate, "reorder_tick": run_reorder_tick,
    "reorder_ticks": run_reorder_ticks, "extra_frame": run_extra_frame, "unknown_ids": run_unknown_ids,
    "values": run_values, "param": run_param, "nan": run_nan, "enable_stale": run_enable_stale,
    "enable_at_start": run_enable_at_start, "enable_stale_latch": run_enable_stale_latch, "transport": run_transport,
    "recv_error": run_recv_error, "sync_overrun": run_sync_overrun,
    "sync_stops": run_sync_stops, "source": run_source, "source_nan": run_source_nan,
}


# ---------------------------------------------------------------- timer mode: the overrun; SIGTERM


@dataclass
class Seen:
    t: float  # perf_counter at receipt
    tick: int
    bits: int
    torques: dict[str, float]


class Streamer:
    """Sends the scripted walk at the spec's rate on absolute deadlines in a thread and collects
    every status the runtime sends (with the commands that came before it)."""

    def __init__(self, bus: can.BusABC, binding: CanBinding, rate_hz: float) -> None:
        self.bus, self.b, self.period = bus, binding, 1.0 / rate_hz
        self.enable = False
        self.seen: list[Seen] = []
        self.done = threading.Event()
        self.threads = [threading.Thread(target=self._send, daemon=True), threading.Thread(target=self._recv, daemon=True)]
        for th in self.threads:
            th.start()

    def _send(self) -> None:
        k, due = 0, time.perf_counter()
        while not self.done.is_set():
            for fid, data in self.b.encode_inputs(values(k, self.enable), k):
                try:
                    self.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
                except (can.CanError, OSError):
                    return
            k += 1
            due += self.period
            time.sleep(max(0.0, due - time.perf_counter()))

    def _recv(self) -> None:
        torques: dict[str, float] = {}
        while not self.done.is_set():
            try:
                m = self.bus.recv(0.05)
            except (can.CanError, OSError):
                return
            if m is None:
                continue
            d = self.b.decode_frame(m.arbitration_id, bytes(m.data))
            if d.kind == "command":
                torques.update(self.b.decode_commands(m.arbitration_id, bytes(m.data)))
            elif d.kind == "status" and d.status is not None:
                self.seen.append(Seen(time.perf_counter(), int(d.status.tick), int(d.status.fault_bits), dict(torques)))

    def wait(self, pred: Callable[[Seen], bool], since: float, timeout: float = 5.0) -> Seen | None:
        end = time.perf_counter() + timeout
        while time.perf_counter() < end:
            hit = next((s for s in list(self.seen) if s.t >= since and pred(s)), None)
            if hit is not None:
                return hit
            time.sleep(0.005)
        return None

    def assisting(self) -> None:
        """Release and press the enable until torque flows with no fault bit (a loaded machine may
        miss a deadline on its own, which latches an OVERRUN)."""
        for _ in range(5):
            self.enable = False
            time.sleep(0.3)
            self.enable = True
            if self.wait(lambda s: s.bits == 0 and max(s.torques.values(), default=0.0) > 0, time.perf_counter(), 2.0):
                return
        raise AssertionError(f"no torque without a fault: {self.seen[-5:]}")

    def close(self) -> None:
        self.done.set()
        for th in self.threads:
            th.join(5)


def timer_overrun(st: Streamer, stall: Callable[[], int | None], what: str) -> fm.Measured:
    """`stall` makes one tick overrun and returns its number (None: the first tick that runs after
    it returns, as after SIGCONT); the reaction is counted from that tick to the OVERRUN status."""
    st.assisting()
    t_stall = time.perf_counter()
    late = stall()
    t_back = time.perf_counter()
    first = st.wait(lambda s: True, t_back)
    assert first is not None, st.seen[-10:]
    start = first.tick if late is None else late & 0xFFFF
    hit = st.wait(lambda s: bool(s.bits & FAULT["OVERRUN"]) and s.tick >= start, t_stall)
    assert hit is not None, st.seen[-10:]
    n = hit.tick - start
    assert n <= 1 and hit.torques == ZERO, (n, hit)
    ms = max(0.0, hit.t - t_back) * 1000.0
    st.assisting()  # released and pressed again: the latch clears, torque flows
    return fm.Measured(n, ms, note=what)


def run_overrun(kind: str, rt_bin: Path, spec: ir.Spec, binding: CanBinding) -> fm.Measured:
    period = 1.0 / spec.rate_hz
    if kind == "c":
        proc = Proc([str(rt_bin), "--tick", "timer", "--listen", "127.0.0.1:0"])
        bus = socketcand_bus(proc.port)
        st = Streamer(bus, binding, spec.rate_hz)

        def stop_cont() -> None:
            proc.p.send_signal(signal.SIGSTOP)
            time.sleep(0.06)
            proc.p.send_signal(signal.SIGCONT)

        try:
            m = timer_overrun(st, stop_cont, "stopped 60 ms, ms from SIGCONT")
        finally:
            st.close()
            rc, out, _ = proc.stop()
            bus.shutdown()
        assert rc == 0 and int(re.search(r"^deadline misses: (\d+)$", out, re.M)[1]) >= 1  # type: ignore[index]
        return m
    stepper = StallStepper(spec)
    host = HostPeer(spec, binding, tick="timer", stepper=stepper)
    st = Streamer(host.bus, binding, spec.rate_hz)

    def stall() -> int:
        stepper.stall_s = 3.5 * period
        while stepper.stall_s:
            time.sleep(0.001)
        return stepper.stalled_tick

    try:
        m = timer_overrun(st, stall, f"step stalled {3.5 * period * 1000:.0f} ms, ms from its end")
    finally:
        st.close()
        host.close()
    assert host.host.result.deadline_misses >= 1
    return m


class StallStepper(CStepper):
    """The compiled step, which really takes `stall_s` longer in one tick when asked."""

    stall_s = 0.0
    calls = 0  # one step a tick: the number of the tick being stepped
    stalled_tick = -1

    def step(self, values: dict[str, Any], ages: dict[str, int]) -> tuple[dict[str, float], dict[str, int]]:
        if self.stall_s:
            self.stalled_tick = self.calls
            time.sleep(self.stall_s)
            self.stall_s = 0.0
        self.calls += 1
        return super().step(values, ages)


def run_sigterm(kind: str, rt_bin: Path, spec: ir.Spec, binding: CanBinding) -> fm.Measured:
    if kind == "c":
        r = Runner("c", RtPeer(rt_bin, binding), spec, binding, lambda: pytest.fail("no second runtime here"))
        try:
            r.reset()
            t_kill = time.perf_counter()
            r.peer.proc.p.send_signal(signal.SIGTERM)
            t = r.peer.decode(r.peer.recv_frames(lambda got: r.peer.decode(got).heartbeat is not None))
            ms = (time.perf_counter() - t_kill) * 1000.0
            assert t.torques == ZERO and t.status is not None and t.status.fault_bits & FAULT["SHUTDOWN"]
            assert t.heartbeat == 4  # stopped
            rc, out, _ = r.peer.close()
        finally:
            r.peer.proc.kill()
        assert rc == 0 and f"ticks: {r.peer.k}\n" in out  # no tick ran after the signal
        return fm.Measured(0, ms, note="wall time to the safe frames")
    hub = Proc([str(rt_bin), "--tick", "sync", "--listen", "127.0.0.1:0"])  # no SYNC on the bus: it only forwards
    host = subprocess.Popen([sys.executable, "-m", "gaitspec.cli", "run", str(SPEC), "--interface", "socketcand",
                             "--channel", f"127.0.0.1:{hub.port}", "--tick", "timer"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    bus = socketcand_bus(hub.port)
    st = Streamer(bus, binding, spec.rate_hz)
    try:
        assert host.stdout is not None and "host runtime on socketcand" in host.stdout.readline()
        st.assisting()
        t_kill = time.perf_counter()
        host.send_signal(signal.SIGTERM)
        hit = st.wait(lambda s: bool(s.bits & FAULT["SHUTDOWN"]), t_kill, 10.0)
        out, err = host.communicate(timeout=20)
    finally:
        st.close()
        if host.poll() is None:
            host.kill()
        hub.stop()
        bus.shutdown()
    assert host.returncode == 0, err
    assert hit is not None and hit.torques == ZERO
    in_flight = [s for s in st.seen if t_kill <= s.t < hit.t]  # ticks that went out after the signal
    assert len(in_flight) <= 1, in_flight
    return fm.Measured(len(in_flight), (hit.t - t_kill) * 1000.0, note="wall time to the safe frames")


# ---------------------------------------------------------------- fixtures and the tests


@pytest.fixture(scope="module")
def spec() -> ir.Spec:
    return load_spec(SPEC)


@pytest.fixture(scope="module")
def binding(spec: ir.Spec) -> CanBinding:
    return load_can_binding(spec, BINDING)


@pytest.fixture(scope="module")
def rt_bins(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Path]:
    """gaitspec-rt built for a binding, once."""
    built: dict[str, Path] = {}

    def get(name: str) -> Path:
        if name not in built:
            built[name] = build_rt(tmp_path_factory.mktemp(f"rt-{name}"), SPEC, BINDINGS[name])
        return built[name]

    return get


@pytest.fixture(scope="module")
def rt_bin(rt_bins: Callable[[str], Path]) -> Path:
    return rt_bins("own")


@pytest.fixture(scope="module")
def runners(rt_bins: Callable[[str], Path], spec: ir.Spec) -> Iterator[Callable[[str, str], Runner]]:
    """One runtime of each kind and binding, shared by the rows, made when a row first needs it."""
    made: dict[tuple[str, str], Runner] = {}
    bindings: dict[str, CanBinding] = {}

    def make(kind: str, name: str) -> Runner:
        b = bindings.setdefault(name, load_can_binding(spec, BINDINGS[name]))
        peer = RtPeer(rt_bins(name), b) if kind == "c" else HostPeer(spec, b)
        return Runner(kind, peer, spec, b, lambda: make(kind, name))

    def get(kind: str, name: str) -> Runner:
        if (kind, name) not in made:
            made[(kind, name)] = make(kind, name)
        return made[(kind, name)]

    try:
        yield get
    finally:
        for r in made.values():
            if isinstance(r.peer, HostPeer):
                r.peer.close()
            else:
                r.peer.proc.kill()
                r.peer.bus.shutdown()


@pytest.mark.parametrize(("kind", "row"), [(k, r) for k in ("c", "host") for r in fm.ROWS if r.scenario in SCENARIOS],
                         ids=[f"{k}-{r.name}" for k in ("c", "host") for r in fm.ROWS if r.scenario in SCENARIOS])
def test_row(kind: str, row: fm.Row, runners: Callable[[str, str], Runner]) -> None:
    runner = runners(kind, row.binding)
    if kind not in row.only:
        assert row.not_run
        if row.scenario == "nan":  # the reason, checked: no input signal of the DBC can hold a NaN
            assert not any(s.is_float for m in runner.b.db.messages for s in m.signals if m.senders != ["Controller"]
                           and m.frame_id != runner.b.param_set.message.frame_id)
        return
    runner.reset(row.framework)
    RESULTS[(kind, row.name)] = SCENARIOS[row.scenario](runner, row)


@pytest.mark.parametrize("kind", ["c", "host"])
@pytest.mark.parametrize("row", [r for r in fm.ROWS if r.scenario in fm.TIMED], ids=lambda r: r.name)
def test_timed_row(kind: str, row: fm.Row, rt_bin: Path, spec: ir.Spec, binding: CanBinding) -> None:
    run = run_overrun if row.scenario == "overrun" else run_sigterm
    m = run(kind, rt_bin, spec, binding)
    assert m.ticks is not None and m.ticks <= fm.bound_ticks(row, spec)
    RESULTS[(kind, row.name)] = m


def status_frames(peer: RtPeer, frames: list[Frame]) -> bytes:
    """One SYNC tick of a runtime (either kind); the data of the status frame it sent, as the
    python-can peer received it."""
    k = peer.k
    peer.send([*frames, peer.b.encode_sync()])
    sid = int(peer.b.status.message.frame_id)

    def got_status(got: list[can.Message]) -> bool:
        return any(m.arbitration_id == sid and peer.b.decode_frame(sid, bytes(m.data)).status.tick == k & 0xFFFF  # type: ignore[union-attr]
                   for m in got)

    msgs = peer.recv_frames(got_status)
    peer.k += 1
    return next(bytes(m.data) for m in msgs if m.arbitration_id == sid)


def test_source_bit_on_the_bus_is_the_same_from_both_runtimes(rt_bin: Path, spec: ir.Spec, binding: CanBinding) -> None:
    """Framework auto set through ParamSet while disabled (index 3; a request to leave it while
    walking is refused: `framework` is not live), a walk, the left insole's frames stopped for 40
    ticks, then flowing again: gaitspec-rt and the host runtime send byte-identical status frames
    every tick, and cantools, reading them with the DBC, finds SourceL 'hips' from the tick fsr_l
    goes stale (its age beyond fresh_ms) until return_ms after it is back; also while a wrong-DLC
    frame (tick 60 on) has the supervisor send zero torque: the status says what the step decided."""
    import cantools

    db = cantools.database.load_file(str(binding.dbc.file))
    fresh = ms_to_ticks(next(i.fresh_ms for i in spec.inputs if i.name == "fsr_l"), spec.rate_hz)
    back = ms_to_ticks(next(p.default for p in spec.params if p.name == "return_ms"), spec.rate_hz)
    auto, leave = binding.encode_param_set("framework", "auto"), binding.encode_param_set("framework", "foot_sensors")
    assert binding.decode_param_set(auto[1]) == (binding.param_index("framework"), 3.0)  # an enum by member index
    fsr_l = int(binding.inputs["fsr_l"].message.frame_id)
    stop, n = (40, 80), 80 + back + 20

    def inputs(k: int) -> list[Frame]:
        fr = binding.encode_inputs(values(k, enable=k >= 5), k)
        fr = [f for f in fr if not (stop[0] <= k < stop[1] and f[0] == fsr_l)]
        extra = {2: [auto], 20: [leave], 60: [(int(binding.inputs["emg"].message.frame_id), b"\x01")]}
        return [*fr, *extra.get(k, [])]

    seen: dict[str, list[bytes]] = {}
    for kind in ("c", "host"):
        peer = RtPeer(rt_bin, binding) if kind == "c" else HostPeer(spec, binding)
        try:
            seen[kind] = [status_frames(peer, inputs(k)) for k in range(n)]
        finally:
            peer.close()
    assert seen["c"] == seen["host"]
    decoded = [db.decode_message(int(binding.status.message.frame_id), data) for data in seen["c"]]
    hips = [k for k, d in enumerate(decoded) if d["SourceL"] == "hips"]
    assert hips == list(range(stop[0] + fresh, stop[1] + back)), hips  # last frames at stop[0] - 1
    assert all(d["SourceR"] == "insole" for d in decoded)
    assert [k for k, d in enumerate(decoded[:60]) if d["FaultBits"] != 0 and k >= 5] == [20]  # PARAM_REFUSED: locked
    assert decoded[20]["FaultBits"] == FAULT["PARAM_REFUSED"]
    assert all(d["FaultBits"] == FAULT["BAD_FRAME"] for d in decoded[60:])  # latched: the enable is never released
    assert {str(d["GaitState"]) for d in decoded[stop[0]:stop[1]]} <= {"double_stance", "single_stance_l", "single_stance_r"}


def _cells(text: str) -> dict[str, list[str]]:
    assert fm.BEGIN in text and fm.END in text, f"{DOC.name} has no fault-matrix block"
    block = text.split(fm.BEGIN, 1)[1].split(fm.END, 1)[0]
    rows: dict[str, list[str]] = {}
    for line in block.strip().splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
        name = re.search(r"test_(?:timed_)?row\[(?:\*-)?(\w+?)(?:-\*)?\]", cells[-1])
        assert name is not None, line
        rows[name[1]] = cells
    return rows


def test_doc_table_agrees_with_the_rows(spec: ir.Spec) -> None:
    """docs/robustness.md holds the rows as they are, with the SYNC-mode ticks this run measured."""
    fresh = fm.table(spec, RESULTS)
    if os.environ.get("GAITSPEC_WRITE_DOCS") == "1":
        missing = [(k, r.name) for r in fm.ROWS for k in r.only if (k, r.name) not in RESULTS]
        assert not missing, f"run every row before writing the table: {missing}"
        text = DOC.read_text()
        head, rest = text.split(fm.BEGIN, 1)
        DOC.write_text(head + fresh + rest.split(fm.END, 1)[1])
    doc, now = _cells(DOC.read_text()), _cells(fresh)
    assert list(doc) == list(now), "the rows of docs/robustness.md differ from tests/fault_matrix.py"
    for row in fm.ROWS:
        assert doc[row.name][:4] == now[row.name][:4], f"{row.name}: fault, injection, reaction or bound changed"
        for col, kind in ((4, "c"), (5, "host")):
            if (kind, row.name) not in RESULTS:
                continue  # not run in this session (a -k selection): the committed figure stays
            if row.deterministic:
                assert doc[row.name][col] == now[row.name][col], f"{row.name} ({kind}): measured now {now[row.name][col]}"
            else:  # wall-clock rows: the committed figure is within the bound as well
                ticks = re.match(r"(\d+) ticks?", doc[row.name][col])
                assert ticks is not None and int(ticks[1]) <= fm.bound_ticks(row, spec), doc[row.name][col]
