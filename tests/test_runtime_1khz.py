"""The 1 kHz test spec (AK drives in MIT mode, commanded and replying every tick) through
gaitspec-rt: in SYNC mode every command equals the reference model's after DBC quantisation;
in timer mode it ticks on the 1 ms grid and reports deadline misses and latency."""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from pathlib import Path

import can
import numpy as np
import pytest

from gaitspec.can import CanBinding, load_can_binding
from gaitspec.frontend import load_spec
from gaitspec.sim.native.rtlog import read_runtime_log

from .runtime_peer import ModelPeer, RtPeer, build_rt, run_compared, socketcand_bus, walk
from .runtime_procs import Proc

SPECS = Path(__file__).resolve().parent / "specs"
SPEC = SPECS / "carry_assist_1khz.yaml"
BINDING = SPECS / "can_carry_assist_1khz.yaml"


@pytest.fixture(scope="module")
def rt_bin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_rt(tmp_path_factory.mktemp("rt1k"), SPEC, BINDING)


@pytest.fixture(scope="module")
def binding() -> CanBinding:
    return load_can_binding(load_spec(SPEC), BINDING)


@pytest.fixture()
def rt(rt_bin: Path, binding: CanBinding, tmp_path: Path) -> Iterator[RtPeer]:
    s = RtPeer(rt_bin, binding, log=tmp_path / "rt.log")
    yield s
    s.proc.kill()


def test_sync_1khz_commands_equal_the_model(rt: RtPeer, binding: CanBinding, tmp_path: Path) -> None:
    spec = load_spec(SPEC)
    model = ModelPeer(spec, binding)
    n = 1500
    rows = run_compared(rt, model, lambda k: walk(k, enable=k < 1200, rate_hz=1000.0), range(n))
    torque = [max(t.torques.values()) for _, t, _, _ in rows]
    assert max(torque) > 1.0 and torque[-1] < 0.01  # assisted, then disabled and ramped down
    status, out, _ = rt.close()
    assert status == 0 and re.search(r"^frames dropped: 0$", out, re.M)
    df = read_runtime_log(tmp_path / "rt.log")
    assert df.attrs["period_us"] == 1000 and list(df["time_us"]) == [k * 1000 for k in range(n)]


def test_timer_1khz_reports_misses_and_latency(rt_bin: Path, binding: CanBinding, tmp_path: Path) -> None:
    log = tmp_path / "timer.log"
    p = Proc([str(rt_bin), "--tick", "timer", "--listen", "127.0.0.1:0", "--duration", "1.5", "--log", str(log)])
    bus = socketcand_bus(p.port)
    try:
        t0 = time.monotonic()
        k = 0
        while time.monotonic() - t0 < 1.0:
            for fid, data in binding.encode_inputs(walk(k, rate_hz=1000.0), k):
                bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
            k += 1
            time.sleep(max(0.0, t0 + k * 0.001 - time.monotonic()))
        p.p.wait(timeout=10)  # --duration ends it
        status, out, _ = p.stop()
    finally:
        bus.shutdown()
        p.kill()
    assert status == 0
    misses = int(re.search(r"^deadline misses: (\d+)$", out, re.M).group(1))  # type: ignore[union-attr]
    ticks = int(re.search(r"^ticks: (\d+)$", out, re.M).group(1))  # type: ignore[union-attr]
    assert re.search(r"^latency us \(sensor frame read to commands sent\): p50 \d+ p99 \d+ max \d+", out, re.M)
    df = read_runtime_log(log)
    assert len(df) == ticks and df.attrs["tick"] == "timer"
    assert (np.diff(df["time_us"].to_numpy().astype(np.int64)) > 0).all()
    # how many deadlines a loaded machine misses is for the bench; here: every period of the 1.5 s either ran its tick or was counted as missed (and skipped)
    assert abs(ticks + misses - 1500) <= 15
