"""Bus load of a message set on classic CAN, counted at the worst case of bit stuffing.

A classic data frame with an 11-bit id and n data bytes is 47 + 8n bits long: SOF, id, RTR,
IDE, r0, DLC (19 bits), data, CRC (15), CRC delimiter, ACK slot and delimiter, EOF (7) and the
3-bit intermission. Stuff bits are inserted after 5 equal bits from SOF to the end of the CRC,
34 + 8n bits; the worst case is one stuff bit per 4 bits after the first, floor((34 + 8n - 1) / 4)
(Tindell's and Davis' bound). A 29-bit id adds 20 bits to the frame and to the stuffed part:
67 + 8n plus floor((54 + 8n - 1) / 4). An 8-byte standard frame is thus 111 + 24 = 135 bits.
"""

from __future__ import annotations

from dataclasses import dataclass

LOAD_LIMIT = 0.80  # the highest share of the bus a message set may take
BITRATES = (500_000, 1_000_000)


def frame_bits(n_bytes: int, extended: bool = False) -> int:
    """Worst-case length in bits of a classic CAN data frame with `n_bytes` data bytes."""
    if not 0 <= n_bytes <= 8:
        raise ValueError(f"a classic CAN frame carries 0 to 8 bytes, not {n_bytes}")
    if extended:
        return 67 + 8 * n_bytes + (54 + 8 * n_bytes - 1) // 4
    return 47 + 8 * n_bytes + (34 + 8 * n_bytes - 1) // 4


@dataclass(frozen=True)
class MessageLoad:
    """One message of the set: its frames per cycle (pages or drives on a multiplexed
    message) and whether its cycle is the spec's tick, so that it scales with the rate."""

    name: str
    frame_id: int
    n_bytes: int
    extended: bool
    cycle_ms: float
    frames_per_cycle: int
    per_tick: bool

    @property
    def bits(self) -> int:
        return frame_bits(self.n_bytes, self.extended) * self.frames_per_cycle


def bits_per_s(messages: list[MessageLoad], rate_hz: float) -> float:
    """Worst-case bits a second; a message sent every tick follows `rate_hz`, others their cycle."""
    total = 0.0
    for m in messages:
        per_s = rate_hz if m.per_tick else 1000.0 / m.cycle_ms
        total += m.bits * per_s
    return total


def load(messages: list[MessageLoad], rate_hz: float, bitrate: float) -> float:
    """Worst-case share of the bus (1.0 = full) at `rate_hz` on a bus of `bitrate` bit/s."""
    return bits_per_s(messages, rate_hz) / bitrate


def max_rate_hz(messages: list[MessageLoad], bitrate: float, limit: float = LOAD_LIMIT) -> float:
    """The highest tick rate at which the set stays within `limit` of the bus (inf if no message
    follows the tick; 0 if the fixed-cycle messages alone exceed it)."""
    per_tick = sum(m.bits for m in messages if m.per_tick)
    fixed = sum(m.bits * 1000.0 / m.cycle_ms for m in messages if not m.per_tick)
    room = limit * bitrate - fixed
    if per_tick == 0:
        return float("inf") if room >= 0 else 0.0
    return max(room / per_tick, 0.0)


def format_load(messages: list[MessageLoad], rate_hz: float, bitrates: tuple[int, ...] = BITRATES) -> list[str]:
    """Report lines: the load on each bit rate and the highest rate each one supports."""
    lines = [f"bus load at {rate_hz:g} Hz, classic CAN, worst-case bit stuffing "
             f"({len(messages)} messages, {sum(m.frames_per_cycle for m in messages)} frames a cycle):"]
    for b in bitrates:
        lines.append(f"  {b // 1000} kbit/s: {100 * load(messages, rate_hz, b):.1f} % "
                     f"({bits_per_s(messages, rate_hz) / 1000:.1f} kbit/s), "
                     f"at most {max_rate_hz(messages, b):.0f} Hz within {100 * LOAD_LIMIT:.0f} %")
    return lines
