"""Run the Cortex-M4F firmware under QEMU on a trace's CAN frames and check what it commands.

The frames are those playback would send in SYNC mode (`gaitspec.sim.can.schedule`), written as
`gs_frames.in` in QEMU's working directory (a temporary folder); the firmware reads them over
semihosting and writes every frame of the bus to `gs_frames.out`: each received frame echoed as
it is consumed, then each frame it sent. Both files hold 16-byte little-endian records: u32 id
(bit 31: extended), u8 dlc, u8 flags (bit 0: sent by the firmware), u16 tick (low 16 bits of the
core's tick, informational), 8 data bytes. At exit the firmware prints
`gs-fw: ticks N step_cycles S tick_cycles T step_max A tick_max B` (sums and maxima in SysTick
counts of the board's counter: 40 instructions each on mps2-an386 under `-icount
shift=0`, 1000/168 on netduinoplus2) and ends with its status: 0 when the input
ended, 64+n for CPU fault n, 1 for a semihosting I/O error, 2 for a malformed frame file.

The bus log is then checked against the Python model (`replay.replay_log`, the same check as
`gaitspec replay`) and, frame for frame, against the Linux runtime run in SYNC mode on the same
frames (`run_linux_sync`, over socketcand on loopback).
"""

from __future__ import annotations

import struct
import subprocess
import tempfile
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can

from gaitspec import ir
from gaitspec.backends.firmware_build import Target, require
from gaitspec.sim.can.replay import ReplayResult, replay_log

Frame = tuple[int, bytes]
RECORD = struct.Struct("<IBBH8s")
EXTENDED_BIT = 0x80000000
TX_FLAG = 0x01
FRAMES_IN, FRAMES_OUT = "gs_frames.in", "gs_frames.out"
STATUS = {0: "input ended", 1: "semihosting I/O error", 2: "malformed frame file",
          66: "NMI (the watchdog: a tick that never completed)", 67: "HardFault", 68: "MemManage fault", 69: "BusFault", 70: "UsageFault"}
_FIGURES = ("ticks", "step_cycles", "tick_cycles", "step_max", "tick_max")


@dataclass(frozen=True)
class Record:
    frame_id: int
    data: bytes
    tx: bool
    tick: int
    extended: bool = False


def encode_frames(ticks: Iterable[Sequence[Frame]]) -> bytes:
    """The records of gs_frames.in: every tick's frames in order (the tick field is k mod 2^16)."""
    out = bytearray()
    for k, frames in enumerate(ticks):
        for fid, data in frames:
            if len(data) > 8:
                raise ValueError(f"frame {fid:#x}: {len(data)} bytes do not fit a classic CAN frame")
            word = fid | EXTENDED_BIT if fid > 0x7FF else fid
            out += RECORD.pack(word, len(data), 0, k & 0xFFFF, bytes(data).ljust(8, b"\0"))
    return bytes(out)


def decode_records(blob: bytes) -> list[Record]:
    """The records of gs_frames.out; a cut or malformed record is a ValueError."""
    if len(blob) % RECORD.size:
        raise ValueError(f"{len(blob)} bytes is no whole number of {RECORD.size}-byte records")
    out: list[Record] = []
    for n in range(0, len(blob), RECORD.size):
        word, dlc, flags, tick, data = RECORD.unpack_from(blob, n)
        if dlc > 8:
            raise ValueError(f"record {n // RECORD.size}: dlc {dlc}")
        out.append(Record(word & 0x1FFFFFFF, bytes(data[:dlc]), bool(flags & TX_FLAG), tick, bool(word & EXTENDED_BIT)))
    return out


def parse_figures(stdout: str) -> dict[str, int] | None:
    """The numbers of the firmware's `gs-fw:` line, or None when it printed none."""
    for line in stdout.splitlines():
        if line.startswith("gs-fw: "):
            words = line.split()[1:]
            got = dict(zip(words[::2], (int(x) for x in words[1::2]), strict=True))
            if all(k in got for k in _FIGURES):
                return got
    return None


@dataclass
class QemuRun:
    status: int
    stdout: str
    records: list[Record]
    figures: dict[str, int] | None
    wall_s: float
    instructions_per_count: float  # of the board's cycle counter under -icount shift=0

    @property
    def status_text(self) -> str:
        return STATUS.get(self.status, f"exit status {self.status}")

    def per_tick(self, which: str) -> float:
        """Instructions per tick of the step (`step`) or the whole tick (`tick`), mean."""
        if self.figures is None or self.figures["ticks"] == 0:
            raise ValueError("the firmware reported no ticks")
        return self.figures[f"{which}_cycles"] * self.instructions_per_count / self.figures["ticks"]

    def max_instructions(self, which: str) -> float:
        """Instructions of the longest step (`step`) or tick (`tick`)."""
        if self.figures is None:
            raise ValueError("the firmware reported no figures")
        return self.figures[f"{which}_max"] * self.instructions_per_count

    def messages(self) -> list[can.Message]:
        """The bus log as python-can messages, in bus order (for replay_log)."""
        return [can.Message(arbitration_id=r.frame_id, data=r.data, is_extended_id=r.extended, is_rx=not r.tx,
                            timestamp=float(n)) for n, r in enumerate(self.records)]


def run_qemu(elf: Path, target: Target, ticks: Iterable[Sequence[Frame]], timeout: float = 300.0) -> QemuRun:
    """Run the firmware under qemu-system-arm (-icount shift=0) on these ticks' frames; its exit
    status, output, bus log and figures."""
    return run_qemu_file(elf, target, encode_frames(ticks), timeout)


def run_qemu_file(elf: Path, target: Target, frames_in: bytes, timeout: float = 300.0) -> QemuRun:
    """Run the firmware in a temporary folder holding `frames_in` as gs_frames.in."""
    require("qemu-system-arm")
    with tempfile.TemporaryDirectory(prefix="gs-fw-") as tmp:
        d = Path(tmp)
        (d / FRAMES_IN).write_bytes(frames_in)
        cmd = ["qemu-system-arm", "-M", target.machine, "-icount", "shift=0", "-nographic", "-monitor", "none",
               "-serial", "none", "-chardev", "stdio,id=semihosting",
               "-semihosting-config", "enable=on,target=native,chardev=semihosting", "-kernel", str(elf.resolve())]
        t0 = time.perf_counter()
        try:
            res = subprocess.run(cmd, cwd=d, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired as e:
            raise RuntimeError(f"QEMU did not finish within {timeout:g} s: {' '.join(cmd)}") from e
        wall = time.perf_counter() - t0
        if not res.stdout and res.stderr.strip():  # QEMU itself failed (bad machine, bad ELF, ...)
            raise RuntimeError(f"QEMU failed with exit status {res.returncode}: {res.stderr.strip()}")
        out = d / FRAMES_OUT
        records = decode_records(out.read_bytes()) if out.exists() else []
    return QemuRun(res.returncode, res.stdout, records, parse_figures(res.stdout), wall, target.instructions_per_count)


# ---------------------------------------------------------------- the bus log, by tick


@dataclass
class TickLog:
    """The frames the controller sent: before the first SYNC (start), per tick, after the last."""

    start: list[Frame] = field(default_factory=list)
    ticks: list[list[Frame]] = field(default_factory=list)
    tail: list[Frame] = field(default_factory=list)


def by_tick(records: Sequence[Record], binding: Any) -> TickLog:
    """Group the firmware's frames by the SYNC they answer: those after SYNC k's echo and before
    the next SYNC's are tick k's. After the last tick's frames (its commands, status and
    heartbeat when due) the rest is the tail: the safe state sent when the input ended."""
    sync_id = int(binding.sync_id)
    log = TickLog()
    current: list[Frame] = log.start
    for r in records:
        if not r.tx:
            if r.frame_id == sync_id:
                log.ticks.append([])
                current = log.ticks[-1]
            continue
        current.append((r.frame_id, r.data))
    if log.ticks:
        last, due = log.ticks[-1], _Due(binding)
        cut = next((n for n in range(len(last) + 1) if due.complete(len(log.ticks) - 1, last[:n])), len(last))
        log.ticks[-1], log.tail = last[:cut], last[cut:]
    return log


def compare_with_model(spec: ir.Spec, binding: Any, run: QemuRun) -> ReplayResult:
    """Every torque command of the run checked against the Python model (replay_log)."""
    return replay_log(spec, binding, run.messages())


def first_frame_difference(a: TickLog, b: TickLog, names: tuple[str, str] = ("firmware", "Linux runtime")) -> str | None:
    """Where two controllers' frames first differ (start frames, then tick by tick), or None."""
    if sorted(a.start) != sorted(b.start):
        return f"start frames: {names[0]} {_hex(a.start)}, {names[1]} {_hex(b.start)}"
    if len(a.ticks) != len(b.ticks):
        return f"{names[0]} answered {len(a.ticks)} ticks, {names[1]} {len(b.ticks)}"
    for k, (x, y) in enumerate(zip(a.ticks, b.ticks, strict=True)):
        if x != y:
            return f"tick {k}: {names[0]} sent {_hex(x)}, {names[1]} sent {_hex(y)}"
    return None


def _hex(frames: Sequence[Frame]) -> str:
    return "[" + ", ".join(f"{fid:03x}#{data.hex()}" for fid, data in frames) + "]"


# ---------------------------------------------------------------- the Linux runtime, SYNC mode


def run_linux_sync(binary: Path, binding: Any, ticks: Iterable[Sequence[Frame]], timeout: float = 5.0) -> TickLog:
    """Run the Linux runtime (`gaitspec-rt --tick sync` over socketcand on loopback) on the same
    frames, tick by tick: each tick's frames (its SYNC last) are sent once the previous tick's
    frames have all come back, so no SYNC arrives early. Returns the frames it sent, by tick."""
    proc = subprocess.Popen([str(binary), "--tick", "sync", "--listen", "127.0.0.1:0"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        head: list[str] = []
        for line in proc.stdout:  # a banner, then `listening on HOST:PORT` once it serves
            head.append(line)
            if line.startswith("listening on "):
                break
        else:
            raise RuntimeError(f"gaitspec-rt did not start: {''.join(head)}")
        port = int(head[-1].split()[-1].rsplit(":", 1)[1])
        bus = can.Bus(interface="socketcand", host="127.0.0.1", port=port, channel="can0", tcp_tune=True)
        try:
            return _lockstep(bus, binding, ticks, timeout)
        finally:
            bus.shutdown()
    finally:
        proc.terminate()
        proc.communicate(timeout=10)


class _Due:
    """Which of the controller's frames tick k owes: a command per drive, the status and the
    heartbeat at their cycle times (the acks of parameter requests come before them)."""

    def __init__(self, binding: Any) -> None:
        self.commands = {int(d.command.frame_id) for d in binding.drives}
        self.status_id = int(binding.status.message.frame_id)
        self.status_ticks = binding.cycle_ticks(binding.status.message)
        hb = binding.heartbeat
        self.hb_id = int(hb.message.frame_id) if hb is not None else None
        self.hb_ticks = binding.cycle_ticks(hb.message) if hb is not None else 0

    def complete(self, k: int, got: Sequence[Frame]) -> bool:
        ids = {fid for fid, _ in got}
        return (self.commands <= ids and (k % self.status_ticks != 0 or self.status_id in ids)
                and (self.hb_id is None or self.hb_ticks == 0 or k % self.hb_ticks != 0 or self.hb_id in ids))


def _lockstep(bus: can.BusABC, binding: Any, ticks: Iterable[Sequence[Frame]], timeout: float) -> TickLog:
    due = _Due(binding)
    log = TickLog()
    n_start = sum(1 for d in binding.drives if d.protocol == "ak_mit")  # enter-motor-mode, one per AK drive
    log.start = _collect(bus, lambda got: len(got) >= n_start, timeout, "the start frames")
    for k, frames in enumerate(ticks):
        for fid, data in frames:
            bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=fid > 0x7FF))
        log.ticks.append(_collect(bus, lambda got, k=k: due.complete(k, got), timeout, f"tick {k}'s frames"))
    return log


def _collect(bus: can.BusABC, done: Any, timeout: float, what: str) -> list[Frame]:
    got: list[Frame] = []
    end = time.monotonic() + timeout
    while not done(got):
        left = end - time.monotonic()
        if left <= 0:
            raise RuntimeError(f"the Linux runtime did not send {what} within {timeout:g} s (got {_hex(got)})")
        m = bus.recv(min(left, 0.5))
        if m is not None and not m.is_error_frame:
            got.append((int(m.arbitration_id), bytes(m.data)))
    return got
