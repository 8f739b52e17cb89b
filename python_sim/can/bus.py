"""Opening a python-can bus from command-line words, and the frame <-> Message conversions.

Any interface python-can supports works: `interface` and `channel` go to `can.Bus` as they
are, with extra keyword arguments from `KEY=VALUE` options (numbers and booleans converted).
For socketcand a channel `HOST:PORT[/CANIF]` is spelled out as python-can wants it
(`host`, `port`, `channel`, default CANIF `can0`), so that one `--channel` names a server, and
`tcp_tune` is on unless the options say otherwise.
"""

from __future__ import annotations

import time
from typing import Any

import can

from gaitspec.errors import UsageError


def parse_bus_options(words: list[str] | None) -> dict[str, Any]:
    """`["bitrate=1000000", "fd=true"]` -> `{"bitrate": 1000000, "fd": True}`."""
    out: dict[str, Any] = {}
    for word in words or []:
        key, eq, text = word.partition("=")
        if not eq or not key:
            raise UsageError(f"bus option '{word}': expected KEY=VALUE")
        out[key] = _option_value(text)
    return out


def _option_value(text: str) -> Any:
    low = text.lower()
    if low in ("true", "yes", "on"):
        return True
    if low in ("false", "no", "off"):
        return False
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def bus_kwargs(interface: str, channel: str, options: dict[str, Any] | None = None) -> dict[str, Any]:
    """The keyword arguments of `can.Bus` for an interface, a channel and extra options."""
    kwargs: dict[str, Any] = {"interface": interface, "channel": channel, **(options or {})}
    if interface == "socketcand" and ":" in channel and "host" not in kwargs:
        addr, _, canif = channel.partition("/")
        host, _, port = addr.rpartition(":")
        if not host or not port.isdigit():
            raise UsageError(f"socketcand channel '{channel}': expected HOST:PORT[/CANIF]")
        kwargs.update(host=host, port=int(port), channel=canif or "can0")
    if interface == "socketcand":
        # TCP_NODELAY and TCP_QUICKACK: without them a tick's frames wait for delayed ACKs (40 ms)
        kwargs.setdefault("tcp_tune", True)
    return kwargs


def open_bus(interface: str, channel: str, options: dict[str, Any] | None = None) -> can.BusABC:
    """A python-can bus; a failure to open it is the user's to fix (status 2), not a crash."""
    kwargs = bus_kwargs(interface, channel, options)
    try:
        return can.Bus(**kwargs)
    except (can.CanError, OSError, ValueError, ImportError, TypeError) as exc:
        shown = ", ".join(f"{k}={v!r}" for k, v in kwargs.items())
        raise UsageError(f"cannot open the CAN bus ({shown}): {exc}") from None


def message(frame_id: int, data: bytes, *, fd: bool = False, extended: bool = False) -> can.Message:
    """A frame to send; CAN FD is chosen for payloads over 8 bytes even if not asked."""
    return can.Message(arbitration_id=frame_id, data=data, is_extended_id=extended or frame_id > 0x7FF,
                       is_fd=fd or len(data) > 8, bitrate_switch=fd or len(data) > 8, is_rx=False)


def stamped(msg: can.Message, t0_ns: int, *, rx: bool) -> can.Message:
    """The frame stamped with seconds since `t0_ns` on this node's monotonic clock and its
    direction, for the log (in place: a received frame's own stamp is the sender's clock)."""
    msg.timestamp = (time.perf_counter_ns() - t0_ns) / 1e9
    msg.is_rx = rx
    return msg
