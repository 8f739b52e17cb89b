"""The generated C glue against the Python frame codec (cantools), through cffi: frames coded in
Python are decoded by the C and give the same physical inputs and ages; the C's frames equal
the Python's byte for byte, saturated to the DBC ranges; AK frames match the layout computed by
hand. Built for the own-protocol binding, the AK binding and a binding mixing both per drive."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from gaitspec.can import CanBinding, CanStatus, ak_mit, load_can_binding
from gaitspec.can.codec import BAD_LEN, ENABLE, INPUT, PARAM, SYNC, UNKNOWN_ID
from gaitspec.frontend import load_spec

from .can_glue import CORE, STRICT, Glue, build_glue, write_sources
from .conftest import ROOT

BINDINGS = ROOT / "spec" / "bindings"
RX = {INPUT: 0, SYNC: 1, PARAM: 2, ENABLE: 3, UNKNOWN_ID: 4, BAD_LEN: 5, "own": 6}
U32 = 2**32 - 1


def mixed_binding(tmp: Path) -> Path:
    """Left hip on the own protocol, right hip an AK drive (motor 2): one binding, two protocols."""
    text = (BINDINGS / "can_carry_assist.yaml").read_text()
    text = text.replace("dbc: ../carry_assist.dbc", f"dbc: {ROOT / 'spec' / 'carry_assist.dbc'}")
    text = text.replace("hip_vel_r: {message: DriveState_R, signal: Velocity}",
                        'hip_vel_r: {message: AK_Reply, signal: V_2, convert: "rad/s -> deg/s"}')
    lines = [ln for ln in text.splitlines() if not ln.startswith("  right:")]
    i = lines.index("drives:") + 2
    lines.insert(i, "  right: {protocol: ak_mit, output: tau_r, motor_id: 2, command: AK_Cmd_2, reply: AK_Reply, "
                    "position: P_2, p_range: [-12.5, 12.5], v_range: [-50, 50], t_range: [-18, 18]}")
    path = tmp / "can_mixed.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def reporting_binding(tmp: Path) -> Path:
    """The own-protocol binding with two outputs reported in the status (k_l, k_r on the 1-bit
    SourceL, SourceR): the `status.outputs` construct on outputs any version of the spec has."""
    text = (BINDINGS / "can_carry_assist.yaml").read_text()
    text = text.replace("dbc: ../carry_assist.dbc", f"dbc: {ROOT / 'spec' / 'carry_assist.dbc'}")
    lines = [ln for ln in text.splitlines() if not ln.startswith("status:")]
    lines.insert(lines.index("drives:"), "status: {message: Status, machine: gait, gait_state: GaitState, fault_bits: FaultBits, "
                                         "tick: Tick, spec_hash: SpecHash, outputs: {k_l: SourceL, k_r: SourceR}}")
    path = tmp / "can_reporting.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def glues(default_spec: Any, tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[CanBinding, Any]]:
    root = tmp_path_factory.mktemp("glue")
    paths = {"own": BINDINGS / "can_carry_assist.yaml", "ak": BINDINGS / "can_carry_assist_ak.yaml",
             "mixed": mixed_binding(root), "reporting": reporting_binding(root)}
    out = {}
    for name, path in paths.items():
        b = load_can_binding(default_spec, path)
        out[name] = (b, build_glue(b, root / name, f"_gs_can_glue_{name}"))
    return out


_G: dict[str, tuple[CanBinding, Any]] = {}


@pytest.fixture(autouse=True)
def _keep(glues: dict[str, tuple[CanBinding, Any]]) -> None:
    _G.update(glues)


def glue(name: str) -> Glue:
    b, mod = _G[name]
    return Glue(b, mod)


@pytest.mark.parametrize("spec_path, binding", [
    (ROOT / "spec" / "carry_assist.yaml", BINDINGS / "can_carry_assist.yaml"),
    (ROOT / "spec" / "carry_assist.yaml", BINDINGS / "can_carry_assist_ak.yaml"),
    (ROOT / "tests" / "specs" / "carry_assist_1khz.yaml", ROOT / "tests" / "specs" / "can_carry_assist_1khz.yaml")])
def test_glue_compiles_with_warnings_as_errors(tmp_path: Path, spec_path: Path, binding: Path) -> None:
    b = load_can_binding(load_spec(spec_path), binding)
    for c in write_sources(b, tmp_path):
        res = subprocess.run(["gcc", *STRICT, "-I", str(tmp_path), "-I", str(CORE), "-c", str(c), "-o",
                              str(tmp_path / (c.stem + ".o"))], capture_output=True, text=True)
        assert res.returncode == 0, res.stderr


fsr = st.lists(st.floats(-10, 4090), min_size=8, max_size=8)  # beyond the DBC's [0, 4000] too
vel = st.floats(-2860, 2860)


@given(fsr, fsr, vel, vel, st.floats(0, 6.5), st.booleans(), st.integers(0, U32), st.integers(0, 5_000_000))
def test_rx_decodes_as_the_python_codec(fl: list[float], fr: list[float], vl: float, vr: float, emg: float,
                                        en: bool, t0: int, later: int) -> None:
    for name in ("own", "ak", "mixed"):
        g = glue(name)
        values = {"fsr_l": fl, "fsr_r": fr, "hip_vel_l": vl, "hip_vel_r": vr, "emg": emg, "enable": en}
        want: dict[str, Any] = {}
        for fid, data in g.b.encode_inputs(values, 0):
            d = g.b.decode_frame(fid, data)
            code, _ = g.receive(fid, data, t0)
            assert code == RX[d.kind]
            for k, v in d.inputs.items():
                if isinstance(v, dict):
                    want.setdefault(k, {}).update(v)
                else:
                    want[k] = v
        now = (t0 + later) & U32
        inp = g.inputs(now)
        for k in ("fsr_l", "fsr_r"):
            assert list(getattr(inp, k)) == [float(np.float32(want[k][e])) for e in range(8)]  # not clamped
            assert getattr(inp, f"{k}_age_ms") == later // 1000
        for k in ("hip_vel_l", "hip_vel_r", "emg"):
            assert getattr(inp, k) == float(np.float32(want[k]))
            assert getattr(inp, f"{k}_age_ms") == later // 1000
        assert inp.enable == en


def test_array_input_counts_from_its_oldest_page_and_never_means_uint32_max() -> None:
    g = glue("own")
    inp = g.inputs(0)
    assert inp.fsr_l_age_ms == U32 and inp.emg_age_ms == U32 and inp.hip_vel_l_age_ms == U32
    page0, page1 = g.b.encode_inputs({"fsr_l": [100.0] * 8}, 0)
    g.receive(*page0, 1_000)
    assert g.inputs(50_000).fsr_l_age_ms == U32  # one page is not the input
    g.receive(*page1, 21_000)
    assert g.inputs(50_000).fsr_l_age_ms == 49  # the older page's age
    g.receive(*page0, 41_000)
    assert g.inputs(50_000).fsr_l_age_ms == 29
    # wrong length, unknown page, unknown id, extended id, own frame
    assert g.receive(0x200, bytes(7), 0)[0] == RX[BAD_LEN]
    assert g.receive(0x200, bytes([7]) + bytes(7), 0)[0] == RX[BAD_LEN]
    assert g.receive(0x7FF, b"", 0)[0] == RX[UNKNOWN_ID]
    assert g.receive(0x200, page0[1], 0, flags=0x01)[0] == RX[UNKNOWN_ID]
    assert g.receive(0x101, bytes(3), 0)[0] == RX["own"] and g.receive(0x300, bytes(8), 0)[0] == RX["own"]
    assert g.receive(*g.b.encode_sync(), 0)[0] == RX[SYNC] and g.receive(0x080, b"\x01", 0)[0] == RX[BAD_LEN]
    assert (g.rx.n_bad, g.rx.n_unknown, g.rx.n_own) == (3, 2, 2)
    assert g.inputs(50_000).fsr_l_age_ms == 29  # dropped frames left the input alone


def test_parameter_request_and_ack() -> None:
    g = glue("own")
    code, ev = g.receive(*g.b.encode_param_set("k_myo", 12.5), 0)
    assert code == RX[PARAM] and (ev.param_index, ev.param_value) == (1, 12.5)
    for index, result, value in ((1, 0, 12.5), (3, -2, 0.5), (99, -1, 0.0)):
        assert g.param_ack(index, result, value) == g.b.encode_param_ack(index, result, value)


torque = st.floats(width=32, allow_nan=True, allow_infinity=True) | st.floats(-60, 60, width=32)


@given(torque, torque, st.integers(0, 255), st.integers(0, U32), st.integers(0, U32))
@example(40.0, -40.0, 4, 0, 0)  # at the own frame's range: sent as is
@example(40.5, -41.0, 4, 0, 10)  # beyond it: saturated
@example(18.0, 18.01, 1, 0, 1)  # at and beyond the AK80-9 torque range
@example(math.nan, math.inf, 0, 0xFFFF_FFFF, U32)
def test_tx_equals_the_python_codec_and_saturates(tl: float, tr: float, gait: int, faults: int, tick: int) -> None:
    for name in ("own", "ak", "mixed"):
        g = glue(name)
        tl32, tr32 = tl, tr  # float32 values, as the C step hands them
        c = g.tx({"tau_l": tl32, "tau_r": tr32}, gait, faults, tick)
        py = g.b.encode_outputs({"tau_l": tl32, "tau_r": tr32}, CanStatus(gait, faults, tick))
        assert c == py
        for (fid, data), want in zip(c[:2], (tl32, tr32), strict=True):
            (drive, got), = g.b.decode_commands(fid, data).items()
            lo, hi = next(d for d in g.b.drives if d.name == drive).torque_range()
            sat = 0.0 if math.isnan(want) else min(max(want, lo), hi)
            assert lo <= got <= hi and abs(got - sat) <= (hi - lo) / 4095 / 2 + 1e-6
        assert g.tx_safe(gait, faults, tick) == g.b.encode_safe(CanStatus(gait, faults, tick))


factor = st.floats(width=32, allow_nan=True, allow_infinity=True) | st.floats(-0.5, 1.5, width=32)


@given(factor, factor, st.integers(0, 255), st.integers(0, U32), st.integers(0, U32))
@example(0.0, 1.0, 1, 0, 0)
@example(0.49, 0.5, 2, 1, 7)  # rounded as the cantools C encoders round (halves away from zero)
@example(math.nan, -math.inf, 4, 1, U32)  # NaN sends 0, beyond the range saturates
def test_status_outputs_equal_the_python_codec(kl: float, kr: float, gait: int, faults: int, tick: int) -> None:
    """Outputs bound in `status.outputs` go out in the status as the Python codec codes them, in
    tx and tx_safe; cantools decodes each saturated to its signal's range and rounded."""
    g = glue("reporting")
    assert g.b.status.outputs == {"k_l": "SourceL", "k_r": "SourceR"}
    reported = {"k_l": kl, "k_r": kr, "tau_l": 3.0, "tau_r": 0.0}
    st_py = CanStatus(gait, faults, tick, {"k_l": kl, "k_r": kr})
    c = g.tx(reported, gait, faults, tick)
    assert c == g.b.encode_outputs(reported, st_py)
    safe = g.tx_safe(gait, faults, tick, reported)
    assert safe == g.b.encode_safe(st_py)
    status = g.b.decode_frame(*safe[2]).status
    assert status is not None
    for name, x in (("k_l", kl), ("k_r", kr)):
        want = 0.0 if math.isnan(x) else min(max(x, 0.0), 1.0)
        assert status.outputs[name] == math.floor(want + 0.5)
    msg = g.b.status.message  # the bits where the DBC puts them, read by cantools from the frame
    assert msg.decode(safe[2][1], decode_choices=False)["SourceL"] == status.outputs["k_l"]


def test_ak_frames_match_the_hand_computed_layout() -> None:
    r = ak_mit.AkRanges((-12.5, 12.5), (-50.0, 50.0), (-18.0, 18.0))
    g = glue("ak")
    # 5 Nm: code round(23 * 4095 / 36) = 2616 = 0xA38; 30 Nm saturates to 18 Nm = 0xFFF
    c = g.tx({"tau_l": 5.0, "tau_r": 30.0}, 1, 0, 1)
    assert c[0] == (1, bytes.fromhex("8000800000000A38")) == (1, ak_mit.pack_command(r, t=5.0))
    assert c[1] == (2, bytes.fromhex("8000800000000FFF"))
    assert g.drive("start") == [(1, ak_mit.ENTER), (2, ak_mit.ENTER)]
    assert g.drive("stop") == [(1, ak_mit.EXIT), (2, ak_mit.EXIT)]
    assert glue("own").drive("start") == []
    m = glue("mixed")
    assert m.drive("start") == [(2, ak_mit.ENTER)]
    # a reply of motor 2 in rad/s reaches hip_vel_r in deg/s; motor 3 is not ours
    reply = ak_mit.pack_reply(r, 2, 0.0, 1.0, -2.0)
    assert m.receive(0, reply, 0)[0] == RX[INPUT]
    assert m.inputs(0).hip_vel_r == float(np.float32((2088 * 100 / 4095 - 50) * 180 / math.pi))
    assert m.receive(0, ak_mit.pack_reply(r, 3, 0.0, 1.0), 0)[0] == RX[UNKNOWN_ID]


@pytest.mark.parametrize("name", ["own", "ak", "mixed"])
def test_rx_id_list_holds_every_id_the_glue_accepts_and_none_it_sends(name: str) -> None:
    """<P>_RX_IDS is what a board's acceptance filters let through (the STM32F405's bxCAN banks):
    an id the glue decodes that is missing from it would be a sensor the controller never sees."""
    import re

    from gaitspec.backends.c_can import generate_can_c

    g = glue(name)
    header = next(text for fname, text in generate_can_c(g.b, "spec.yaml", "binding.yaml").items()
                  if fname.endswith("_can.h"))
    listed = {int(x, 16) for x in re.search(r"#define \w+_CAN_RX_IDS (.*)", header).group(1).replace("u", "").split(",")}  # type: ignore[union-attr]
    count = int(re.search(r"#define \w+_CAN_N_RX_IDS (\d+)u", header).group(1))  # type: ignore[union-attr]
    assert count == len(listed)
    lengths = {int(m.frame_id): int(m.length) for m in g.b.db.messages}
    accepted = set()
    for fid in range(0x800):
        for first in range(0, 256, 1 if fid in lengths else 256):  # the page or motor byte of a known id
            size = lengths.get(fid, 8)
            data = (bytes([first]) + bytes(8))[:size]
            code, _ = g.receive(fid, data, 0)
            if code not in (RX[UNKNOWN_ID], RX["own"]):
                accepted.add(fid)
    assert accepted <= listed, f"accepted by the glue, filtered out by the board: {sorted(accepted - listed)}"
    sent = {int(m.frame_id) for m in g.b.own_messages()}
    assert not (listed & sent), "a board would receive its own commands"
    assert g.b.sync_id in listed and int(g.b.param_set.message.frame_id) in listed
