"""The commands playback, run and replay: exit statuses, located refusals, the README's lines."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import can
import pytest

from gaitspec.can import load_can_binding
from gaitspec.cli import build_parser, main
from gaitspec.sim.can.recorder import Recorder, read_log
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace

from .can_nodes import host_and_playback
from .conftest import ROOT

BINDING = ROOT / "spec" / "bindings" / "can_carry_assist.yaml"
RECORDING = str(bundled_recording("gaitpdb_GaCo01_01.csv"))


@pytest.fixture(scope="module")
def sync_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from gaitspec.frontend import load_spec

    spec = load_spec(ROOT / "spec" / "carry_assist.yaml")
    log = tmp_path_factory.mktemp("cli") / "bus.log"
    trace = load_trace(spec, RECORDING).slice(0, 150)
    host_and_playback(spec, load_can_binding(spec, BINDING), trace, log, as_fast_as_possible=True)
    return log


def test_replay_exits_0_when_equal_and_1_at_a_difference(sync_log: Path, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["replay", str(ROOT / "spec" / "carry_assist.yaml"), str(sync_log)]) == 0
    assert "150 ticks replayed, 300 torque commands compared, 0 differ, 0 missing" in capsys.readouterr().out
    frames = read_log(sync_log)
    i = next(i for i, m in enumerate(frames) if m.arbitration_id == 0x101 and m.data[0] != 0)
    bad = tmp_path / "bad.log"
    with Recorder(bad) as rec:
        for j, m in enumerate(frames):
            data = bytes([m.data[0] ^ 0x02, *m.data[1:]]) if j == i else bytes(m.data)
            rec.record(can.Message(arbitration_id=m.arbitration_id, data=data, is_extended_id=False), rx=m.is_rx)
    assert main(["replay", str(ROOT / "spec" / "carry_assist.yaml"), str(bad)]) == 1
    out = capsys.readouterr().out
    assert re.search(rf"first difference: frame {i} \(tick \d+\): drive left commanded", out)


def test_refusals_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = str(ROOT / "spec" / "carry_assist.yaml")
    assert main(["replay", spec, str(tmp_path / "none.blf")]) == 2
    assert "no such bus log" in capsys.readouterr().err
    assert main(["playback", RECORDING, "--interface", "virtual", "--channel", "x", "--as-fast-as-possible"]) == 2
    assert "give --sync too" in capsys.readouterr().err
    assert main(["playback", RECORDING, "--interface", "virtual", "--channel", "x", "--log", str(tmp_path / "a.txt")]) == 2
    assert "must end in" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("can: 1\ndbc: nowhere.dbc\n", encoding="utf-8")
    assert main(["replay", spec, str(tmp_path / "none.blf"), "--can", str(bad)]) == 2
    assert re.search(r"bad\.yaml:\d+:\d+: ", capsys.readouterr().err)
    assert main(["run", spec, "--interface", "no_such_interface", "--channel", "x"]) == 2
    assert "cannot open the CAN bus" in capsys.readouterr().err


def test_playback_on_the_virtual_bus_counts_what_nobody_answered(tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "alone.blf"
    rc = main(["playback", RECORDING, "--interface", "virtual", "--channel", "alone", "--sync", "--duration", "0.2",
               "--rate-scale", "4", "--log", str(log)])
    out = capsys.readouterr().out
    assert rc == 1 and "frames lost: 40 of 40 commands expected" in out  # no controller on this bus
    # 20 ticks: two insoles in two pages, the EMG and a SYNC each tick, the enable every 2nd (no hip
    # velocity in this recording: no drive frames)
    ids = [m.arbitration_id for m in read_log(log)]
    assert len(ids) == 20 * (4 + 1 + 1) + 10 and ids[:7] == [0x200, 0x200, 0x201, 0x201, 0x210, 0x220, 0x80]


def test_readme_quick_start_names_real_options() -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = text.split("## The runtime in three commands", 1)[1].split("```sh", 1)[1].split("```", 1)[0]
    lines = [shlex.split(line) for line in block.strip().splitlines()]
    assert [w[0] for w in lines] == ["gaitspec", "rt/gaitspec-rt", "gaitspec"]
    parser = build_parser()
    for words in (lines[0], lines[2]):
        parser.parse_args(words[1:])  # exits (SystemExit) on an unknown option
    assert lines[1][1:] == ["--tick", "sync", "--listen", "127.0.0.1:29536", "&"]
