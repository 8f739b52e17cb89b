"""Read the per-tick log of the C runtime (`gaitspec-rt --log FILE`) into pandas.

The file is a short text header, then fixed-size binary records, one per tick:

    GSRTLOG 1
    spec carry_assist 608762d1          (spec name, 32-bit spec hash)
    period_us 10000
    tick sync                           (timer or sync)
    record 123                          (bytes per record)
    columns tick:u4 time_us:u8 ...      (name:dtype, dtype u1/u4/u8/i4/f4/f8, little-endian, packed)
    end

The columns: `tick`, `time_us` (the tick's time: k * period in SYNC mode, the monotonic
clock since start in timer mode), `late_us` (wake-up after the deadline), `exec_us` (wake-up to
frames sent), `latency_us` (newest sensor frame read to commands sent; 4294967295 when no
sensor frame came that tick), `fault_bits` (the status frame's bits), `status_state`, then each
input (array elements as NAME_0 ..), its `NAME_age_ms`, `state_MACHINE` per machine, and the
outputs, all as the step saw or computed them (after the supervisor). A record cut short by a
crash is ignored.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

MAGIC = b"GSRTLOG 1\n"
_DTYPES = {"u1", "u4", "u8", "i4", "f4", "f8"}


class RuntimeLogError(ValueError):
    """Not a runtime log, or a damaged header (the message names the file and the line)."""


@dataclass(frozen=True)
class RuntimeLogHeader:
    spec: str
    spec_hash32: int
    period_us: int
    tick: str
    record_size: int
    dtype: np.dtype


def _header(path: Path, data: bytes) -> tuple[RuntimeLogHeader, int]:
    if not data.startswith(MAGIC):
        raise RuntimeLogError(f"{path}:1: not a gaitspec runtime log (no {MAGIC.strip().decode()!r} line)")
    fields: dict[str, str] = {}
    pos = len(MAGIC)
    line_no = 1
    while True:
        end = data.find(b"\n", pos)
        line_no += 1
        if end < 0:
            raise RuntimeLogError(f"{path}:{line_no}: the header has no `end` line")
        line = data[pos:end].decode("ascii", errors="replace")
        pos = end + 1
        if line == "end":
            break
        key, _, value = line.partition(" ")
        fields[key] = value
    try:
        name, hash_hex = fields["spec"].split()
        cols = [c.split(":") for c in fields["columns"].split()]
        if any(len(c) != 2 or c[1] not in _DTYPES for c in cols):
            raise ValueError("a column is not NAME:DTYPE")
        dtype = np.dtype([(c[0], "<" + c[1]) for c in cols])
        head = RuntimeLogHeader(name, int(hash_hex, 16), int(fields["period_us"]), fields["tick"],
                                int(fields["record"]), dtype)
    except (KeyError, ValueError) as exc:
        raise RuntimeLogError(f"{path}: damaged header: {exc}") from None
    if dtype.itemsize != head.record_size:
        raise RuntimeLogError(f"{path}: the columns make {dtype.itemsize} bytes, the header says {head.record_size}")
    return head, pos


def read_runtime_log_header(path: str | Path) -> RuntimeLogHeader:
    p = Path(path)
    return _header(p, p.read_bytes())[0]


def read_runtime_log(path: str | Path) -> pd.DataFrame:
    """One row per tick, one column per logged value (header fields in `df.attrs`)."""
    p = Path(path)
    data = p.read_bytes()
    head, pos = _header(p, data)
    n = (len(data) - pos) // head.record_size
    records = np.frombuffer(data, dtype=head.dtype, count=n, offset=pos)
    df = pd.DataFrame(records)
    df.attrs.update(spec=head.spec, spec_hash32=head.spec_hash32, period_us=head.period_us, tick=head.tick)
    return df
