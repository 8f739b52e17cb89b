"""The CAN definition and the Python frame codec on the committed DBC (cantools, no mocks):
bus-load arithmetic, the bindings of the default spec, sensor frames round trip, the
controller's frames saturate, and the AK MIT messages follow the drive's documented layout."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gaitspec import ir
from gaitspec.can import CanBinding, CanStatus, ak_mit, frame_bits, load, load_can_binding, max_rate_hz, message_loads
from gaitspec.can.codec import BAD_LEN, ENABLE, INPUT, PARAM, SYNC, UNKNOWN_ID

from .conftest import ROOT

OWN = ROOT / "spec" / "bindings" / "can_carry_assist.yaml"
AK = ROOT / "spec" / "bindings" / "can_carry_assist_ak.yaml"
AK80 = ak_mit.AkRanges((-12.5, 12.5), (-50.0, 50.0), (-18.0, 18.0))


@pytest.fixture(scope="module")
def own(default_spec: ir.Spec) -> CanBinding:
    return load_can_binding(default_spec, OWN)


@pytest.fixture(scope="module")
def ak(default_spec: ir.Spec) -> CanBinding:
    return load_can_binding(default_spec, AK)


def test_frame_bits_worst_case_stuffing() -> None:
    # 47 + 8n bits of frame, floor((34 + 8n - 1) / 4) stuff bits at worst
    assert frame_bits(8) == 111 + 24 == 135
    assert frame_bits(0) == 47 + 8
    assert frame_bits(3) == 71 + 14
    assert frame_bits(8, extended=True) == 131 + 29
    with pytest.raises(ValueError):
        frame_bits(9)


def test_default_set_fits_1mbit_at_100hz(own: CanBinding) -> None:
    loads = message_loads(own)
    by = {m.name: m for m in loads}
    # two insole pages each, every tick; enable 20 ms; heartbeat and parameter frames 100 ms
    assert by["Insole_L"].frames_per_cycle == 2 and by["Insole_L"].per_tick
    assert not by["Enable"].per_tick and by["Heartbeat"].cycle_ms == 100
    per_tick = 55 + 2 * 2 * 135 + 2 * 95 + 75 + 2 * 85 + 135  # sync, insoles, drive replies, EMG, commands, status
    fixed = 65 * 50 + 105 * 10 + 115 * 10 + 125 * 10  # enable, heartbeat, param set, param ack
    assert load(loads, 100, 1_000_000) == pytest.approx((100 * per_tick + fixed) / 1e6)
    assert load(loads, 100, 1_000_000) < 0.15
    assert load(loads, 100, 500_000) < 0.80
    top = max_rate_hz(loads, 1_000_000)
    assert load(loads, top, 1_000_000) == pytest.approx(0.80)
    assert 600 < top < 1000  # the same set at 1 kHz does not fit


def test_both_bindings_name_their_drives(own: CanBinding, ak: CanBinding) -> None:
    assert [d.protocol for d in own.drives] == ["gaitspec", "gaitspec"]
    assert [(d.protocol, d.motor_id) for d in ak.drives] == [("ak_mit", 1), ("ak_mit", 2)]
    assert own.sync_id == 0x080 and own.drive_start_frames() == []
    assert ak.drive_start_frames() == [(1, ak_mit.ENTER), (2, ak_mit.ENTER)]
    assert ak.drive_stop_frames()[0] == (1, bytes.fromhex("FFFFFFFFFFFFFFFD"))
    # AK80-9 takes 18 Nm at most; the spec may ask 40 Nm: said, not hidden
    assert any("saturated" in w for w in ak.warnings) and not own.warnings


fsr = st.lists(st.floats(0, 3000), min_size=8, max_size=8)
vel = st.floats(-1000, 1000)


@given(fsr, fsr, vel, vel, st.floats(0, 1), st.booleans())
def test_sensor_frames_round_trip(fl: list[float], fr: list[float], vl: float, vr: float, emg: float, en: bool) -> None:
    for b in (_own(), _ak()):
        values = {"fsr_l": fl, "fsr_r": fr, "hip_vel_l": vl, "hip_vel_r": vr, "emg": emg, "enable": en}
        got: dict[str, dict[int, float] | float] = {}
        kinds = []
        for fid, data in b.encode_inputs(values, 0):
            d = b.decode_frame(fid, data)
            kinds.append(d.kind)
            for name, v in d.inputs.items():
                if isinstance(v, dict):
                    got.setdefault(name, {}).update(v)  # type: ignore[union-attr]
                else:
                    got[name] = v
        assert kinds.count(ENABLE) == 1 and set(kinds) == {INPUT, ENABLE}
        for name in ("fsr_l", "fsr_r"):
            elems = got[name]
            assert isinstance(elems, dict) and sorted(elems) == list(range(8))
            assert all(abs(elems[k] - values[name][k]) <= 0.125 + 1e-9 for k in range(8))  # type: ignore[index]
        lsb = 0.1 if b is _own() else 100 / 4095 * 180 / math.pi  # deg/s
        assert abs(got["hip_vel_l"] - vl) <= lsb / 2 + 1e-9  # type: ignore[operator]
        assert abs(got["emg"] - emg) <= 0.00005 + 1e-12  # type: ignore[operator]
        assert got["enable"] == (1.0 if en else 0.0)


_CACHE: dict[str, CanBinding] = {}


def _own() -> CanBinding:
    if "own" not in _CACHE:
        from gaitspec.frontend import load_spec

        _CACHE["own"] = load_can_binding(load_spec(ROOT / "spec" / "carry_assist.yaml"), OWN)
    return _CACHE["own"]


def _ak() -> CanBinding:
    if "ak" not in _CACHE:
        _CACHE["ak"] = load_can_binding(_own().spec, AK)
    return _CACHE["ak"]


def test_frames_follow_cycle_times(own: CanBinding) -> None:
    values = {"fsr_l": [0.0] * 8, "fsr_r": [0.0] * 8, "hip_vel_l": 0.0, "hip_vel_r": 0.0, "emg": 0.0, "enable": True}
    assert len(own.encode_inputs(values, 0)) == 8  # 4 insole pages, 2 drive replies, EMG, enable
    assert len(own.encode_inputs(values, 1)) == 7  # enable every 2 ticks (20 ms)
    del values["emg"]  # a stream that stops is not sent
    assert 0x210 not in [fid for fid, _ in own.encode_inputs(values, 2)]
    out = own.encode_outputs({"tau_l": 1.0, "tau_r": 2.0}, CanStatus(1, 0, 3))
    assert [fid for fid, _ in out] == [0x101, 0x102, 0x300]  # heartbeat every 10 ticks
    assert [fid for fid, _ in own.encode_outputs({}, CanStatus(1, 0, 10))][-1] == 0x701


def test_out_of_range_values_are_sent_and_received_unclamped(own: CanBinding) -> None:
    # 4050 N is beyond the DBC's 4000 N, still codable in 14 bits of 0.25 N: the receiver keeps it
    frames = own.encode_inputs({"fsr_l": [4050.0] * 8}, 0)
    d = own.decode_frame(*frames[0])
    assert d.inputs["fsr_l"] == {0: 4050.0, 1: 4050.0, 2: 4050.0, 3: 4050.0}
    assert own.decode_frame(0x200, bytes(7)).kind == BAD_LEN
    assert own.decode_frame(0x200, bytes([5]) + bytes(7)).kind == BAD_LEN  # no page 5
    assert own.decode_frame(0x7FF, b"").kind == UNKNOWN_ID
    assert own.decode_frame(*own.encode_sync()).kind == SYNC


@given(st.floats(allow_nan=True, allow_infinity=True), st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1))
def test_commands_and_status_saturate(tau: float, faults: int, tick: int) -> None:
    for b in (_own(), _ak()):
        frames = b.encode_outputs({"tau_l": tau, "tau_r": -tau}, CanStatus(4, faults, tick, {"source_l": 1.0}))
        lo, hi = b.drives[0].torque_range()
        want = 0.0 if math.isnan(tau) else min(max(tau, lo), hi)
        cmd = b.decode_commands(*frames[0])
        lsb = 0.01 if b is _own() else 36 / 4095
        assert abs(cmd["left"] - want) <= lsb / 2 + 1e-9
        status = b.decode_frame(*frames[2]).status
        assert status == CanStatus(4, faults & 0xFF, tick & 0xFFFF, {"source_l": 1.0, "source_r": 0.0})  # one left out: 0


def test_parameter_frames(own: CanBinding) -> None:
    fid, data = own.encode_param_set("k_myo", 12.5)
    d = own.decode_frame(fid, data)
    assert d.kind == PARAM and (d.param_index, d.param_value) == (1, 12.5)
    assert own.decode_frame(*own.encode_param_set("ramp", "minjerk")).param_value == 3.0
    ack = own.decode_frame(*own.encode_param_ack(1, -2, 10.0))
    assert ack.own and (ack.param_index, ack.param_result, ack.param_value) == (1, -2, 10.0)


# ---------------------------------------------------------------- AK MIT layout


def test_ak_command_matches_hand_computed_frame(ak: CanBinding) -> None:
    # t = 5 Nm on AK80-9: (5 + 18) * 4095 / 36 = 2616.25 -> code 2616 = 0xA38; p, v at mid-scale
    # (32767.5 -> 0x8000, 2047.5 -> 0x800), kp = kd = 0. Bytes: p 80 00 | v 80 0 | kp 0 00 | kd 00 0 | t A 38
    hand = bytes.fromhex("8000800000000A38")
    assert ak_mit.pack_command(AK80, t=5.0) == hand
    fid, data = ak.encode_outputs({"tau_l": 5.0}, CanStatus())[0]
    assert (fid, data) == (1, hand)
    # reply of motor 2: p = 0 rad, v = 1 rad/s -> (51 * 4095 / 100) = 2088.45 -> 0x828, t = -2 Nm -> 1820 = 0x71C
    reply = bytes.fromhex("0280008287 1C1900".replace(" ", ""))
    assert ak_mit.pack_reply(AK80, 2, 0.0, 1.0, -2.0, temp=25) == reply
    d = ak.decode_frame(0, reply)
    assert d.kind == INPUT and d.inputs["hip_vel_r"] == pytest.approx((2088 * 100 / 4095 - 50) * 180 / math.pi)


@given(st.floats(-12.5, 12.5), st.floats(-50, 50), st.floats(0, 500), st.floats(0, 5), st.floats(-18, 18))
def test_dbc_ak_messages_follow_the_documented_layout(p: float, v: float, kp: float, kd: float, t: float) -> None:
    msg = _ak().db.get_message_by_name("AK_Cmd_1")
    hand = ak_mit.pack_command(AK80, p, v, kp, kd, t)
    decoded = msg.decode(hand, decode_choices=False)
    back = ak_mit.unpack_command(AK80, hand)
    assert np.allclose([decoded[k] for k in ("P_des", "V_des", "Kp", "Kd", "T_ff")],
                       [back[k] for k in ("p", "v", "kp", "kd", "t")], rtol=0, atol=1e-9)
    reply = ak_mit.pack_reply(AK80, 1, p, v, t)
    r = _ak().db.get_message_by_name("AK_Reply").decode(reply, decode_choices=False)
    hand_r = ak_mit.unpack_reply(AK80, reply)
    assert r["MotorId"] == 1
    assert np.allclose([r["P_1"], r["V_1"], r["T_1"]], [hand_r["p"], hand_r["v"], hand_r["t"]], rtol=0, atol=1e-9)
