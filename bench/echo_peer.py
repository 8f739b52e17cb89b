"""The floor of the runtime latency benchmark: a socketcand server that does nothing but answer.

It speaks what the C runtime speaks to a python-can client over loopback (the socketcand
handshake, then `< send ... >` in and `< frame ... >` out), and on each SYNC frame answers at
once with the drive-command frames given on its command line; every other frame is read and
dropped. No decoding, no step, no supervisor: the client's code path is the same as against
gaitspec-rt, so the difference of the two is what the runtime itself adds. It runs in its own
process, as the runtime does.

    python -m gaitspec.bench.echo_peer --sync ID --reply ID:HEX [--reply ...]

prints `listening on 127.0.0.1:PORT` and serves one client.
"""

from __future__ import annotations

import argparse
import socket
import sys
import time


def _frame(fid: int, data: bytes) -> bytes:
    ident = f"{fid:08X}" if fid > 0x7FF else f"{fid:03X}"
    return f"< frame {ident} {time.time():.6f} {data.hex().upper()} >".encode("ascii")


def serve(sock: socket.socket, sync_id: int, replies: list[tuple[int, bytes]]) -> int:
    """Serve one client until it goes; the number of SYNC frames answered."""
    conn, _ = sock.accept()
    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    conn.sendall(b"< hi >")
    sync_tag = f"< send {sync_id:03X} ".encode("ascii") if sync_id <= 0x7FF else f"< send {sync_id:08X} ".encode("ascii")
    handshake = 2  # < open can0 >, < rawmode >
    buf = b""
    answered = 0
    while True:
        chunk = conn.recv(65536)
        if not chunk:
            return answered
        buf += chunk
        out = []
        while True:
            end = buf.find(b">")
            if end < 0:
                break
            msg, buf = buf[: end + 1], buf[end + 1 :]
            if handshake:
                handshake -= 1
                out.append(b"< ok >")
            elif msg.lstrip().startswith(sync_tag):
                answered += 1
                out.extend(_frame(fid, data) for fid, data in replies)
        if out:
            conn.sendall(b"".join(out))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sync", type=lambda s: int(s, 0), required=True, help="frame id of the SYNC")
    ap.add_argument("--reply", action="append", default=[], metavar="ID:HEX", help="a frame answered to each SYNC")
    args = ap.parse_args(argv)
    replies = [(int(r.split(":")[0], 0), bytes.fromhex(r.split(":")[1])) for r in args.reply]
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(("127.0.0.1", 0))
        sock.listen(1)
        print(f"listening on 127.0.0.1:{sock.getsockname()[1]}", flush=True)
        answered = serve(sock, args.sync, replies)
    print(f"sync answered: {answered}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
