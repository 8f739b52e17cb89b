"""The peers of tests/test_hostile_clients.py, each in its own process (forked) so that neither
the test's own work nor another peer's holds it back: the good client walking (stock python-can
socketcand, sending the sensor frames every tick with the enable held, reading everything the
bus carries), and a flooder sending socketcand frames at a given rate over a raw socket.

The walker re-arms like an operator: when a status frame carries a latched fault (a deadline
missed on the loaded machine, a hostile client's bad frame) it releases the enable for 15 ticks
and holds it again, so that torque flowing afterwards shows the runtime recovered."""

from __future__ import annotations

import math
import multiprocessing as mp
import socket
import time
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from multiprocessing.synchronize import Event

import can

from gaitspec.can import CanBinding

from .runtime_peer import FAULT, socketcand_bus, walk

TICK_S = 0.01
LATCHED = FAULT["OVERRUN"] | FAULT["TRANSPORT"] | FAULT["BAD_FRAME"] | FAULT["STEP_FAULT"]
REARM_TICKS = 15
CTX = mp.get_context("fork")


@dataclass
class Seen:
    """What the walker (or an observer) received, by monotonic time."""

    status: list[tuple[float, int, int, int]] = field(default_factory=list)  # (t, tick, fault bits, gait state)
    torque: list[tuple[float, float]] = field(default_factory=list)  # (t, the larger of the two commands)
    others: dict[int, int] = field(default_factory=dict)  # frames of other ids: count by id
    rearms: int = 0
    sent_ticks: int = 0

    def statuses(self, t0: float, t1: float) -> list[tuple[float, int, int, int]]:
        return [s for s in self.status if t0 <= s[0] < t1]

    def torques(self, t0: float, t1: float) -> list[float]:
        return [x for t, x in self.torque if t0 <= t < t1]

    def bits(self, t0: float, t1: float) -> int:
        b = 0
        for s in self.statuses(t0, t1):
            b |= s[2]
        return b

    def first(self, bit: int, t0: float) -> float | None:
        return next((s[0] for s in self.status if s[0] >= t0 and s[2] & bit), None)

    def delay_ms(self, t0: float, t1: float) -> tuple[float, float]:
        """Status frames over [t0, t1): (median, largest) delay in ms beyond the least seen in the
        run, from receipt time minus tick x period (the 16-bit tick unwrapped; a missed deadline
        shifts it by a period, within the bounds asserted)."""
        offs: list[tuple[float, float]] = []
        base = 0
        last = None
        for t, tick, _, _ in self.status:
            if last is not None and tick < last:
                base += 65536
            last = tick
            offs.append((t, t - (base + tick) * TICK_S))
        if not offs:
            return (0.0, 0.0)
        least = min(o for _, o in offs)
        d = sorted(1000 * (o - least) for t, o in offs if t0 <= t < t1)
        return (d[len(d) // 2], d[-1]) if d else (0.0, 0.0)


def _walker(port: int, b: CanBinding, out: Connection, stop: Event, stall: Event, hang_up: Event,
            send: bool, rearm: bool) -> None:
    bus = socketcand_bus(port)
    raw: socket.socket = bus._SocketCanDaemonBus__socket  # type: ignore[attr-defined]  # for half messages
    seen = Seen()
    status_id = b.status.message.frame_id
    cmd_ids = {d.command.frame_id for d in b.drives}
    k = 0
    released_until = -1
    stalled = False
    next_t = time.monotonic()
    try:
        while not stop.is_set():
            now = time.monotonic()
            if hang_up.is_set():
                raw.sendall(b"< send 210 2 00")  # half a message, then the connection closes
                break
            if stall.is_set() and not stalled:
                raw.sendall(b"< send 210 2 00")  # half a message, then silence (still reading)
                stalled = True
            if now >= next_t:
                if send and not stalled:
                    for fid, data in b.encode_inputs(walk(k, enable=k >= released_until), k):
                        bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
                    seen.sent_ticks += 1
                k += 1
                next_t += TICK_S
                if next_t < now - 0.1:
                    next_t = now + TICK_S  # far behind (the machine stalled us): no burst
            m = bus.recv(max(0.0, next_t - time.monotonic()))
            if m is None:
                continue
            t = time.monotonic()
            fid = m.arbitration_id
            if fid == status_id:
                st = b.decode_frame(fid, bytes(m.data)).status
                assert st is not None
                seen.status.append((t, st.tick, st.fault_bits, st.gait_state))
                if rearm and send and st.fault_bits & LATCHED and k >= released_until + 2 * REARM_TICKS:
                    released_until = k + REARM_TICKS
                    seen.rearms += 1
            elif fid in cmd_ids:
                tau = max(b.decode_commands(fid, bytes(m.data)).values())
                seen.torque.append((t, tau if math.isfinite(tau) else math.inf))
            else:
                seen.others[fid] = seen.others.get(fid, 0) + 1
    finally:
        bus.shutdown()
        out.send(seen)


class Walker:
    """The good client (send=True) or an observer that only reads (send=False), in a process."""

    def __init__(self, port: int, b: CanBinding, send: bool = True, rearm: bool = True) -> None:
        self._rx, tx = CTX.Pipe(duplex=False)
        self._stop, self.stall, self.hang_up = CTX.Event(), CTX.Event(), CTX.Event()
        self.p = CTX.Process(target=_walker, args=(port, b, tx, self._stop, self.stall, self.hang_up, send, rearm),
                             daemon=True)
        self.p.start()
        self.seen: Seen | None = None

    def finish(self) -> Seen:
        self._stop.set()
        if not self._rx.poll(20):
            self.p.kill()
            raise AssertionError("the walker did not report")
        self.seen = self._rx.recv()
        self.p.join(5)
        assert self.seen is not None
        return self.seen

    def kill(self) -> None:
        if self.p.is_alive():
            self.p.kill()


def raw_client(port: int, rawmode: bool = True, rcvbuf: int | None = None) -> socket.socket:
    """A raw TCP client of the socketcand server, through the handshake (and rawmode)."""
    s = socket.socket()
    if rcvbuf is not None:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
    s.connect(("127.0.0.1", port))
    s.settimeout(3.0)
    assert s.recv(256) == b"< hi >"
    if rawmode:
        s.sendall(b"< open can0 >")
        assert s.recv(256) == b"< ok >"
        s.sendall(b"< rawmode >")
        assert s.recv(256) == b"< ok >"
    return s


@dataclass
class Flood:
    """What a flooder did: frames sent between t_start and t_end (its disconnect follows, a
    transport fault since it sent frames)."""

    sent: int
    t_start: float
    t_end: float

    @property
    def rate(self) -> float:
        return self.sent / (self.t_end - self.t_start)


def _flooder(port: int, frames: list[bytes], rate: float, seconds: float, out: Connection) -> None:
    s = raw_client(port)
    s.settimeout(None)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    batch_s = 0.005
    per = max(1, round(rate * batch_s))
    block = b"".join(frames[i % len(frames)] for i in range(per))
    sent = 0
    t0 = time.monotonic()
    nxt = t0
    s.setblocking(False)
    while time.monotonic() - t0 < seconds:
        s.setblocking(True)
        s.sendall(block)  # blocks while the runtime's TCP window is shut: that is the back-pressure
        s.setblocking(False)
        sent += per
        try:
            while s.recv(1 << 16):  # the bus's frames forwarded to us: read and discard
                pass
        except BlockingIOError:
            pass
        nxt += batch_s
        delay = nxt - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    t_end = time.monotonic()
    s.close()
    out.send(Flood(sent, t0, t_end))


class Flooder:
    """Sends the socketcand lines `frames` (cycled) at `rate` per second for `seconds`."""

    def __init__(self, port: int, frames: list[bytes], rate: float, seconds: float) -> None:
        self._rx, tx = CTX.Pipe(duplex=False)
        self.p = CTX.Process(target=_flooder, args=(port, frames, rate, seconds, tx), daemon=True)
        self.p.start()

    def result(self, timeout: float = 30.0) -> Flood:
        if not self._rx.poll(timeout):
            self.p.kill()
            raise AssertionError("the flooder did not finish")
        got: Flood = self._rx.recv()
        self.p.join(5)
        return got


def _storm(port: int, cycles: int, out: Connection) -> None:
    ok = failed = 0
    for i in range(cycles):
        s = socket.socket()
        s.settimeout(3.0)
        try:
            s.connect(("127.0.0.1", port))
            ok += 1
            if i % 3 == 0:
                s.recv(64)  # the greeting (or the refusal)
            elif i % 3 == 1:  # an abortive close: RST instead of FIN
                s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
        except OSError:
            failed += 1
        finally:
            s.close()
    out.send((ok, failed))


def connect_storm(port: int, cycles: int) -> tuple[int, int, float]:
    """connect / close `cycles` times in a process of its own: (connected, failed, seconds)."""
    rx, tx = CTX.Pipe(duplex=False)
    p = CTX.Process(target=_storm, args=(port, cycles, tx), daemon=True)
    t0 = time.monotonic()
    p.start()
    if not rx.poll(120):
        p.kill()
        raise AssertionError("the connection storm did not finish")
    ok, failed = rx.recv()
    p.join(5)
    return int(ok), int(failed), time.monotonic() - t0
