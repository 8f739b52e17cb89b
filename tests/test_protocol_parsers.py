"""The runtime's socketcand and SLCAN parsers as pure functions (hw_runtime/linux/gs_protocol.h),
through tests/c/protocol_parse.c compiled with the runtime's warnings: python-can's own lines
give the frames they encode, the runtime's lines for a frame read back in python-can as that
frame, every documented command gets its reply and state, every documented refusal (and the
fuzzers' reproducers) is refused with the protocol's error reply and no frame."""

from __future__ import annotations

import socket
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import pytest
from can.interfaces.slcan import slcanBus
from can.interfaces.socketcand.socketcand import (
    convert_ascii_message_to_can_message,
    convert_can_message_to_ascii_message,
)

from .runtime_procs import C_TESTS, Proc, compile_with_linux_port

REFUSED, DONE, FRAME = -1, 0, 1
GREETED, OPEN, RAW = 0, 1, 2
EXTENDED, FD = 0x01, 0x02
CORPUS = Path(__file__).resolve().parent / "fuzz" / "corpus"


@dataclass(frozen=True)
class Parsed:
    result: int
    state: int
    reply: bytes
    frame: tuple[int, int, bytes] | None  # id, flags, data
    scd_line: bytes  # the runtime's `< frame ... >` for the frame
    slcan_line: bytes  # the runtime's SLCAN line for it


def _unhex(s: str) -> bytes:
    return b"" if s == "-" else bytes.fromhex(s)


@pytest.fixture(scope="module")
def parser(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return compile_with_linux_port(C_TESTS / "protocol_parse.c", tmp_path_factory.mktemp("parse") / "protocol_parse")


def _run(exe: Path, cases: list[tuple[str, int, bytes]]) -> list[Parsed]:
    stdin = "".join(f"{kind} {state} {msg.hex() or '-'}\n" for kind, state, msg in cases)
    res = subprocess.run([str(exe)], input=stdin, capture_output=True, text=True, timeout=30)
    assert res.returncode == 0, res.stdout + res.stderr
    out: list[Parsed] = []
    for line in res.stdout.splitlines():
        f = line.split()
        frame = (int(f[3], 16), int(f[4], 16), _unhex(f[6])) if len(f) > 3 else None
        if frame is not None:
            assert int(f[5]) == len(frame[2])
        out.append(
            Parsed(
                int(f[0]),
                int(f[1]),
                _unhex(f[2]),
                frame,
                _unhex(f[7]) if frame else b"",
                _unhex(f[8]) if frame else b"",
            )
        )
    assert len(out) == len(cases)
    return out


def _scd(exe: Path, state: int, *msgs: bytes) -> list[Parsed]:
    return _run(exe, [("scd", state, m) for m in msgs])


def _messages() -> list[can.Message]:
    M = can.Message
    return [
        M(arbitration_id=0x123, data=b"\x11\x22", is_extended_id=False),
        M(arbitration_id=0x7FF, data=bytes(range(8)), is_extended_id=False),
        M(arbitration_id=0x000, data=b"", is_extended_id=False),
        M(arbitration_id=0x1ABCDEF, data=b"\xbe\xef", is_extended_id=True),
        M(arbitration_id=0x1FFFFFFF, data=b"\xff" * 8, is_extended_id=True),
        M(arbitration_id=0x123, data=bytes(range(64)), is_fd=True, is_extended_id=False),
        M(arbitration_id=0x18DAF110, data=bytes(range(12)), is_fd=True, is_extended_id=True),
    ]


def _flags(m: can.Message) -> int:
    return (EXTENDED if m.is_extended_id else 0) | (FD if m.is_fd else 0)


def test_socketcand_handshake_and_commands(parser: Path) -> None:
    got = _run(
        parser,
        [
            ("scd", GREETED, b"< open can0 >"),
            ("scd", GREETED, b"< open can7 >"),
            ("scd", OPEN, b"< rawmode >"),
            ("scd", GREETED, b"< rawmode >"),
            ("scd", OPEN, b"< open can0 >"),
            ("scd", RAW, b"< rawmode >"),
            ("scd", GREETED, b"< echo >"),
            ("scd", RAW, b"< echo >"),
            ("scd", GREETED, b"< send 123 1 aa >"),
            ("scd", OPEN, b"< send 123 2 11 >"),
            ("scd", GREETED, b"garbage"),
        ],
    )
    want = [
        (DONE, OPEN, b"< ok >"),
        (REFUSED, GREETED, b"< error could not open bus >"),
        (DONE, RAW, b"< ok >"),
        (REFUSED, GREETED, b"< error unknown command >"),
        (REFUSED, OPEN, b"< error unknown command >"),
        (REFUSED, RAW, b""),  # in rawmode a line of ours would break the client's frame reader
        (DONE, GREETED, b"< echo >"),
        (DONE, RAW, b"< echo >"),
        (REFUSED, GREETED, b"< error unknown command >"),  # no frames before the bus is open
        (REFUSED, OPEN, b""),  # a bad send gets no reply in any state
        (REFUSED, GREETED, b""),  # nor does text outside `< >`
    ]
    assert [(p.result, p.state, p.reply) for p in got] == want
    assert all(p.frame is None for p in got)


def test_socketcand_python_can_lines_give_their_frames_and_ours_read_back(parser: Path) -> None:
    msgs = _messages()
    got = _scd(parser, RAW, *(convert_can_message_to_ascii_message(m).encode() for m in msgs))
    for m, p in zip(msgs, got, strict=True):
        assert p.result == FRAME and p.state == RAW and p.reply == b""
        assert p.frame == (m.arbitration_id, _flags(m), bytes(m.data))
        back = convert_ascii_message_to_can_message(p.scd_line.decode())
        assert (back.arbitration_id, back.is_extended_id, bytes(back.data)) == (
            m.arbitration_id,
            m.is_extended_id,
            bytes(m.data),
        )


def test_socketcand_refusals_leave_no_frame_and_answer_only_outside_rawmode(parser: Path) -> None:
    bad = [
        b"< send 123 2 11 >",  # fewer bytes than LEN
        b"< send 12G 1 00 >",  # not hex
        b"< send 800 1 00 >",  # a 3-digit (standard) id above 0x7FF
        b"< send 20000000 0 >",  # an extended id above 29 bits
        b"< send 123 9 " + b"00 " * 9 + b">",  # 9 bytes: neither classic nor an FD length
        b"< send 123 1 100 >",  # a byte of three digits
        b"< send 123 1 " + b"0" * 300 + b" >",  # longer than 255 characters
        b"< send 123 2 a b",  # no closing >
        b"garbage",  # text outside a message
        b"< >",
        (CORPUS / "socketcand" / "nul_in_send").read_bytes().split(b"\n")[-1],  # fuzz finding: NUL
    ]
    assert b"\0" in bad[-1]
    got = _scd(parser, RAW, *bad)
    assert [(p.result, p.state, p.reply, p.frame) for p in got] == [(REFUSED, RAW, b"", None)] * len(bad)
    # outside rawmode, a command the server does not take is answered (fuzz finding: one of
    # more than 72 tokens was refused without the reply)
    many = (CORPUS / "socketcand" / "too_many_tokens").read_bytes()
    got = _scd(parser, GREETED, b"< frobnicate >", many, b"< open can0 x >")
    assert [(p.result, p.state, p.reply) for p in got] == [(REFUSED, GREETED, b"< error unknown command >")] * 3


def _take(port: Any) -> bytes:
    """Everything written to a loop:// port so far (one read may stop early at the port's timeout)."""
    data = b""
    while port.in_waiting:
        data += port.read(port.in_waiting)
    return bytes(data)


def _slcan_lines(send: list[can.Message]) -> tuple[list[bytes], list[bytes]]:
    """What python-can's slcan bus writes: when it opens, and for each message."""
    bus = slcanBus("loop://", bitrate=1000000, sleep_after_open=0)
    try:
        opening = _take(bus.serialPortOrig)
        lines = []
        for m in send:
            bus.send(m)
            lines.append(_take(bus.serialPortOrig))
    finally:
        bus.shutdown()
    assert all(x.endswith(b"\r") for x in lines), lines
    return opening.split(b"\r")[:-1], [x[:-1] for x in lines]


def _slcan_reads(line: bytes) -> can.Message:
    """What python-can's slcan bus reads from a line of ours."""
    bus = slcanBus("loop://", sleep_after_open=0)
    try:
        _take(bus.serialPortOrig)
        bus.serialPortOrig.write(line)
        m = bus.recv(1.0)
    finally:
        bus.shutdown()
    assert m is not None
    return m


def test_slcan_python_can_lines_give_their_frames_and_ours_read_back(parser: Path) -> None:
    brs = can.Message(
        arbitration_id=0x321, data=bytes(range(20)), is_fd=True, bitrate_switch=True, is_extended_id=False
    )
    msgs = [*_messages(), brs]
    remote = can.Message(arbitration_id=0x123, is_remote_frame=True, dlc=4, is_extended_id=False)
    opening, lines = _slcan_lines([*msgs, remote])
    got = _run(parser, [("slcan", 0, x) for x in opening] + [("slcan", 1, x) for x in lines])
    assert [(p.result, p.reply) for p in got[: len(opening)]] == [(DONE, b"\r")] * len(opening)
    assert got[len(opening) - 1].state == 1  # python-can's O opened the channel
    frames = got[len(opening) :]
    for m, p in zip(msgs, frames, strict=False):
        assert p.result == FRAME and p.reply == b"" and p.state == 1
        assert p.frame == (m.arbitration_id, _flags(m), bytes(m.data))
        back = _slcan_reads(p.slcan_line)
        assert (back.arbitration_id, back.is_extended_id, back.is_fd, bytes(back.data)) == (
            m.arbitration_id,
            m.is_extended_id,
            m.is_fd,
            bytes(m.data),
        )
    assert (frames[-1].result, frames[-1].reply, frames[-1].frame) == (REFUSED, b"\a", None)  # remote frames refused


def test_slcan_commands_and_refusals(parser: Path) -> None:
    cmds = [b"O", b"L", b"C", b"S8", b"Y2", b"s011C", b"Z0", b"V", b"v", b"N", b"F", b""]
    replies = [b"\r"] * 7 + [b"V1013\r", b"v1013\r", b"NGS01\r", b"F00\r", b"\r"]
    got = _run(parser, [("slcan", 0, c) for c in cmds] + [("slcan", 1, b"C")])
    assert [p.reply for p in got[:-1]] == replies and all(p.result == DONE for p in got)
    assert [p.state for p in got] == [1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    bad = [
        b"t12",  # too short
        b"t1239" + b"00" * 9,  # 9 bytes, classic
        b"t12320A",  # data shorter than its length
        b"t1232AABBCC",  # data longer than its length
        b"t8000",  # standard id above 0x7FF
        b"T200000000",  # extended id above 29 bits
        b"d123G",  # not a DLC code
        b"r1234",
        b"R1ABCDEF00",  # remote frames
        b"Q",  # no such command
        b"\0O",
    ]
    got = _run(parser, [("slcan", 1, x) for x in bad])
    assert [(p.result, p.state, p.reply, p.frame) for p in got] == [(REFUSED, 1, b"\a", None)] * len(bad)


def test_slcan_overlong_line_is_answered_with_bel(tmp_path: Path) -> None:
    """Fuzz finding (framing target, corpus framing/slcan_crlf_overlong): a line longer than any
    SLCAN message was refused without the BEL every other refused line gets."""
    echo = compile_with_linux_port(C_TESTS / "transport_echo.c", tmp_path / "transport_echo")
    p = Proc([str(echo), "slcan", "0"])
    try:
        s = socket.create_connection(("127.0.0.1", p.port))
        s.settimeout(3.0)
        s.sendall(b"O\r")
        s.sendall(b"T" * 300 + b"\rV\r")
        want = b"\r\aV1013\r"
        data = b""
        end = time.monotonic() + 3
        while len(data) < len(want) and time.monotonic() < end:
            data += s.recv(64)
        s.close()
        assert data == want
    finally:
        p.kill()
