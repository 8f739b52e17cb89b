"""The runtime's transports against stock python-can clients over loopback: socketcand (several
clients, forwarding, refused input, a reader that never reads), SLCAN over TCP and over a pty,
and SocketCAN (frame conversion always; the live socket where the kernel has AF_CAN).

The peer is tests/c/transport_echo.c: the transport of gaitspec-rt, sending every frame it
receives back onto the bus, so each check is bit-exact in both directions."""

from __future__ import annotations

import errno
import re
import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import can
import pytest

from .runtime_procs import C_TESTS, Proc, compile_with_linux_port


@pytest.fixture(scope="module")
def echo_bin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return compile_with_linux_port(C_TESTS / "transport_echo.c", tmp_path_factory.mktemp("echo") / "transport_echo")


@pytest.fixture()
def echo(echo_bin: Path) -> Iterator[Proc]:
    p = Proc([str(echo_bin), "socketcand", "0"])
    yield p
    p.kill()


def _frames() -> list[can.Message]:
    return [
        can.Message(arbitration_id=0x123, data=bytes(range(0xA0, 0xA8)), is_extended_id=False),
        can.Message(arbitration_id=0x7FF, data=b"", is_extended_id=False),
        can.Message(arbitration_id=0x000, data=b"\x00\xff", is_extended_id=False),
        can.Message(arbitration_id=0x1ABCDEF0, data=b"\x01\x02\x03", is_extended_id=True),
        can.Message(arbitration_id=0x1FFFFFFF, data=bytes([0x5A] * 8), is_extended_id=True),
        can.Message(arbitration_id=0x00000005, data=b"\x10", is_extended_id=True),
    ]


def _key(m: can.Message) -> tuple[int, bool, bytes]:
    return (m.arbitration_id, m.is_extended_id, bytes(m.data))


def _collect(bus: can.BusABC, n: int, timeout: float = 5.0) -> list[can.Message]:
    got: list[can.Message] = []
    end = time.monotonic() + timeout
    while len(got) < n and time.monotonic() < end:
        m = bus.recv(0.1)
        if m is not None:
            got.append(m)
    return got


def _stats(out: str) -> dict[str, int]:
    m = re.search(r"rx (\d+) tx (\d+) forwarded (\d+) dropped (\d+) malformed (\d+) accepted (\d+) lost (\d+)", out)
    assert m, out
    return dict(zip(["rx", "tx", "forwarded", "dropped", "malformed", "accepted", "lost"], map(int, m.groups()), strict=True))


def _socketcand(port: int) -> can.BusABC:
    return can.Bus(interface="socketcand", host="127.0.0.1", port=port, channel="can0")


def test_socketcand_frames_both_ways_bit_exact_with_forwarding(echo: Proc) -> None:
    a, b = _socketcand(echo.port), _socketcand(echo.port)
    try:
        sent = _frames()
        for m in sent:
            a.send(m)
        # a sees each frame once (the echo); b twice (a's frame forwarded, then the echo)
        got_a = _collect(a, len(sent))
        got_b = _collect(b, 2 * len(sent))
        assert [_key(m) for m in got_a] == [_key(m) for m in sent]
        assert sorted(map(_key, got_b)) == sorted([_key(m) for m in sent] * 2)
        assert all(m.dlc == len(m.data) for m in got_a)
    finally:
        a.shutdown()
        b.shutdown()
    status, out, _ = echo.stop()
    st = _stats(out)
    assert status == 0
    assert (st["rx"], st["tx"], st["forwarded"], st["dropped"], st["malformed"]) == (6, 6, 6, 0, 0)


def test_socketcand_fd_frame_of_64_bytes(echo: Proc) -> None:
    a = _socketcand(echo.port)
    try:
        data = bytes(range(64))
        a.send(can.Message(arbitration_id=0x321, data=data, is_fd=True, is_extended_id=False))
        got = _collect(a, 1)
        assert [bytes(m.data) for m in got] == [data]
        assert got[0].arbitration_id == 0x321
    finally:
        a.shutdown()


def _raw_client(port: int) -> socket.socket:
    s = socket.create_connection(("127.0.0.1", port))
    s.settimeout(2.0)
    assert s.recv(256) == b"< hi >"
    s.sendall(b"< open can0 >")
    assert s.recv(256) == b"< ok >"
    s.sendall(b"< rawmode >")
    assert s.recv(256) == b"< ok >"
    return s


def test_socketcand_refuses_bad_lines_and_keeps_serving(echo: Proc) -> None:
    s = _raw_client(echo.port)
    bad = [
        b"< send 123 2 11 >",          # fewer bytes than LEN
        b"< send 12G 1 00 >",          # not hex
        b"< send 800 1 00 >",          # a 3-digit (standard) id above 0x7FF
        b"< send 123 9 " + b"00 " * 9 + b">",  # 9 bytes: neither classic nor an FD length
        b"< send 123 1 100 >",         # a byte of three digits
        b"< frobnicate >",             # no such command
        b"garbage",                    # text outside a message
        b"< send 123 1 " + b"0" * 400 + b" >",  # longer than any protocol message
    ]
    for line in bad:
        s.sendall(line)
    s.sendall(b"< send 1AB 2 de ad >")
    data = b""
    end = time.monotonic() + 3
    while b">" not in data and time.monotonic() < end:
        data += s.recv(4096)
    s.close()
    assert re.fullmatch(rb"< frame 1AB \d+\.\d{6} DEAD >", data), data  # only the good frame came back
    status, out, _ = echo.stop()
    st = _stats(out)
    assert status == 0
    assert st["rx"] == 1 and st["malformed"] == len(bad)


def test_socketcand_wrong_channel_is_refused(echo: Proc) -> None:
    with pytest.raises(can.CanError, match="could not open bus"):
        can.Bus(interface="socketcand", host="127.0.0.1", port=echo.port, channel="can7")


def test_socketcand_reader_that_never_reads_loses_frames_and_blocks_nothing(echo: Proc) -> None:
    slow = socket.socket()
    slow.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    slow.connect(("127.0.0.1", echo.port))
    slow.settimeout(2.0)
    assert slow.recv(256) == b"< hi >"
    slow.sendall(b"< open can0 >")
    assert slow.recv(256) == b"< ok >"
    slow.sendall(b"< rawmode >")
    assert slow.recv(256) == b"< ok >"  # and never reads again
    fast = _raw_client(echo.port)
    n = 12000
    got = bytearray()

    def read() -> None:
        end = time.monotonic() + 20
        while got.count(b">") < n and time.monotonic() < end:
            try:
                got.extend(fast.recv(65536))
            except TimeoutError:
                continue

    t = threading.Thread(target=read)
    t.start()
    payload = b"".join(b"< send %03X 8 %s >" % (k % 0x800, b" ".join(b"%x" % ((k >> s) & 0xFF) for s in range(0, 64, 8))) for k in range(n))
    fast.sendall(payload)
    t.join()
    fast.close()
    slow.close()
    assert got.count(b">") == n  # the reader that reads got every echo, in order
    ids = [int(x, 16) for x in re.findall(rb"< frame ([0-9A-F]{3}) ", bytes(got))]
    assert ids == [k % 0x800 for k in range(n)]
    status, out, _ = echo.stop()
    st = _stats(out)
    assert status == 0 and st["rx"] == n and st["dropped"] > 0  # the silent reader's copies were dropped, counted


@pytest.fixture()
def slcan_tcp(echo_bin: Path) -> Iterator[Proc]:
    p = Proc([str(echo_bin), "slcan", "0"])
    yield p
    p.kill()


def _slcan(channel: str) -> can.BusABC:
    return can.Bus(interface="slcan", channel=channel, sleep_after_open=0)


def test_slcan_over_tcp_frames_both_ways(slcan_tcp: Proc) -> None:
    bus = _slcan(f"socket://127.0.0.1:{slcan_tcp.port}")
    try:
        sent = [*_frames(), can.Message(arbitration_id=0x345, data=bytes(range(12)), is_fd=True, is_extended_id=False)]
        for m in sent:
            bus.send(m)
        got = _collect(bus, len(sent))
        assert [_key(m) for m in got] == [_key(m) for m in sent]
        assert got[-1].is_fd
    finally:
        bus.shutdown()
    status, out, _ = slcan_tcp.stop()
    st = _stats(out)
    assert status == 0 and st["rx"] == 7 and st["malformed"] == 0


def test_slcan_answers_commands_and_refuses_bad_lines(slcan_tcp: Proc) -> None:
    s = socket.create_connection(("127.0.0.1", slcan_tcp.port))
    s.settimeout(2.0)

    def ask(cmd: bytes, want: bytes) -> None:
        s.sendall(cmd)
        data = b""
        while len(data) < len(want):
            data += s.recv(64)
        assert data == want, (cmd, data)

    ask(b"S8\r", b"\r")
    ask(b"V\r", b"V1013\r")
    ask(b"O\r", b"\r")
    # too short, 9 bytes classic, data shorter than its length, no such command
    for bad in (b"t12\r", b"t1239" + b"00" * 9 + b"\r", b"t12320A\r", b"Q\r"):
        ask(bad, b"\a")
    s.sendall(b"T1ABCDEF02BEEF\r")
    data = b""
    while not data.endswith(b"\r"):
        data += s.recv(64)
    assert data == b"T1ABCDEF02BEEF\r"
    s.close()
    status, out, _ = slcan_tcp.stop()
    st = _stats(out)
    assert status == 0 and st["rx"] == 1 and st["malformed"] == 4


def test_slcan_over_a_pty(echo_bin: Path) -> None:
    p = Proc([str(echo_bin), "slcan", "pty"])
    try:
        assert p.where.startswith("/dev/pts/")
        bus = _slcan(p.where)
        try:
            sent = _frames()
            for m in sent:
                bus.send(m)
            got = _collect(bus, len(sent))
            assert [_key(m) for m in got] == [_key(m) for m in sent]
        finally:
            bus.shutdown()
        status, out, _ = p.stop()
        assert status == 0 and _stats(out)["rx"] == len(sent)
    finally:
        p.kill()


def test_socketcan_frame_conversion(tmp_path: Path) -> None:
    exe = compile_with_linux_port(C_TESTS / "socketcan_frames_test.c", tmp_path / "socketcan_frames_test")
    res = subprocess.run([str(exe)], capture_output=True, text=True)
    assert res.returncode == 0 and res.stdout.strip() == "ok", res.stdout


def _af_can_missing() -> str | None:
    try:
        socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except OSError as exc:
        if exc.errno == errno.EAFNOSUPPORT:
            return ("socket(PF_CAN, SOCK_RAW, CAN_RAW) fails with EAFNOSUPPORT (errno 97): this kernel has no "
                    "SocketCAN; the frame conversion is tested by test_socketcan_frame_conversion")
        raise
    if not Path("/sys/class/net/vcan0").exists():
        return "AF_CAN works but there is no vcan0 interface (ip link add vcan0 type vcan; ip link set up vcan0)"
    return None


@pytest.mark.skipif(_af_can_missing() is not None, reason=_af_can_missing() or "")
def test_socketcan_live_on_vcan0(echo_bin: Path) -> None:
    p = Proc([str(echo_bin), "socketcan", "vcan0"])
    try:
        bus = can.Bus(interface="socketcan", channel="vcan0")
        try:
            sent = _frames()
            for m in sent:
                bus.send(m)
            got = _collect(bus, len(sent))
            assert [_key(m) for m in got] == [_key(m) for m in sent]
        finally:
            bus.shutdown()
    finally:
        p.stop()
