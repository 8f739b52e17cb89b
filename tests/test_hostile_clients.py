"""Hostile and broken clients against gaitspec-rt as `gaitspec build` makes it, in timer mode at
100 Hz, while a good client walks (stock python-can socketcand, the sensor frames every tick,
the enable held): each gets its defined reaction (refused with the protocol's error reply,
dropped with a counter, disconnected after a stated bound), counted in the exit report; the
tick goes on (status frames keep coming to the good client); torque goes to the safe state when
the sensor stream it needs is lost. The limits are in hw_runtime/linux/gs_transport.h; the
reactions in docs/runtime.md, "Hostile and broken clients".

The machine is shared: where scheduling is involved (status gaps, deadline misses, faults a
late tick latches) the tests assert bounds, not zero."""

from __future__ import annotations

import contextlib
import itertools
import re
import socket
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np
import pandas as pd
import pytest

from gaitspec.can import CanBinding, load_can_binding
from gaitspec.frontend import load_spec
from gaitspec.sim.native.rtlog import read_runtime_log

from .hostile_peers import TICK_S, Flooder, Seen, Walker, connect_storm, raw_client
from .runtime_peer import FAULT, build_rt, socketcand_bus, walk
from .runtime_procs import Proc

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "spec" / "carry_assist.yaml"
BINDING = ROOT / "spec" / "bindings" / "can_carry_assist.yaml"
HOSTILE_BITS = FAULT["TRANSPORT"] | FAULT["BAD_FRAME"]  # what a hostile client must not cause, unless said
LINE_RATE = 17000  # frames/s: 1 Mbit/s classic CAN carries 8,000 to 17,000


@pytest.fixture(scope="module")
def rt_bin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_rt(tmp_path_factory.mktemp("rt"), SPEC, BINDING)


@pytest.fixture(scope="module")
def binding() -> CanBinding:
    return load_can_binding(load_spec(SPEC), BINDING)


class Rt(Proc):
    """gaitspec-rt in timer mode with its per-tick log."""

    def __init__(self, rt_bin: Path, log: Path, *extra: str) -> None:
        super().__init__([str(rt_bin), "--tick", "timer", "--listen", "127.0.0.1:0", "--log", str(log), *extra])
        self.log = log


def _start_rt(rt_bin: Path, log: Path, *extra: str) -> Rt:
    return Rt(rt_bin, log, *extra)


@pytest.fixture()
def rt(rt_bin: Path, tmp_path: Path) -> Iterator[Rt]:
    p = _start_rt(rt_bin, tmp_path / "rt.gsrt")
    yield p
    p.kill()


@pytest.fixture()
def walker(rt: Rt, binding: CanBinding) -> Iterator[Walker]:
    w = Walker(rt.port, binding)
    _wait_torque(w, rt)
    yield w
    w.kill()


def _wait_torque(w: Walker, rt: Rt) -> None:
    """A stride and a half of walking first: the gait machine needs a stance to assist."""
    time.sleep(1.5)
    assert w.p.is_alive() and rt.p.poll() is None


def _report(out: str) -> dict[str, int]:
    """The exit report's counters by name."""
    pats = {
        "ticks": r"^ticks: (\d+)$",
        "received": r"^frames received: (\d+)$",
        "dropped": r"^frames dropped: (\d+)$",
        "malformed": r"^frames malformed: (\d+) ",
        "unknown": r"unknown ids: (\d+),",
        "forwarded": r"forwarded: (\d+)$",
        "dropped_ring": r"rx ring full (\d+),",
        "dropped_out": r"output full (\d+),",
        "dropped_forward": r"forwarded copies and replies (\d+)$",
        "overlong": r"^messages over-long: (\d+) ",
        "accepted": r"^clients: accepted (\d+),",
        "closed": r"^clients: .* closed (\d+),",
        "refused_full": r"slots full (\d+),",
        "refused_rate": r"accept rate (\d+)\)",
        "closed_handshake": r"no handshake (\d+),",
        "closed_partial": r"unfinished message (\d+),",
        "closed_stalled": r"stalled reader (\d+)$",
        "misses": r"^deadline misses: (\d+)$",
        "params_applied": r"^params: applied (\d+),",
        "params_refused": r"^params: applied \d+, refused (\d+)$",
    }
    got: dict[str, int] = {}
    for name, pat in pats.items():
        m = re.search(pat, out, re.M)
        assert m, f"{name} not in the report:\n{out}"
        got[name] = int(m.group(1))
    return got


@dataclass
class Run:
    """The exit report's counters and the runtime's per-tick log, its times on the test's clock."""

    rep: dict[str, int]
    log: pd.DataFrame  # one row per tick; column t: the tick's wake-up, on time.monotonic()

    def __getitem__(self, name: str) -> int:
        return self.rep[name]

    def reaction(self, bit: int, after: float) -> float:
        """Seconds from `after` to the first tick carrying the fault bit."""
        rows = self.log[(self.log["t"] >= after) & ((self.log["fault_bits"] & bit) != 0)]
        assert len(rows), f"no tick after the event carries {bit:#x}"
        return float(rows["t"].iloc[0]) - after

    def torque(self, t0: float, t1: float) -> np.ndarray:
        rows = self.log[(self.log["t"] >= t0) & (self.log["t"] < t1)]
        tau: np.ndarray = np.maximum(rows["tau_l"].to_numpy(), rows["tau_r"].to_numpy())
        return tau

    def bits(self, t0: float, t1: float) -> int:
        rows = self.log[(self.log["t"] >= t0) & (self.log["t"] < t1)]
        return int(np.bitwise_or.reduce(rows["fault_bits"].to_numpy(), initial=0))


def _stop(rt: Rt, seen: Seen, late_p90_us: float = 10000) -> Run:
    status, out, err = rt.stop()
    assert status == 0, (out, err)
    rep = _report(out)
    # the tick went on: every 10 ms period ran or was counted missed, and misses stay a minority
    assert rep["misses"] <= 0.2 * rep["ticks"], rep
    log = read_runtime_log(rt.log)
    assert len(log) == rep["ticks"]
    # the runtime's clock on ours: a status frame is received after its tick woke, so the least
    # (receipt - time_us) over the run is the offset (plus the least transit, some 0.1 ms)
    time_us = dict(zip(log["tick"].to_numpy().tolist(), log["time_us"].to_numpy().tolist(), strict=True))
    offset = min(t - time_us[k] / 1e6 for t, k, _, _ in seen.status if k in time_us)
    log["t"] = offset + log["time_us"].to_numpy() / 1e6
    late = log["late_us"].to_numpy()
    print(f"report: {rep}")
    print(f"tick: {rep['ticks']} ticks, {rep['misses']} missed; wake-up late p50 {np.percentile(late, 50):.0f} "
          f"p99 {np.percentile(late, 99):.0f} max {late.max()} us; exec max {log['exec_us'].max()} us")
    assert np.percentile(late, 90) < late_p90_us, "the tick woke late"
    return Run(rep, log)


def _tick_kept(seen: Seen, run: Run, t0: float, t1: float) -> None:
    """The tick went on over [t0, t1): every period ran or was counted missed (the runtime's
    log), and every status frame it sent reached the good client, none lost to the others'
    traffic (late at most by the client's own backlog)."""
    rows = run.log[(run.log["t"] >= t0) & (run.log["t"] < t1)]
    assert len(rows) >= 0.8 * (t1 - t0) / TICK_S, f"{len(rows)} ticks in {t1 - t0:.2f} s"
    ticks = sorted({s[1] for s in seen.status})
    ran = set(run.log["tick"].to_numpy().tolist())
    missing = [k for k in range(ticks[0], ticks[-1] + 1) if k in ran and k not in ticks]
    assert not missing, f"status frames of {len(missing)} ticks never reached the good client"
    st = seen.statuses(t0, t1)
    gaps = [b[0] - a[0] for a, b in itertools.pairwise(st)]
    assert max(gaps) < 0.5, f"a gap of {max(gaps):.3f} s between status frames"
    print(f"tick over {t1 - t0:.2f} s: {len(rows) / (t1 - t0):.0f} ticks/s in the log; status frames to the good "
          f"client {len(st) / (t1 - t0):.0f}/s, largest gap {1000 * max(gaps):.0f} ms, delay (p50, max) ms "
          f"{tuple(round(x) for x in seen.delay_ms(t0, t1))}")


def _flows(run: Run, t0: float, t1: float) -> None:
    """The runtime's commands over [t0, t1) (its log): within [0, K_myo max] and assisting."""
    tq = run.torque(t0, t1)
    assert len(tq) and ((tq >= 0.0) & (tq <= 40.0)).all()
    assert tq.max() > 1.0, f"no torque over {t1 - t0:.1f} s (faults {run.bits(t0, t1):#x})"


def _safe(run: Run, bit: int, t_event: float, bound: float, until: float | None = None) -> float:
    """The fault bit within `bound` s of the event, zero torque from that tick until `until`
    (default: 100 ms on, before the walker could have re-armed)."""
    r = run.reaction(bit, t_event)
    assert r <= bound, f"{bit:#x} came {1000 * r:.0f} ms after the event"
    tq = run.torque(t_event + r, until if until is not None else t_event + r + 0.1)
    assert len(tq) and (tq == 0.0).all(), "torque while the fault held"
    print(f"reaction {bit:#x}: {1000 * r:.0f} ms")
    return r


def _cpu_s(p: subprocess.Popen[str]) -> float:
    """CPU seconds the process used so far (user + system)."""
    fields = Path(f"/proc/{p.pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / 100.0  # utime, stime in clock ticks (USER_HZ 100)


def _fd_count(p: subprocess.Popen[str]) -> int:
    return len(list(Path(f"/proc/{p.pid}/fd").iterdir()))


def _rss_kb(p: subprocess.Popen[str]) -> int:
    m = re.search(r"^VmRSS:\s+(\d+) kB", Path(f"/proc/{p.pid}/status").read_text(), re.M)
    assert m
    return int(m.group(1))


def _wait_eof(s: socket.socket, timeout: float) -> float:
    """Seconds until the runtime closed s (reading and discarding what comes before)."""
    t0 = time.monotonic()
    s.settimeout(0.1)
    while time.monotonic() - t0 < timeout:
        try:
            if s.recv(65536) == b"":
                return time.monotonic() - t0
        except TimeoutError:
            continue
        except ConnectionResetError:
            return time.monotonic() - t0
    raise AssertionError(f"not closed within {timeout} s")


def _send_line(fid: int, data: bytes) -> bytes:
    return b"< send %03X %X %s >" % (fid, len(data), b" ".join(b"%02X" % x for x in data))


def test_listens_on_loopback_by_default_and_another_address_needs_allow_remote(rt_bin: Path) -> None:
    p = Proc([str(rt_bin), "--tick", "timer", "--listen", "127.0.0.1:0"])
    try:
        assert p.where.startswith("127.0.0.1:")
        assert any(line.startswith("loopback only: other hosts cannot connect") for line in p.head)
        # an address of this machine that is not loopback (where it has one) reaches nothing
        try:
            probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            probe.connect(("192.0.2.1", 9))  # no packet is sent: it only picks the outgoing address
            local = probe.getsockname()[0]
            probe.close()
        except OSError:
            local = "127.0.0.1"
        if not local.startswith("127."):
            with pytest.raises(OSError):
                socket.create_connection((local, p.port), timeout=2).close()
        assert p.stop()[0] == 0
    finally:
        p.kill()
    res = subprocess.run([str(rt_bin), "--listen", "0.0.0.0:0"], capture_output=True, text=True, timeout=10)
    assert res.returncode == 2 and "needs --allow-remote" in res.stderr and res.stdout == ""
    p = Proc([str(rt_bin), "--tick", "timer", "--listen", "0.0.0.0:0", "--allow-remote"])
    try:
        assert any(line.startswith("reachable from other hosts (--allow-remote)") for line in p.head)
        bus = socketcand_bus(p.port)  # served, as on loopback
        bus.shutdown()
        status, _, err = p.stop()
        assert status == 0 and "warning: listening on 0.0.0.0:" in err and "anyone who reaches it" in err
    finally:
        p.kill()


def test_garbage_is_refused_counted_and_a_bad_frame_fault(rt: Rt, walker: Walker) -> None:
    g = raw_client(rt.port, rawmode=False)
    g.sendall(b"< frobnicate >")  # before rawmode: the protocol's error reply
    assert g.recv(256) == b"< error unknown command >"
    g.sendall(b"< open can0 >")
    assert g.recv(256) == b"< ok >"
    g.sendall(b"< rawmode >")
    assert g.recv(256) == b"< ok >"
    t_bad = time.monotonic()
    bad = [b"< send 123 2 11 >", b"< send 12G 1 00 >", b"< \x00\xff\xfe >", b"<<<>", b"< send 800 1 00 >"]
    for line in bad:
        g.sendall(line)
    g.sendall(bytes(range(1, 256)).replace(b"<", b"").replace(b">", b""))  # binary junk outside a message
    time.sleep(2.5)  # the walker sees the fault, releases the enable, holds it again
    t_end = time.monotonic()
    seen = walker.finish()
    g.close()
    rep = _stop(rt, seen)
    assert rep["malformed"] >= len(bad) + 2 and rep["unknown"] == 0  # refused, none of it taken as a frame
    _safe(rep, FAULT["BAD_FRAME"], t_bad, 0.05)  # the next tick; zero torque while latched
    assert seen.rearms >= 1
    _flows(rep, t_end - 0.8, t_end)  # the enable released and held again: assistance back
    _tick_kept(seen, rep, t_bad, t_end)


def test_half_line_then_silence_is_closed_after_its_bound(rt: Rt, walker: Walker) -> None:
    h = raw_client(rt.port)
    t0 = time.monotonic()
    h.sendall(b"< send 7AB 8 11 22")  # and nothing more
    waited = _wait_eof(h, 5.0)
    assert 0.9 <= waited <= 2.5  # GS_TR_PARTIAL_NS (1 s), checked at each poll
    h.close()
    time.sleep(0.5)
    t1 = time.monotonic()
    seen = walker.finish()
    rep = _stop(rt, seen)
    assert rep["closed_partial"] == 1 and rep["malformed"] == 0
    assert rep.bits(t0, t1) & HOSTILE_BITS == 0  # it never put a frame on the bus: no fault
    assert 0x7AB not in seen.others
    _tick_kept(seen, rep, t0, t1)
    _flows(rep, t0, t1)


def test_half_line_then_disconnect_is_discarded(rt: Rt, walker: Walker) -> None:
    t0 = time.monotonic()
    for _ in range(10):
        h = raw_client(rt.port)
        h.sendall(b"< send 7AB 8 11 22")
        h.close()
    time.sleep(1.0)
    t1 = time.monotonic()
    seen = walker.finish()
    rep = _stop(rt, seen)
    assert rep["accepted"] == 11 and rep["closed"] == 11 and rep["closed_partial"] == 0  # 10 and the walker
    assert rep["malformed"] == 0 and 0x7AB not in seen.others  # the half message died with its connection
    assert rep.bits(t0, t1) & HOSTILE_BITS == 0
    _tick_kept(seen, rep, t0, t1)
    _flows(rep, t0, t1)


def test_walking_client_stalled_mid_message_goes_safe(rt: Rt, binding: CanBinding, walker: Walker) -> None:
    obs = Walker(rt.port, binding, send=False)
    time.sleep(0.5)
    t0 = time.monotonic()
    walker.stall.set()  # half a message, then it sends nothing more (and still reads)
    time.sleep(2.0)
    t1 = time.monotonic()
    seen = obs.finish()
    walker.finish()
    rep = _stop(rt, seen)
    _safe(rep, FAULT["STEP_FAULT"], t0, 0.08, t1)  # its inputs stale (30 ms): the step's fault, zero torque
    r = _safe(rep, FAULT["TRANSPORT"], t0, 1.3, t1)  # closed at the 1 s bound: a transport fault too
    assert r >= 0.95
    assert rep["closed_partial"] == 1
    _tick_kept(seen, rep, t0, t1)


def test_walking_client_disconnect_goes_safe(rt: Rt, binding: CanBinding, walker: Walker) -> None:
    obs = Walker(rt.port, binding, send=False)
    time.sleep(0.5)
    t0 = time.monotonic()
    walker.hang_up.set()  # half a message, then the connection closes
    walker.finish()
    time.sleep(1.0)
    t1 = time.monotonic()
    seen = obs.finish()
    rep = _stop(rt, seen)
    _safe(rep, FAULT["TRANSPORT"], t0, 0.06, t1)
    assert rep["malformed"] == 0  # the half message is not a bad frame: it went with its connection
    _tick_kept(seen, rep, t0, t1)


def test_a_1mb_line_is_refused_whole_with_memory_bounded(rt: Rt, walker: Walker) -> None:
    rss0 = _rss_kb(rt.p)
    h = raw_client(rt.port)
    t0 = time.monotonic()
    h.sendall(b"< send 123 8 " + b"0" * (1 << 20) + b" >")
    h.sendall(_send_line(0x7AB, b"\x5a"))  # the same connection is still served
    endless = raw_client(rt.port)
    with contextlib.suppress(ConnectionResetError):  # closed before it was all sent
        endless.sendall(b"< send 123 8 " + b"1" * (1 << 20))  # a megabyte with no end: skipped, then closed
    waited = _wait_eof(endless, 5.0)
    time.sleep(1.5)  # the walker re-arms after the bad-frame fault
    t1 = time.monotonic()
    rss1 = _rss_kb(rt.p)
    seen = walker.finish()
    h.close()
    endless.close()
    rep = _stop(rt, seen)
    assert rep["overlong"] == 2 and rep["malformed"] == 2 and rep["closed_partial"] == 1
    assert waited <= 3.0
    assert seen.others.get(0x7AB) == 1
    assert rss1 - rss0 < 512, f"resident memory grew {rss1 - rss0} kB"  # the line was never held
    _safe(rep, FAULT["BAD_FRAME"], t0, 0.3)
    _tick_kept(seen, rep, t0, t1)
    _flows(rep, t1 - 0.8, t1)


def test_connect_disconnect_storm_leaks_no_fd_and_the_tick_goes_on(rt: Rt, walker: Walker) -> None:
    time.sleep(0.3)
    fds0 = _fd_count(rt.p)
    t0 = time.monotonic()
    ok, failed, secs = connect_storm(rt.port, 3000)
    time.sleep(2.5)  # connections still open past the handshake bound are closed by now
    t1 = time.monotonic()
    fds1 = _fd_count(rt.p)
    seen = walker.finish()
    rep = _stop(rt, seen)
    assert ok + failed == 3000 and failed <= 30
    assert fds1 == fds0, f"{fds1 - fds0} descriptors leaked"
    # every connection was served or refused at once: above the accept rate (200/s) refused
    assert rep["accepted"] - 1 + rep["refused_rate"] + rep["refused_full"] == ok
    assert rep["accepted"] - 1 <= 16 + 200 * (secs + 0.5) and rep["refused_rate"] > 0
    print(f"storm: {ok} connections in {secs:.2f} s, {rep['accepted'] - 1} accepted, {rep['refused_rate']} refused")
    assert rep.bits(t0, t1) & HOSTILE_BITS == 0
    _tick_kept(seen, rep, t0, t1)
    _flows(rep, t0, t1)


def test_two_clients_are_both_served_with_frames_forwarded(rt: Rt, binding: CanBinding, walker: Walker) -> None:
    other = socketcand_bus(rt.port)
    t0 = time.monotonic()
    try:
        for _ in range(10):
            other.send(can.Message(arbitration_id=0x7AB, data=b"\x01\x02", is_extended_id=False))
        ids: dict[int, int] = {}
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            m = other.recv(0.05)
            if m is not None:
                ids[m.arbitration_id] = ids.get(m.arbitration_id, 0) + 1
    finally:
        t_gone = time.monotonic()
        other.shutdown()
    time.sleep(0.2)
    t1 = time.monotonic()
    seen = walker.finish()
    rep = _stop(rt, seen)
    emg_id = binding.inputs["emg"].message.frame_id
    assert ids.get(emg_id, 0) >= 100  # the walker's sensor frames, forwarded as on a bus
    assert ids.get(binding.status.message.frame_id, 0) >= 100  # and the runtime's frames
    assert seen.others.get(0x7AB) == 10  # the other client's frames reached the walker
    assert rep["forwarded"] >= 10 + ids[emg_id] and rep["unknown"] == 10
    assert rep.bits(t0, t1) & FAULT["BAD_FRAME"] == 0
    _safe(rep, FAULT["TRANSPORT"], t_gone, 0.05)  # it sent frames: its leaving is a transport fault
    _tick_kept(seen, rep, t0, t1)


def test_slots_full_refused_and_silent_connections_closed(rt: Rt, walker: Walker) -> None:
    silent = [socket.create_connection(("127.0.0.1", rt.port)) for _ in range(7)]  # 8 slots: the walker + 7
    for s in silent:
        s.settimeout(3.0)
        assert s.recv(64) == b"< hi >"
    t0 = time.monotonic()
    ninth = socket.create_connection(("127.0.0.1", rt.port))
    ninth.settimeout(3.0)
    assert ninth.recv(64) == b"< error too many clients >"
    assert _wait_eof(ninth, 2.0) < 1.0
    waited = [_wait_eof(s, 4.0) for s in silent]  # no handshake within 2 s: closed
    assert max(waited) <= 3.0
    later = raw_client(rt.port)  # a slot is free again
    later.close()
    time.sleep(0.3)
    t1 = time.monotonic()
    seen = walker.finish()
    for s in [*silent, ninth]:
        s.close()
    rep = _stop(rt, seen)
    assert rep["refused_full"] == 1 and rep["closed_handshake"] == 7
    assert rep.bits(t0, t1) & HOSTILE_BITS == 0
    _tick_kept(seen, rep, t0, t1)
    _flows(rep, t0, t1)


def test_reader_that_never_reads_loses_frames_then_is_closed(rt: Rt, walker: Walker) -> None:
    slow = raw_client(rt.port, rcvbuf=4096)  # and it never reads again
    t0 = time.monotonic()
    chatter = Flooder(rt.port, [_send_line(0x7AC, bytes(8))], 4000, 6.0)  # fills its buffers in seconds
    closed_at = None
    slow.setblocking(False)
    end = time.monotonic() + 8.0
    while time.monotonic() < end and closed_at is None:
        time.sleep(0.1)
        # peek without reading: the runtime closing it shows as a reset on a send
        try:
            slow.send(b" ")
        except (BrokenPipeError, ConnectionResetError):
            closed_at = time.monotonic()
    t_chat = chatter.result().t_end
    t1 = time.monotonic()
    seen = walker.finish()
    slow.close()
    rep = _stop(rt, seen)
    assert closed_at is not None, "the reader that never reads was not closed"
    assert rep["closed_stalled"] == 1 and rep["dropped"] > 0 and rep["dropped_forward"] > 0
    assert rep["dropped"] == rep["dropped_ring"] + rep["dropped_out"] + rep["dropped_forward"]
    assert rep.bits(t0, t_chat) & HOSTILE_BITS == 0  # nobody else blocked, nothing faulted
    assert closed_at - t0 < 7.0
    print(f"the reader that never reads: closed {closed_at - t0:.1f} s after it stopped")
    _tick_kept(seen, rep, t0, t1)
    _flows(rep, t0, t_chat)


@pytest.mark.parametrize("sched", ["default", "fifo"])
def test_flood_of_unknown_ids_at_line_rate(rt_bin: Path, binding: CanBinding, tmp_path: Path, sched: str) -> None:
    """Under the default scheduler the test's own Python peers (the walker parsing every copy)
    load both cores and the tick's wake-ups suffer: bounds only. Under SCHED_FIFO, as a
    controller runs (--rt-priority), the same flood leaves the tick on time."""
    rt = _start_rt(rt_bin, tmp_path / "rt.gsrt", *(["--rt-priority", "10"] if sched == "fifo" else []))
    walker = Walker(rt.port, binding)
    try:
        _wait_torque(walker, rt)
        t0 = time.monotonic()
        cpu0 = _cpu_s(rt.p)
        flood = Flooder(rt.port, [_send_line(0x7A0 + i, bytes([i] * 8)) for i in range(8)], LINE_RATE, 3.0)
        f = flood.result()
        cpu = (_cpu_s(rt.p) - cpu0) / (time.monotonic() - t0)
        time.sleep(0.3)
        t1 = time.monotonic()
        seen = walker.finish()
        # wake-up bounds only (a shared machine's scheduler, even under SCHED_FIFO, measured
        # p90 0.2-2 ms); the claim under FIFO is the misses bound below
        rep = _stop(rt, seen, late_p90_us=20000 if sched == "default" else 5000)
    finally:
        walker.kill()
        rt.kill()
    print(f"flood {f.rate:.0f} frames/s; the runtime's CPU {100 * cpu:.0f} % of a core")
    assert f.rate >= 8000, f"the flood reached only {f.rate:.0f} frames/s"
    assert cpu < 0.5  # bounded work per frame: the flood does not eat the controller
    assert rep["unknown"] == f.sent and rep["dropped_ring"] == 0  # every frame taken, TCP paced the sender
    got = sum(n for fid, n in seen.others.items() if 0x7A0 <= fid < 0x7A8)
    assert got > 0 and rep["forwarded"] + rep["dropped_forward"] >= f.sent  # each copy forwarded or counted dropped
    assert rep.bits(t0, f.t_end) & HOSTILE_BITS == 0
    if sched == "fifo":  # on time (the walker, at the default priority, may still come late: a step fault)
        assert rep["misses"] <= 3 and rep.bits(t0, f.t_end) & FAULT["OVERRUN"] == 0
    _tick_kept(seen, rep, t0, t1)
    _flows(rep, t0, f.t_end)


def test_flood_of_sensor_ids_at_line_rate(rt: Rt, binding: CanBinding, walker: Walker) -> None:
    emg_id = binding.inputs["emg"].message.frame_id
    emg = next(data for fid, data in binding.encode_inputs(walk(0), 0) if fid == emg_id)
    t_clean = time.monotonic()
    time.sleep(1.0)
    t0 = time.monotonic()
    # the walker's own EMG value, at line rate: the commands must stay what they are without it
    flood = Flooder(rt.port, [_send_line(emg_id, emg)], LINE_RATE, 3.0)
    good = flood.result()
    t1 = good.t_end
    # then the same id with a wrong length: every one refused by the glue, zero torque (safe)
    bad = Flooder(rt.port, [_send_line(emg_id, emg[:1])], LINE_RATE, 1.0)
    wrong = bad.result()
    t2 = wrong.t_end
    time.sleep(2.0)  # re-armed
    t3 = time.monotonic()
    seen = walker.finish()
    rep = _stop(rt, seen, late_p90_us=20000)  # the test's own peers load both cores (see above)
    print(f"flood {good.rate:.0f}, wrong length {wrong.rate:.0f} frames/s")
    assert good.rate >= 8000 and wrong.rate >= 8000, (good.rate, wrong.rate)
    assert rep["received"] >= good.sent + wrong.sent and rep["dropped_ring"] == 0
    assert rep.bits(t0, t1) & HOSTILE_BITS == 0
    # every walking tick without a fault (a late tick or a late walker may latch one on this
    # machine, and the walker then releases the enable a moment) commands what the clean walk
    # commanded in that gait state: the flood changed nothing
    log = rep.log
    walking = ((log["fault_bits"] == 0) & log["state_gait"].isin([1, 2, 3])).to_numpy()
    rows = list(zip(log["state_gait"].to_numpy().tolist(), np.round(log["tau_l"].to_numpy(), 3).tolist(),
                    np.round(log["tau_r"].to_numpy(), 3).tolist(), log["t"].to_numpy().tolist(), walking, strict=True))
    clean: dict[int, set[tuple[float, float]]] = {}
    for state, tl, tr, t, w in rows:
        if w and t_clean <= t < t0:
            clean.setdefault(state, set()).add((tl, tr))
    during = [(state, (tl, tr)) for state, tl, tr, t, w in rows if w and t0 <= t < t1]
    assert len(clean) == 3 and all(len(v) == 1 for v in clean.values()), clean  # one command pair per state
    assert len(during) >= 20, len(during)  # not a vacuous check
    assert all(pair in clean[state] for state, pair in during), (set(during), clean)
    print(f"sensor flood: {len(during)} walking ticks without a fault compared, commands by state {clean}")
    _safe(rep, FAULT["BAD_FRAME"], wrong.t_start, 0.05, t2)  # the first wrong length: zero torque, latched
    _tick_kept(seen, rep, t0, t3)
    _flows(rep, t3 - 0.8, t3)


def test_parameter_change_while_walking_is_refused_and_acked_locked(rt: Rt, binding: CanBinding) -> None:
    """A client changing a parameter mid-walk: only the live K_myo within its range applies; any
    other parameter is refused while the enable is held, acked -3 with the value in effect."""
    walker = Walker(rt.port, binding, rearm=False)  # the enable held throughout
    tool = socketcand_bus(rt.port)
    ack_id = binding.param_ack.message.frame_id
    try:
        _wait_torque(walker, rt)

        def request(name: str, value: float) -> tuple[int, int, float]:
            fid, data = binding.encode_param_set(name, value)
            tool.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
            end = time.monotonic() + 3.0
            while time.monotonic() < end:
                m = tool.recv(0.1)
                if m is not None and m.arbitration_id == ack_id:
                    return binding.decode_param_ack(bytes(m.data))
            raise AssertionError(f"no acknowledgement for {name}")

        t0 = time.monotonic()
        locked = request("k_double", 0.75)
        live = request("k_myo", 12.5)
        beyond = request("k_myo", 99.0)
        t1 = time.monotonic()
        seen = walker.finish()
    finally:
        walker.kill()
        tool.shutdown()
    rep = _stop(rt, seen)
    assert locked == (binding.param_index("k_double"), -3, 0.5)  # ELOCKED, the default still in effect
    assert live == (binding.param_index("k_myo"), 0, 12.5)
    assert beyond == (binding.param_index("k_myo"), -2, 12.5)  # out of range: refused whatever the state
    assert rep.bits(t0, t1) & FAULT["PARAM_REFUSED"]
    assert (rep["params_applied"], rep["params_refused"]) == (1, 2)
    assert (rep.log[(rep.log["t"] >= t0) & (rep.log["t"] < t1)]["enable"] == 1).all()  # locked, as it was


def test_slcan_serves_one_host_and_refuses_another(rt_bin: Path) -> None:
    p = Proc([str(rt_bin), "--transport", "slcan", "--listen", "127.0.0.1:0", "--tick", "timer"])
    try:
        host = socket.create_connection(("127.0.0.1", p.port))
        host.settimeout(3.0)
        host.sendall(b"O\r")
        assert host.recv(1) == b"\r"
        second = socket.create_connection(("127.0.0.1", p.port))
        second.settimeout(3.0)
        assert second.recv(16) == b"\a"  # BEL, SLCAN's error reply, then closed
        assert _wait_eof(second, 2.0) < 1.0
        host.sendall(b"t7AB15A\r")  # the first host still served: its frame taken
        time.sleep(0.3)
        second.close()
        status, out, _ = p.stop()
        host.close()
    finally:
        p.kill()
    rep = _report(out)
    assert status == 0 and rep["refused_full"] == 1 and rep["unknown"] == 1 and rep["accepted"] == 1
