"""The runtime log reader on files it must refuse or trim (the good path is tested on real runs
in test_runtime_sync.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitspec.sim.native.rtlog import RuntimeLogError, read_runtime_log

HEADER = b"GSRTLOG 1\nspec demo 0000abcd\nperiod_us 1000\ntick timer\nrecord 9\ncolumns tick:u4 x:f4 s:u1\nend\n"


def _records(n: int) -> bytes:
    rec = np.zeros(n, dtype=np.dtype([("tick", "<u4"), ("x", "<f4"), ("s", "u1")]))
    rec["tick"] = np.arange(n)
    rec["x"] = np.arange(n) * 0.5
    rec["s"] = 3
    return rec.tobytes()


def test_records_and_attrs(tmp_path: Path) -> None:
    p = tmp_path / "a.gsrt"
    p.write_bytes(HEADER + _records(4) + b"\x01\x02")  # a record cut short at the end: ignored
    df = read_runtime_log(p)
    assert list(df["tick"]) == [0, 1, 2, 3] and list(df["x"]) == [0.0, 0.5, 1.0, 1.5] and set(df["s"]) == {3}
    assert df.attrs == {"spec": "demo", "spec_hash32": 0xABCD, "period_us": 1000, "tick": "timer"}


@pytest.mark.parametrize(("data", "message"), [
    (b"hello\n", r"a\.gsrt:1: not a gaitspec runtime log"),
    (HEADER.replace(b"end\n", b""), r"a\.gsrt:\d+: the header has no `end` line"),
    (HEADER.replace(b"record 9", b"record 12"), r"the columns make 9 bytes, the header says 12"),
    (HEADER.replace(b"x:f4", b"x:q9"), r"damaged header: a column is not NAME:DTYPE"),
    (HEADER.replace(b"period_us 1000\n", b""), r"damaged header: 'period_us'"),
])
def test_refused_headers(tmp_path: Path, data: bytes, message: str) -> None:
    p = tmp_path / "a.gsrt"
    p.write_bytes(data)
    with pytest.raises(RuntimeLogError, match=message):
        read_runtime_log(p)
