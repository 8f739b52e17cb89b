"""`gaitspec validate SPEC --can BINDING`: each defect of a CAN binding is one located error
(FILE:LINE:COL, status 2, no traceback); the default sets pass with their bus load printed."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from gaitspec.cli import main

from .conftest import DEFAULT_SPEC, ROOT

DEFECTS = sorted((ROOT / "tests" / "specs" / "can_defects").glob("*.yaml"))
SPEC_1KHZ = ROOT / "tests" / "specs" / "carry_assist_1khz.yaml"
BINDING_1KHZ = ROOT / "tests" / "specs" / "can_carry_assist_1khz.yaml"


def test_every_error_case_has_a_fixture() -> None:
    names = {p.stem for p in DEFECTS}
    assert {"unknown_message", "unknown_signal", "range_too_small", "unit_mismatch", "unbound_input",
            "two_inputs_one_signal", "bus_overload"} <= names


@pytest.mark.parametrize("path", DEFECTS, ids=[p.stem for p in DEFECTS])
def test_defect_is_a_located_error(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    expect = re.match(r"# expect: (\d+):(\d+): (.*)", path.read_text().splitlines()[1])
    assert expect, f"{path.name}: the second line says '# expect: LINE:COL: message'"
    line, col, fragment = expect.groups()
    assert main(["validate", str(DEFAULT_SPEC), "--can", str(path)]) == 2
    err = capsys.readouterr().err
    first = err.splitlines()[0]
    assert first.startswith(f"{path}:{line}:{col}: error: "), err
    assert fragment in first and "Traceback" not in err
    assert err.count(": error: ") == 1  # one mistake, one message


def test_default_binding_prints_the_bus_load(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(DEFAULT_SPEC), "--can", str(ROOT / "spec" / "bindings" / "can_carry_assist.yaml")]) == 0
    out = capsys.readouterr().out
    assert "bus load at 100 Hz, classic CAN, worst-case bit stuffing" in out
    assert "500 kbit/s: 24.6 %" in out and "1000 kbit/s: 12.3 %" in out
    assert "at most 681 Hz within 80 %" in out


def test_1khz_set_fits_1mbit_but_not_500k(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(SPEC_1KHZ), "--can", str(BINDING_1KHZ)]) == 0
    out = capsys.readouterr().out
    assert "bus load at 1000 Hz" in out and "1000 kbit/s: 68.4 %" in out
    slow = tmp_path / "slow.yaml"
    slow.write_text(BINDING_1KHZ.read_text().replace("dbc: carry_assist_1khz.dbc", f"dbc: {BINDING_1KHZ.parent / 'carry_assist_1khz.dbc'}")
                    .replace("bitrate: 1000000", "bitrate: 500000"))
    assert main(["validate", str(SPEC_1KHZ), "--can", str(slow)]) == 2
    assert "bus load 136.8 % at 1000 Hz on 500 kbit/s is above 80 %" in capsys.readouterr().err


def test_default_binding_refused_by_the_1khz_spec(capsys: pytest.CaptureFixture[str]) -> None:
    # the default set's SYNC comes every 10 ms: it cannot start 1 ms ticks
    assert main(["validate", str(SPEC_1KHZ), "--can", str(ROOT / "spec" / "bindings" / "can_carry_assist.yaml")]) == 2
    assert "sync: message 'Sync' has a cycle of 10 ms, but the spec's tick is 1 ms" in capsys.readouterr().err


def test_broken_dbc_is_located_in_the_dbc(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    dbc = (ROOT / "spec" / "carry_assist.dbc").read_text().replace('SG_ Envelope : 0|16@1+ (0.0001,0) [0|1.5]',
                                                                    'SG_ Envelope : 0|16@1+ (0.0001,0) [0|1.5')
    (tmp_path / "bad.dbc").write_text(dbc)
    binding = tmp_path / "b.yaml"
    binding.write_text((ROOT / "spec" / "bindings" / "can_carry_assist.yaml").read_text().replace("../carry_assist.dbc", "bad.dbc"))
    assert main(["validate", str(DEFAULT_SPEC), "--can", str(binding)]) == 2
    err = capsys.readouterr().err
    line = dbc.splitlines().index(" SG_ Envelope : 0|16@1+ (0.0001,0) [0|1.5 \"\" Controller") + 1
    assert err.startswith(f"{tmp_path / 'bad.dbc'}:{line}:") and "the DBC does not parse" in err


def test_missing_dbc_and_bad_header(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    b = tmp_path / "b.yaml"
    b.write_text("can: 1\ndbc: nowhere.dbc\n")
    assert main(["validate", str(DEFAULT_SPEC), "--can", str(b)]) == 2
    assert f"{b}:2:6: error: no DBC file 'nowhere.dbc'" in capsys.readouterr().err
    b.write_text("can: 2\n")
    assert main(["validate", str(DEFAULT_SPEC), "--can", str(b)]) == 2
    assert f"{b}:1:6: error: a CAN binding starts with 'can: 1'" in capsys.readouterr().err


@pytest.mark.parametrize("old, new, message", [
    ('SG_ Counter : 16|8@1+ (1,0) [0|255] "" DriveL', 'SG_ Counter : 16|8@1+ (1,0) [255|0] "" DriveL',
     "DriveCmd_L.Counter: minimum 255 is above maximum 0"),
    ('SG_ Torque : 0|16@1- (0.01,0) [-40|40] "Nm" DriveL', 'SG_ Torque : 0|16@1- (0.01,0) [-400|400] "Nm" DriveL',
     "DriveCmd_L.Torque: its 16 bits code [-327.68, 327.67] only, less than its declared range [-400, 400]"),
    ("BO_ 528 Emg: 2 EmgSensor", "BO_ 513 Emg: 2 EmgSensor", "message 'Emg' has the id 0x201 of message 'Insole_R'"),
    ('BA_ "GenMsgCycleTime" BO_ 528 10;\n', "", "message 'Emg' has no GenMsgCycleTime"),
])
def test_dbc_faults_are_located_in_the_dbc(tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str,
                                           message: str) -> None:
    text = (ROOT / "spec" / "carry_assist.dbc").read_text()
    assert old in text
    (tmp_path / "d.dbc").write_text(text.replace(old, new, 1))
    binding = tmp_path / "b.yaml"
    binding.write_text((ROOT / "spec" / "bindings" / "can_carry_assist.yaml").read_text().replace("../carry_assist.dbc", "d.dbc"))
    assert main(["validate", str(DEFAULT_SPEC), "--can", str(binding)]) == 2
    err = capsys.readouterr().err
    lines = (tmp_path / "d.dbc").read_text().splitlines()
    name = message.split("'")[1] if message.startswith("message") else message.split(".")[0]
    where = next(i for i, ln in enumerate(lines, 1) if ln.startswith("BO_ ") and f" {name}:" in ln)
    if not message.startswith("message"):
        sig = message.split(".")[1].split(":")[0]
        where = next(i for i, ln in enumerate(lines, 1) if i > where and f"SG_ {sig} " in ln)
    assert f"{tmp_path / 'd.dbc'}:{where}:" in err and message in err


def test_1khz_spec_is_the_default_at_1khz() -> None:
    def body(text: str) -> list[str]:
        return [ln for ln in text.splitlines() if not ln.startswith("#")]

    fast = body(SPEC_1KHZ.read_text())
    default = body(DEFAULT_SPEC.read_text())
    assert fast == [ln.replace("name: carry_assist", "name: carry_assist_1khz").replace("rate_hz: 100", "rate_hz: 1000")
                    for ln in default], "tests/specs/carry_assist_1khz.yaml: copy the default spec, then change name and rate"


STATUS_LINE = "status: {message: Status, machine: gait, gait_state: GaitState, fault_bits: FaultBits, tick: Tick, spec_hash: SpecHash}"


@pytest.mark.parametrize("outputs, dbc_edit, at, message", [
    ("{tau_l: SourceL}", None, "SourceL}", "status output 'tau_l' is in Nm but Status.SourceL is in 1"),
    ("{k_l: SourceL}", ('SG_ SourceL : 6|1@1+ (1,0) [0|1]', 'SG_ SourceL : 6|1@1+ (1,0) [0|0.5]'), "SourceL}",
     "Status.SourceL holds [0, 0.5], which cannot hold output 'k_l''s range [0, 1]"),
    ("{k_l: GaitState}", None, "GaitState}", "status output 'k_l': Status.GaitState already carries the status gait_state"),
    ("{k_l: SourceL, k_r: SourceL}", None, "SourceL}", "signal Status.SourceL already carries status output k_l"),
    ("[k_l, SourceL]", None, "[k_l", "status outputs must be a mapping"),
])
def test_status_output_defects_are_located(tmp_path: Path, capsys: pytest.CaptureFixture[str], outputs: str,
                                           dbc_edit: tuple[str, str] | None, at: str, message: str) -> None:
    """`status.outputs` maps spec outputs to signals of the status message: each a signal of its
    own, in the output's unit, whose range holds the output's declared range."""
    dbc = (ROOT / "spec" / "carry_assist.dbc").read_text()
    if dbc_edit is not None:
        assert dbc_edit[0] in dbc
        dbc = dbc.replace(*dbc_edit)
    (tmp_path / "d.dbc").write_text(dbc)
    text = (ROOT / "spec" / "bindings" / "can_carry_assist.yaml").read_text().replace("../carry_assist.dbc", "d.dbc")
    lines = [ln for ln in text.splitlines() if not ln.startswith("status:")]
    lines.append(STATUS_LINE[:-1] + f", outputs: {outputs}}}")
    (tmp_path / "b.yaml").write_text("\n".join(lines) + "\n")
    assert main(["validate", str(DEFAULT_SPEC), "--can", str(tmp_path / "b.yaml")]) == 2
    err = capsys.readouterr().err
    col = lines[-1].rindex(at) + 1  # the last mention: the signal (or the mapping) at fault
    assert err.count(": error: ") == 1 and err.startswith(f"{tmp_path / 'b.yaml'}:{len(lines)}:{col}: error: "), err
    assert message in err
