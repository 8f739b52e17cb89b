"""CubeMars AK drives in "MIT mode": the frame layout as the drive's firmware documents it.

Command (8 bytes, to the motor's id), big-endian bit-packed:
    byte 0-1   p_des  16 bits      byte 3 low nibble + byte 4   kp  12 bits
    byte 2 + byte 3 high nibble    v_des 12 bits
    byte 5 + byte 6 high nibble    kd    12 bits
    byte 6 low nibble + byte 7     t_ff  12 bits
Reply (8 bytes, on the master id): byte 0 motor id, bytes 1-2 position p16, byte 3 + high
nibble of byte 4 velocity v12, low nibble of byte 4 + byte 5 torque t12, byte 6 temperature,
byte 7 error code.
A value x in [lo, hi] travels as the unsigned code round((x - lo) * (2^bits - 1) / (hi - lo)),
which is a DBC signal with scale (hi - lo) / (2^bits - 1) and offset lo. (The vendor's sample
code truncates instead of rounding; the two differ by at most one code.)
Special frames on the command id: seven 0xFF bytes and then 0xFC enter motor mode, 0xFD exits
it, 0xFE makes the present position the zero.

This module packs by hand, from the layout above, independently of cantools: the tests check
the DBC's AK messages and the generated C against it.
"""

from __future__ import annotations

from dataclasses import dataclass

ENTER = bytes([0xFF] * 7 + [0xFC])
EXIT = bytes([0xFF] * 7 + [0xFD])
ZERO = bytes([0xFF] * 7 + [0xFE])

# Torque-only use: position and velocity targets and both gains are zero.
KP_RANGE = (0.0, 500.0)
KD_RANGE = (0.0, 5.0)

# (signal role, first bit counted from the MSB of byte 0, width) of the command and reply.
COMMAND_LAYOUT = (("p", 0, 16), ("v", 16, 12), ("kp", 28, 12), ("kd", 40, 12), ("t", 52, 12))
REPLY_LAYOUT = (("id", 0, 8), ("p", 8, 16), ("v", 24, 12), ("t", 36, 12), ("temp", 48, 8), ("error", 56, 8))
COMMAND_SIGNALS = {"p": "P_des", "v": "V_des", "kp": "Kp", "kd": "Kd", "t": "T_ff"}


@dataclass(frozen=True)
class AkRanges:
    """The P, V and T ranges of one drive model (AK80-9: 12.5 rad, 50 rad/s, 18 Nm)."""

    p: tuple[float, float]
    v: tuple[float, float]
    t: tuple[float, float]

    def of(self, role: str) -> tuple[float, float]:
        return {"p": self.p, "v": self.v, "t": self.t, "kp": KP_RANGE, "kd": KD_RANGE}[role]


def to_code(x: float, lo: float, hi: float, bits: int) -> int:
    """The unsigned code of x, saturated to [lo, hi] first (half codes round away from zero)."""
    x = min(max(x, lo), hi)
    scaled = (x - lo) * ((1 << bits) - 1) / (hi - lo)
    return int(scaled + 0.5)


def from_code(code: int, lo: float, hi: float, bits: int) -> float:
    return code * (hi - lo) / ((1 << bits) - 1) + lo


def _put(fields: list[tuple[int, int, int]], n_bytes: int) -> bytes:
    word = 0
    for first, width, code in fields:
        word |= code << (8 * n_bytes - first - width)
    return word.to_bytes(n_bytes, "big")


def _get(data: bytes, first: int, width: int) -> int:
    word = int.from_bytes(data, "big")
    return (word >> (8 * len(data) - first - width)) & ((1 << width) - 1)


def pack_command(r: AkRanges, p: float = 0.0, v: float = 0.0, kp: float = 0.0, kd: float = 0.0, t: float = 0.0) -> bytes:
    values = {"p": p, "v": v, "kp": kp, "kd": kd, "t": t}
    return _put([(first, width, to_code(values[role], *r.of(role), width)) for role, first, width in COMMAND_LAYOUT], 8)


def unpack_command(r: AkRanges, data: bytes) -> dict[str, float]:
    return {role: from_code(_get(data, first, width), *r.of(role), width) for role, first, width in COMMAND_LAYOUT}


def pack_reply(r: AkRanges, motor_id: int, p: float, v: float, t: float = 0.0, temp: int = 25, error: int = 0) -> bytes:
    codes = {"id": motor_id, "p": to_code(p, *r.p, 16), "v": to_code(v, *r.v, 12), "t": to_code(t, *r.t, 12),
             "temp": temp & 0xFF, "error": error}
    return _put([(first, width, codes[role]) for role, first, width in REPLY_LAYOUT], 8)


def unpack_reply(r: AkRanges, data: bytes) -> dict[str, float]:
    """Motor id, position (rad), velocity (rad/s), torque (Nm) of a reply."""
    out = {"id": float(_get(data, 0, 8))}
    for role, first, width in REPLY_LAYOUT[1:4]:
        out[role] = from_code(_get(data, first, width), *r.of(role), width)
    return out
