"""The python-can node's parts: bus words, deadlines, the bus log, new samples, input ages."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from gaitspec import ir
from gaitspec.errors import UsageError
from gaitspec.sim.can.bus import bus_kwargs, message, open_bus, parse_bus_options
from gaitspec.sim.can.clock import Deadlines
from gaitspec.sim.can.frames_due import new_samples, tick_values
from gaitspec.sim.can.inputs import U32, InputTable
from gaitspec.sim.can.recorder import Recorder, read_log
from gaitspec.sim.synthetic import GaitParams, SensorFault, synthetic_trace


def test_socketcand_channel_names_the_server() -> None:
    kw = bus_kwargs("socketcand", "127.0.0.1:29536")
    assert kw == {"interface": "socketcand", "host": "127.0.0.1", "port": 29536, "channel": "can0", "tcp_tune": True}
    assert bus_kwargs("socketcand", "10.0.0.2:7/can1")["channel"] == "can1"
    assert bus_kwargs("virtual", "x", parse_bus_options(["bitrate=500000", "fd=true"])) == {
        "interface": "virtual", "channel": "x", "bitrate": 500000, "fd": True}
    with pytest.raises(UsageError, match="KEY=VALUE"):
        parse_bus_options(["bitrate"])
    with pytest.raises(UsageError, match="HOST:PORT"):
        bus_kwargs("socketcand", "host:notaport")


def test_a_bus_that_cannot_open_is_a_usage_error() -> None:
    with pytest.raises(UsageError, match="cannot open the CAN bus"):
        open_bus("no_such_interface", "x")


def test_deadlines_are_absolute_and_never_early() -> None:
    clock = Deadlines(2_000_000)
    clock.start(1_000)
    assert [clock.deadline(k) for k in (0, 1, 500)] == [1_000, 2_001_000, 1_000_001_000]
    clock.start()
    calls: list[float] = []
    for k in range(5):
        late = clock.wait(k, lambda t: (calls.append(t), time.sleep(t / 3)))
        assert late >= 0 and time.perf_counter_ns() >= clock.deadline(k)
    assert len(clock.lateness.samples_ns) == 5
    assert all(t <= 0.002 + 1e-6 for t in calls)  # a receive never waits past the deadline


@pytest.mark.parametrize("suffix", [".blf", ".log", ".asc"])
def test_bus_log_round_trips_frames_and_direction(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"bus{suffix}"
    frames = [message(0x200, bytes([0, 1, 2, 3, 4, 5, 6, 7])), message(0x80, b""), message(0x101, b"\x10\x27\x05")]
    t0 = time.perf_counter_ns()
    with Recorder(path, t0) as rec:
        for i, m in enumerate(frames):
            rec.record(m, rx=i == 2)
    back = read_log(path)
    assert [(m.arbitration_id, bytes(m.data)) for m in back] == [(m.arbitration_id, bytes(m.data)) for m in frames]
    assert [m.is_rx for m in back] == [False, False, True]
    assert all(0 <= m.timestamp < 10 for m in back)


def test_log_suffix_and_missing_log_are_usage_errors(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="must end in"):
        Recorder(tmp_path / "bus.txt")
    with pytest.raises(UsageError, match="no such bus log"):
        read_log(tmp_path / "none.blf")


def test_a_dropout_stops_the_stream(default_spec: ir.Spec) -> None:
    trace = synthetic_trace(default_spec, GaitParams(duration_s=2.0, events=(
        SensorFault(at_s=1.0, duration_s=0.5, input="emg", kind="dropout"),)))
    new = new_samples(default_spec, trace)
    assert new["emg"][:100].all() and not new["emg"][100:150].any() and new["emg"][150:].all()
    assert new["fsr_l"].all()
    assert "emg" not in tick_values(default_spec, trace, 120, new)
    vals = tick_values(default_spec, trace, 10, new)
    assert isinstance(vals["fsr_l"], list) and len(vals["fsr_l"]) == 8 and vals["enable"] == 1.0


def test_paged_input_counts_from_its_oldest_page(default_spec: ir.Spec) -> None:
    t = InputTable(default_spec)
    assert t.ages_ms(5_000)["fsr_l"] == U32
    t.store({"fsr_l": {0: 1.0, 1: 2.0, 2: 3.0, 3: 4.0}}, 1_000)
    assert t.ages_ms(5_000)["fsr_l"] == U32  # page 1 never came: not received
    t.store({"fsr_l": {4: 5.0, 5: 6.0, 6: 7.0, 7: 8.0}}, 3_000)
    assert t.ages_ms(5_900)["fsr_l"] == 4  # from the older page (1 ms), integer ms
    assert t.snapshot()["fsr_l"] == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]
    t.store({"emg": 2.5}, U32 - 999)  # out of range is stored as is; the clock wraps
    assert t.snapshot()["emg"] == 2.5 and t.ages_ms(1_000)["emg"] == 2
