"""C runtime over loopback: frame loss and latency of each transport, tick for tick and timed.

Builds gaitspec-rt with `gaitspec build` for the default spec (100 Hz) and, when present, the
1 kHz test spec, and drives it with a stock python-can client on this machine:

- sync: the client sends a tick's sensor frames and the SYNC, then waits for that tick's drive
  commands; the round trip (SYNC sent -> last command received) is the whole path through the
  transport, the core and back. Lost = sensor frames the runtime did not count + commands not received.
- timer: the runtime ticks on its own clock (clock_nanosleep, absolute deadlines) while the
  client streams the sensor frames at their cycle times; the runtime reports deadline misses,
  its sensor-frame-read to commands-sent latency and its wake-up lateness; once more under
  SCHED_FIFO (`--rt-priority 50`) where the machine allows it.

Wall-clock figures on a shared 2-core machine are indicative, not a specification.

    python -m bench.runtime_latency [--seconds S] [--ticks N]
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import re
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import numpy as np

from gaitspec import ir
from gaitspec.backends.runtime_build import build_runtime
from gaitspec.can import CanBinding, load_can_binding
from gaitspec.frontend import load_spec
from gaitspec.specs import bundled

from .figures import Figure, not_measured

ROOT = Path(__file__).resolve().parent.parent
SPEC_1KHZ = ROOT / "tests" / "specs" / "carry_assist_1khz.yaml"  # the 1 kHz test spec and its CAN binding
BINDING_1KHZ = ROOT / "tests" / "specs" / "can_carry_assist_1khz.yaml"
CASES = [
    ("carry_assist 100 Hz", ROOT / "spec" / "carry_assist.yaml", ROOT / "spec" / "bindings" / "can_carry_assist.yaml"),
    ("1 kHz test spec", SPEC_1KHZ, BINDING_1KHZ),
]


@dataclass
class Row:
    case: str
    transport: str
    mode: str
    ticks: int
    sent: int
    lost: int
    p50_us: float
    p99_us: float
    max_us: float
    misses: str


def _values(spec: Any, k: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for i in spec.inputs:
        if i.kind.name == "BOOL":
            out[i.name] = 1.0
        else:
            lo = i.lo if i.lo is not None else 0.0
            hi = i.hi if i.hi is not None else 1.0
            x = lo + (hi - lo) * (0.25 + 0.25 * np.sin(k / 50.0))
            out[i.name] = [x] * i.size if i.size else x
    return out


def start_runtime(binary: Path, transport: str, tick: str, extra: list[str]) -> tuple[subprocess.Popen[str], int]:
    argv = [str(binary), "--transport", transport, "--listen", "127.0.0.1:0", "--tick", tick, *extra]
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True)
    assert p.stdout is not None
    for line in p.stdout:
        if line.startswith("listening on "):
            return p, int(line.rsplit(":", 1)[1])
    raise RuntimeError("gaitspec-rt did not start")


def _bus(transport: str, port: int) -> can.BusABC:
    if transport == "socketcand":
        return can.Bus(interface="socketcand", host="127.0.0.1", port=port, channel="can0")
    return can.Bus(interface="slcan", channel=f"socket://127.0.0.1:{port}", sleep_after_open=0)


def _close(bus: can.BusABC) -> None:
    with contextlib.suppress(can.CanError):  # SLCAN writes its close command to a peer that may have gone
        bus.shutdown()


def _stop(p: subprocess.Popen[str]) -> str:
    p.terminate()
    out, _ = p.communicate(timeout=20)
    return out


def exit_stat(out: str, name: str) -> int:
    m = re.search(rf"^{name}: (\d+)", out, re.M)
    return int(m.group(1)) if m else -1


def _msg(fid: int, data: bytes) -> can.Message:
    return can.Message(arbitration_id=fid, data=data, is_extended_id=fid > 0x7FF, is_fd=len(data) > 8)


def bench_sync(case: str, binary: Path, spec: Any, b: CanBinding, transport: str, ticks: int) -> Row:
    p, port = start_runtime(binary, transport, "sync", [])
    bus = _bus(transport, port)
    rtts: list[float] = []
    sent = 0
    commands = 0
    cmd_ids = {d.command.frame_id for d in b.drives}
    try:
        for k in range(ticks):
            frames = b.encode_inputs(_values(spec, k), k)
            for f in frames:
                bus.send(_msg(*f))
            sent += len(frames)
            t0 = time.perf_counter()
            bus.send(_msg(*b.encode_sync()))
            this_tick = 0
            while this_tick < len(cmd_ids):  # the tick's commands; status and heartbeat follow
                m = bus.recv(2.0)
                if m is None:
                    break
                if m.arbitration_id in cmd_ids:
                    this_tick += 1
            if this_tick == len(cmd_ids):
                rtts.append(time.perf_counter() - t0)
            commands += this_tick
    finally:
        _close(bus)
    out = _stop(p)
    received = exit_stat(out, "frames received") - ticks  # without the SYNCs
    lost = (sent - received) + (len(cmd_ids) * ticks - commands)
    us = np.array(rtts) * 1e6
    p50, p99 = (float(x) for x in np.percentile(us, [50, 99]))
    return Row(case, transport, "sync: SYNC -> commands", ticks, sent, lost, p50, p99, float(us.max()), "-")


def bench_timer(case: str, binary: Path, spec: Any, b: CanBinding, transport: str, seconds: float,
                fifo: bool = False) -> Row:
    extra = ["--duration", str(seconds + 1.0), *(["--rt-priority", "50"] if fifo else [])]
    p, port = start_runtime(binary, transport, "timer", extra)
    bus = _bus(transport, port)
    period = 1.0 / spec.rate_hz
    sent = 0
    cmd_ids = {d.command.frame_id for d in b.drives}
    got = [0]
    done = threading.Event()

    def reader() -> None:
        while not done.is_set():
            m = bus.recv(0.05)
            if m is not None and m.arbitration_id in cmd_ids:
                got[0] += 1

    th = threading.Thread(target=reader, daemon=True)
    th.start()
    try:
        t0 = time.perf_counter()
        k = 0
        while time.perf_counter() - t0 < seconds:
            for f in b.encode_inputs(_values(spec, k), k):
                bus.send(_msg(*f))
                sent += 1
            k += 1
            time.sleep(max(0.0, t0 + k * period - time.perf_counter()))
        out = p.communicate(timeout=seconds + 20)[0]
    finally:
        done.set()
        th.join()
        _close(bus)
    lost = sent - exit_stat(out, "frames received") + exit_stat(out, "frames dropped")
    lat = re.search(r"^latency us .*: p50 (\d+) p99 (\d+) max (\d+)", out, re.M)
    p50, p99, mx = (float(x) for x in lat.groups()) if lat else (float("nan"),) * 3
    return Row(case, transport, "timer" + (" FIFO" if fifo else "") + ": frame read -> commands", exit_stat(out, "ticks"),
               sent, lost, p50, p99, mx, str(exit_stat(out, "deadline misses")))


def fifo_allowed(binary: Path) -> bool:
    res = subprocess.run([str(binary), "--rt-priority", "50", "--duration", "0.01", "--listen", "127.0.0.1:0"],
                         capture_output=True, text=True)
    return res.returncode == 0


def _size(binary: Path) -> str:
    res = subprocess.run(["size", str(binary)], capture_output=True, text=True)
    if res.returncode != 0:
        return f"{binary.stat().st_size} bytes"
    text, data, bss = res.stdout.splitlines()[1].split()[:3]
    return f"{binary.stat().st_size} bytes on disk; text {text}, data {data}, bss {bss} (static buffers, no heap)"


# ------------------------------------------------------------------ figures of `gaitspec bench`

PACED_HZ = 1000.0  # the client's tick rate for the figures: as the Open-Source Leg's drives run


@dataclass(frozen=True)
class Paced:
    ticks: int
    frames: int  # sent and received by the client
    seconds: float
    lost: int  # ticks whose commands did not all come
    p50_us: float
    p99_us: float


def paced_run(bus: can.BusABC, ticks: list[list[tuple[int, bytes]]], sync: tuple[int, bytes], cmd_ids: set[int],
              rate_hz: float) -> Paced:
    """Send each tick's sensor frames and the SYNC on absolute deadlines at `rate_hz`; the
    latency of a tick runs from its first sensor frame sent to its last drive command received."""
    period = 1.0 / rate_hz
    lat: list[float] = []
    frames = lost = 0
    sync_msg = _msg(*sync)
    msgs = [[_msg(*f) for f in fs] for fs in ticks]  # built before the clock starts, for both peers
    t_start = time.perf_counter()
    for k, tick in enumerate(msgs):
        time.sleep(max(0.0, t_start + k * period - time.perf_counter()))
        t0 = time.perf_counter()
        for msg in tick:
            bus.send(msg)
        bus.send(sync_msg)
        frames += len(tick) + 1
        need = len(cmd_ids)
        while need:
            got = bus.recv(0.5)
            if got is None:
                break
            frames += 1
            if got.arbitration_id in cmd_ids:
                need -= 1
        if need:
            lost += 1
        else:
            lat.append(time.perf_counter() - t0)
    seconds = time.perf_counter() - t_start
    us = np.array(lat or [float("nan")]) * 1e6
    p50, p99 = (float(x) for x in np.percentile(us, [50, 99]))
    return Paced(len(ticks), frames, seconds, lost, p50, p99)


def _echo_peer(sync_id: int, replies: list[tuple[int, bytes]]) -> tuple[subprocess.Popen[str], int]:
    argv = [sys.executable, "-m", f"{__package__}.echo_peer", "--sync", hex(sync_id),
            *(f"--reply={fid:#x}:{data.hex()}" for fid, data in replies)]
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True)
    assert p.stdout is not None
    line = p.stdout.readline()
    if not line.startswith("listening on "):
        raise RuntimeError("the echo peer did not start")
    return p, int(line.rsplit(":", 1)[1])


def _paced_against(p: subprocess.Popen[str], port: int, ticks: list[list[tuple[int, bytes]]], b: CanBinding,
                   cmd_ids: set[int]) -> Paced:
    bus = can.Bus(interface="socketcand", host="127.0.0.1", port=port, channel="can0", tcp_tune=True)
    try:
        return paced_run(bus, ticks, b.encode_sync(), cmd_ids, PACED_HZ)
    finally:
        _close(bus)
        _stop(p)


def _paced_figures(key: str, what: str, r: Paced, floor: Paced | None) -> list[Figure]:
    extra = "" if floor is None else f"; the echo floor: {floor.p50_us:.0f} us"
    out = [
        Figure(f"{key}.frames_per_s", f"{what}: frames per second (sent + received) at 1 kHz", r.frames / r.seconds,
               "frames/s", note=f"{r.ticks} ticks in {r.seconds:.2f} s"),
        Figure(f"{key}.latency_p50_us", f"{what}: sensor frames -> commands, p50", r.p50_us, "us", note=extra.lstrip("; ")),
        Figure(f"{key}.latency_p99_us", f"{what}: sensor frames -> commands, p99", r.p99_us, "us",
               note="" if floor is None else f"the echo floor: {floor.p99_us:.0f} us"),
        Figure(f"{key}.lost_ticks", f"{what}: ticks whose commands did not all come", float(r.lost), "ticks"),
    ]
    return out


def figures(quick: bool) -> list[Figure]:
    """The default spec's gaitspec-rt in SYNC mode over socketcand on loopback, a stock
    python-can client ticking it at 1 kHz, beside the same client against the echo peer
    (bench/echo_peer.py) in the same run. Skipped in --quick (the build alone takes seconds)."""
    keys = [("runtime.socketcand.sync_1khz", "gaitspec-rt"), ("runtime.socketcand.echo_floor", "echo floor")]
    if quick:
        why = "skipped in --quick (building the runtime takes seconds): run without --quick"
        return [not_measured(f"{k}.{f}", f"{w}: {f}", u, why)
                for k, w in keys for f, u in (("frames_per_s", "frames/s"), ("latency_p50_us", "us"),
                                              ("latency_p99_us", "us"), ("lost_ticks", "ticks"))]
    logging.getLogger("can").setLevel(logging.ERROR)
    spec: ir.Spec = load_spec(bundled("carry_assist.yaml"))
    binding_path = bundled("bindings/can_carry_assist.yaml")
    b = load_can_binding(spec, binding_path)
    n = 3000
    ticks = [b.encode_inputs(_values(spec, k), k) for k in range(n)]
    cmd_ids = {d.command.frame_id for d in b.drives}
    replies = [(fid, bytes(8)) for fid in sorted(cmd_ids)]
    with tempfile.TemporaryDirectory() as tmp:
        binary = build_runtime(spec, b, "carry_assist.yaml", "can_carry_assist.yaml", Path(tmp) / "rt").binary
        floor = _paced_against(*_echo_peer(b.encode_sync()[0], replies), ticks, b, cmd_ids)
        rt = _paced_against(*start_runtime(binary, "socketcand", "sync", []), ticks, b, cmd_ids)
    return [*_paced_figures(keys[0][0], keys[0][1], rt, floor), *_paced_figures(keys[1][0], keys[1][1], floor, None)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="timer-mode run length (default 5)")
    ap.add_argument("--ticks", type=int, default=1000, help="SYNC-mode ticks over socketcand (default 1000; SLCAN a fifth)")
    args = ap.parse_args(sys.argv[1:])
    logging.getLogger("can").setLevel(logging.ERROR)  # python-can warns of every split TCP read
    rows: list[Row] = []
    with tempfile.TemporaryDirectory() as tmp:
        for case, spec_path, binding_path in CASES:
            if not (spec_path.exists() and binding_path.exists()):
                print(f"({case}: {spec_path.relative_to(ROOT)} not present, skipped)")
                continue
            spec = load_spec(spec_path)
            b = load_can_binding(spec, binding_path)
            binary = build_runtime(spec, b, spec_path.name, binding_path.name, Path(tmp) / spec_path.stem).binary
            print(f"{case}: gaitspec-rt {_size(binary)}")
            for transport in ("socketcand", "slcan"):
                n = args.ticks if transport == "socketcand" else max(args.ticks // 5, 10)
                rows.append(bench_sync(case, binary, spec, b, transport, n))
                rows.append(bench_timer(case, binary, spec, b, transport, args.seconds))
                if transport == "socketcand" and fifo_allowed(binary):
                    rows.append(bench_timer(case, binary, spec, b, transport, args.seconds, fifo=True))
    print()
    print(f"| {'case':<20} | {'transport':<10} | {'measure':<34} | {'ticks':>6} | {'sent':>6} | {'lost':>4} | "
          f"{'p50 us':>7} | {'p99 us':>7} | {'max us':>7} | misses |")
    print(f"|{'-' * 22}|{'-' * 12}|{'-' * 36}|{'-' * 8}|{'-' * 8}|{'-' * 6}|{'-' * 9}|{'-' * 9}|{'-' * 9}|{'-' * 8}|")
    for r in rows:
        print(f"| {r.case:<20} | {r.transport:<10} | {r.mode:<34} | {r.ticks:>6} | {r.sent:>6} | {r.lost:>4} | "
              f"{r.p50_us:>7.0f} | {r.p99_us:>7.0f} | {r.max_us:>7.0f} | {r.misses:>6} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
