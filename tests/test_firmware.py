"""`gaitspec firmware`: the Cortex-M4F firmware built for both boards, measured against its
budgets, and run under QEMU on recordings and generated traces, its commands equal to the
Python model's (replay of its bus log) and, frame for frame, to the Linux runtime's in SYNC mode.

One firmware per board and framework and one Linux runtime per framework are built per module
(`_Builds`); each recording or trace is one QEMU run. GAITSPEC_FW_ALL_RECORDINGS=1 runs every
bundled recording instead of one per framework (CI runs one per framework, whole).
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from gaitspec import ir
from gaitspec.backends import firmware_build as fb
from gaitspec.backends.runtime_build import build_runtime
from gaitspec.can import load_can_binding
from gaitspec.cli import main
from gaitspec.frontend import load_spec
from gaitspec.sim.can.schedule import SyncSchedule
from gaitspec.sim.native import firmware_run as fr
from gaitspec.sim.traces.trace import Trace
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace

from .conftest import DEFAULT_SPEC, ROOT
from .strategies import traces_for

BINDING = ROOT / "spec" / "bindings" / "can_carry_assist.yaml"
FOOT, AV = "foot_sensors", "actuators_velocity"
RECORDINGS = {FOOT: ["gaitpdb_GaCo01_01.csv", "gaitpdb_GaCo02_01.csv", "gaitpdb_GaCo03_01.csv"],
              AV: ["gaitprint_healthy_young.csv", "gaitprint_healthy_middle.csv"]}
ALL = os.environ.get("GAITSPEC_FW_ALL_RECORDINGS") == "1"
CASES = [(fw, rec) for fw, recs in RECORDINGS.items() for rec in (recs if ALL else recs[:1])]


@pytest.fixture(scope="module", autouse=True)
def _tools() -> None:
    fb.require("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size", "qemu-system-arm")  # fails naming the package


class _Builds:
    """Firmware per (board, framework) through `gaitspec firmware`, Linux runtimes per framework,
    built on first use; the table each firmware build printed."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.fw: dict[tuple[str, str], fb.FirmwareBuild] = {}
        self.printed: dict[tuple[str, str], str] = {}
        self.linux: dict[str, Path] = {}
        self.specs: dict[str, ir.Spec] = {}

    def spec(self, framework: str) -> ir.Spec:
        if framework not in self.specs:
            self.specs[framework] = load_spec(DEFAULT_SPEC, {"framework": framework})
        return self.specs[framework]

    def binding(self, framework: str) -> Any:
        return load_can_binding(self.spec(framework), BINDING)

    def firmware(self, board: str, framework: str, capsys: pytest.CaptureFixture[str]) -> fb.FirmwareBuild:
        key = (board, framework)
        if key not in self.fw:
            out = self.root / f"fw-{board}-{framework}"
            capsys.readouterr()
            assert main(["firmware", str(DEFAULT_SPEC), "--target", board, "--can", str(BINDING),
                         "--set", f"framework={framework}", "-o", str(out)]) == 0
            self.printed[key] = capsys.readouterr().out
            spec = self.spec(framework)
            tgt = fb.TARGETS[board]
            self.fw[key] = fb.measure(spec.name, tgt, out, out / f"{spec.name}.elf",
                                      out / "obj" / f"generated__{spec.name}.o", sorted((out / "obj").glob("*.ci")),
                                      tgt.budgets)
        return self.fw[key]

    def runtime(self, framework: str) -> Path:
        if framework not in self.linux:
            spec = self.spec(framework)
            built = build_runtime(spec, self.binding(framework), "carry_assist.yaml", "can_carry_assist.yaml",
                                  self.root / f"rt-{framework}")
            self.linux[framework] = built.binary
        return self.linux[framework]


@pytest.fixture(scope="module")
def builds(tmp_path_factory: pytest.TempPathFactory) -> Iterator[_Builds]:
    yield _Builds(tmp_path_factory.mktemp("firmware"))


def _check_run(builds: _Builds, board: str, framework: str, trace: Trace, capsys: pytest.CaptureFixture[str],
               inject: dict[int, list[tuple[int, bytes]]] | None = None) -> tuple[fr.QemuRun, Any]:
    """One QEMU run of the trace: status 0, every tick answered, every command equal to the
    Python model's and every frame equal to the Linux runtime's."""
    spec, binding = builds.spec(framework), builds.binding(framework)
    built = builds.firmware(board, framework, capsys)
    ticks = list(SyncSchedule(spec, binding, trace).ticks(inject=inject))
    run = fr.run_qemu(built.elf, built.target, ticks)
    assert run.status == 0, (run.status_text, run.stdout)
    assert run.figures is not None and run.figures["ticks"] == trace.ticks
    res = fr.compare_with_model(spec, binding, run)
    assert res.ticks == trace.ticks and res.missing == 0 and res.compared >= 2 * trace.ticks
    assert res.first is None, str(res.first)
    linux = fr.run_linux_sync(builds.runtime(framework), binding, ticks)
    diff = fr.first_frame_difference(fr.by_tick(run.records, binding), linux)
    assert diff is None, diff
    return run, res


# ---------------------------------------------------------------- build, sizes, budgets


def test_size_table_is_printed_and_measured(builds: _Builds, capsys: pytest.CaptureFixture[str]) -> None:
    b = builds.firmware("mps2-an386", FOOT, capsys)
    text = builds.printed[("mps2-an386", FOOT)]
    img = subprocess.run(["arm-none-eabi-size", str(b.elf)], capture_output=True, text=True, check=True)
    text_, data, bss = (int(x) for x in img.stdout.splitlines()[1].split()[:3])
    assert (b.image.text, b.image.data, b.image.bss) == (text_, data, bss)
    assert "whole image" in text and f"{text_:>8} {data:>8} {bss:>8}" in text
    assert 0 < b.step.text < b.image.text and f"{b.step.text:>8}" in text
    assert f"state struct {b.state_bytes} B, parameter struct {b.params_bytes} B" in text
    # the step's state holds at least one byte per machine and the parameters a real each
    spec = builds.spec(FOOT)
    assert b.state_bytes >= len(spec.machines) and b.params_bytes >= 4 * len(spec.params)
    # the deepest path starts at the tick and its sum is at least the frames along it
    assert b.stack.path[0] == fb.TICK_ROOT and f"worst-case tick stack {b.stack.bytes} B" in text
    own = fb.function_stacks(sorted((b.out_dir / "obj").glob("*.ci")))
    assert b.stack.bytes >= sum(own.get(f, 0) for f in b.stack.path) > 0
    for name in fb.BUDGET_NAMES:
        assert b.figures[name] <= b.budgets[name]
    assert text.count(" ok") == len(fb.BUDGET_NAMES)


def test_budget_exceeded_names_the_figure(builds: _Builds, capsys: pytest.CaptureFixture[str]) -> None:
    b = builds.firmware("mps2-an386", FOOT, capsys)
    tight = dataclasses.replace(b, budgets={**b.budgets, "stack": b.stack.bytes - 1})
    with pytest.raises(fb.BudgetExceeded, match=rf"spec\.yaml: worst-case tick stack {b.stack.bytes} B exceeds "
                                                rf"the budget of {b.stack.bytes - 1} B of target mps2-an386"):
        fb.check_budgets(tight, "spec.yaml")
    flash = dataclasses.replace(b, budgets={**b.budgets, "flash": 1000})
    with pytest.raises(fb.BudgetExceeded, match=r"flash \(image \.text \+ \.data\) \d+ B exceeds the budget of 1000 B"):
        fb.check_budgets(flash, "spec.yaml")


def test_budget_refused_on_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["firmware", str(DEFAULT_SPEC), "--target", "netduinoplus2", "--budget", "stack=100",
                   "-o", str(tmp_path / "fw")])
    err = capsys.readouterr().err
    assert status == 2
    assert "carry_assist.yaml: worst-case tick stack " in err
    assert "B exceeds the budget of 100 B of target netduinoplus2" in err and "Traceback" not in err
    assert main(["firmware", str(DEFAULT_SPEC), "--target", "mps2-an386", "--budget", "heap=1", "-o",
                 str(tmp_path / "fw2")]) == 2
    assert "expected NAME=BYTES with NAME one of flash, ram, stack" in capsys.readouterr().err


def test_bad_spec_is_located(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    text = DEFAULT_SPEC.read_text().replace("rate_hz: 100", "rate_hz: fast", 1)
    assert text != DEFAULT_SPEC.read_text()
    bad.write_text(text)
    assert main(["firmware", str(bad), "--target", "mps2-an386", "--can", str(BINDING), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    line = 1 + text.split("rate_hz: fast")[0].count("\n")
    assert f"bad.yaml:{line}:" in err and "Traceback" not in err
    assert not (tmp_path / "o" / "carry_assist.elf").exists()


def test_missing_tool_names_the_package(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))
    assert main(["firmware", str(DEFAULT_SPEC), "--target", "mps2-an386", "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "arm-none-eabi-gcc is not installed" in err and "apt-get install gcc-arm-none-eabi" in err


# ---------------------------------------------------------------- frame files


def test_frame_records_round_trip_and_group_by_tick(builds: _Builds) -> None:
    ticks = [[(0x101, b"\x01\x02"), (0x12345, b""), (0x80, b"")], [(0x80, b"")]]
    blob = fr.encode_frames(ticks)
    assert len(blob) == 4 * fr.RECORD.size
    recs = fr.decode_records(blob)
    assert [(r.frame_id, r.data, r.extended, r.tick) for r in recs] == [
        (0x101, b"\x01\x02", False, 0), (0x12345, b"", True, 0), (0x80, b"", False, 0), (0x80, b"", False, 1)]
    with pytest.raises(ValueError, match="no whole number"):
        fr.decode_records(blob[:-1])
    # the controller's frames: commands of both drives and the status every tick, the heartbeat
    # at tick 0; what follows the last tick's frames is the safe state at the end of the input
    binding = builds.binding(FOOT)
    sync = binding.encode_sync()
    cmd = [(int(d.command.frame_id), bytes([n])) for n, d in enumerate(binding.drives)]
    status, hb = (int(binding.status.message.frame_id), b"\x01"), (int(binding.heartbeat.message.frame_id), b"\x02")
    assert binding.cycle_ticks(binding.status.message) == 1 < binding.cycle_ticks(binding.heartbeat.message)

    def rx(f: tuple[int, bytes]) -> fr.Record:
        return fr.Record(f[0], f[1], False, 0)

    def tx(f: tuple[int, bytes]) -> fr.Record:
        return fr.Record(f[0], f[1], True, 0)

    bus = [tx(hb), rx((0x200, b"\x00")), rx(sync), *map(tx, [*cmd, status, hb]), rx(sync), *map(tx, [*cmd, status]),
           *map(tx, [*cmd, status, hb])]
    log = fr.by_tick(bus, binding)
    assert log.start == [hb] and log.ticks == [[*cmd, status, hb], [*cmd, status]] and log.tail == [*cmd, status, hb]


def test_malformed_frame_file_exits_2(builds: _Builds, capsys: pytest.CaptureFixture[str]) -> None:
    b = builds.firmware("mps2-an386", FOOT, capsys)
    bad = fr.RECORD.pack(0x101, 9, 0, 0, bytes(8))  # a dlc of 9
    run = fr.run_qemu_file(b.elf, b.target, bad)
    assert run.status == 2 and run.status_text == "malformed frame file"


# ---------------------------------------------------------------- whole recordings


@pytest.mark.parametrize(("framework", "recording"), CASES)
def test_whole_recording_equals_model_and_linux_runtime(builds: _Builds, framework: str, recording: str,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    trace = load_trace(builds.spec(framework), bundled_recording(recording))
    run, res = _check_run(builds, "mps2-an386", framework, trace, capsys)
    names = {s.index: s.name for s in builds.binding(framework).status_machine.states}
    seen = {names[s] for s in res.gait_states}
    assert {"double_stance", "single_stance_l", "single_stance_r"} <= seen, seen  # the walk was detected
    assert 300 < run.per_tick("step") < run.per_tick("tick")


def test_stm32_board_equals_mps2_frame_for_frame(builds: _Builds, capsys: pytest.CaptureFixture[str]) -> None:
    spec, binding = builds.spec(FOOT), builds.binding(FOOT)
    trace = load_trace(spec, bundled_recording(RECORDINGS[FOOT][0])).slice(0, 1500)
    stm, _ = _check_run(builds, "netduinoplus2", FOOT, trace, capsys)
    mps = fr.run_qemu(builds.firmware("mps2-an386", FOOT, capsys).elf, fb.TARGETS["mps2-an386"],
                      SyncSchedule(spec, binding, trace).ticks())
    assert [(r.frame_id, r.data, r.tx) for r in stm.records] == [(r.frame_id, r.data, r.tx) for r in mps.records]
    # the same code on both boards: instruction counts within 10 % (the boards' counters differ)
    assert abs(stm.per_tick("step") - mps.per_tick("step")) < 0.1 * mps.per_tick("step")


def test_stm32_board_switches_framework_by_parameter_frame(builds: _Builds, capsys: pytest.CaptureFixture[str]) -> None:
    """The other framework on the same firmware: the parameter set over CAN before tick 0."""
    spec, binding = builds.spec(FOOT), builds.binding(FOOT)
    trace = load_trace(spec, bundled_recording(RECORDINGS[AV][0])).slice(0, 1500)
    inject = {0: [binding.encode_param_set("framework", AV)]}
    _, res = _check_run(builds, "netduinoplus2", FOOT, trace, capsys, inject=inject)
    names = {s.index: s.name for s in binding.status_machine.states}
    assert {"single_stance_l", "single_stance_r"} <= {names[g] for g in res.gait_states}  # hip velocities used


# ---------------------------------------------------------------- generated traces


# Each example is a QEMU run and a Linux runtime run: a handful, and no shrinking (a failure
# prints the whole trace drawn).
@settings(max_examples=4, deadline=None, phases=[Phase.explicit, Phase.reuse, Phase.generate],
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_generated_traces_equal_model_and_linux_runtime(builds: _Builds, capsys: pytest.CaptureFixture[str],
                                                        data: st.DataObject) -> None:
    framework = data.draw(st.sampled_from([FOOT, AV]), label="framework")
    trace = data.draw(traces_for(builds.spec(framework), max_ticks=120), label="trace")
    _check_run(builds, "mps2-an386", framework, trace, capsys)


def test_readme_firmware_line_names_real_options() -> None:
    import shlex

    from gaitspec.cli import build_parser

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = text.split("## The firmware on a Cortex-M4F", 1)[1].split("```sh", 1)[1].split("```", 1)[0]
    words = shlex.split(block.strip())
    args = build_parser().parse_args(words[1:])  # exits (SystemExit) on an unknown option
    assert words[0] == "gaitspec" and args.command == "firmware" and args.target in fb.TARGETS
    assert (ROOT / args.qemu).exists() and (ROOT / args.spec).exists()
