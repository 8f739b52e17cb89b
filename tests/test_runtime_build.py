"""`gaitspec build`: output checked before any work, located errors for a bad binding (status
2), the AK drive binding built and run (enter-motor-mode at start, exit after the zero-torque
commands on SIGTERM), the Makefile it writes rebuilds the same binary, and the portable core
includes nothing beyond <stdint.h>-level headers and compiles for the Cortex-M4F."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import can
import pytest

from gaitspec.backends.runtime_build import C_FLAGS
from gaitspec.can import load_can_binding
from gaitspec.can.ak_mit import ENTER, EXIT
from gaitspec.cli import main as gaitspec_main
from gaitspec.frontend import load_spec
from gaitspec.sim.native.m4f import TARGET_FLAGS

from .runtime_peer import socketcand_bus
from .runtime_procs import Proc

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "spec" / "carry_assist.yaml"
AK = ROOT / "spec" / "bindings" / "can_carry_assist_ak.yaml"


def test_output_path_is_checked_before_any_work(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert gaitspec_main(["build", str(SPEC), "-o", str(blocker / "out")]) == 2
    err = capsys.readouterr().err
    assert "is a file, not a folder" in err and "Traceback" not in err
    assert gaitspec_main(["build", str(tmp_path / "missing.yaml"), "-o", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()  # the spec failed: nothing written


def test_a_bad_binding_is_a_located_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "can_bad.yaml"
    text = AK.read_text(encoding="utf-8").replace("dbc: ../carry_assist.dbc", f"dbc: {ROOT / 'spec' / 'carry_assist.dbc'}")
    bad.write_text(text.replace("signal: Enable", "signal: Enabel"), encoding="utf-8")
    assert gaitspec_main(["build", str(SPEC), "--can", str(bad), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    line = next(k + 1 for k, t in enumerate(text.splitlines()) if "signal: Enable" in t)
    assert f"{bad}:{line}:" in err and "Enabel" in err
    assert not (tmp_path / "o" / "gaitspec-rt").exists()


def test_ak_drives_enter_motor_mode_at_start_and_exit_after_zero_torque(tmp_path: Path) -> None:
    out = tmp_path / "ak"
    assert gaitspec_main(["build", str(SPEC), "--can", str(AK), "-o", str(out)]) == 0
    b = load_can_binding(load_spec(SPEC), AK)
    cmd_ids = {d.command.frame_id for d in b.drives}
    p = Proc([str(out / "gaitspec-rt"), "--tick", "sync", "--listen", "127.0.0.1:0"])
    bus = socketcand_bus(p.port)
    try:
        bus.send(can.Message(arbitration_id=b.encode_sync()[0], data=b.encode_sync()[1], is_extended_id=False))
        seen: list[can.Message] = []
        while not any(b.decode_frame(m.arbitration_id, bytes(m.data)).kind == "status" for m in seen):
            m = bus.recv(5.0)
            assert m is not None
            seen.append(m)
        status, _, _ = p.stop()
        while (m := bus.recv(0.5)) is not None:
            seen.append(m)
    finally:
        bus.shutdown()
        p.kill()
    assert status == 0
    ak = [(m.arbitration_id, bytes(m.data)) for m in seen if m.arbitration_id in cmd_ids]
    # enter-motor-mode once the client is there, then the tick's commands, the zero torque, the exits
    assert sorted(ak[: len(cmd_ids)]) == sorted((i, ENTER) for i in cmd_ids)
    exits = [k for k, (_, d) in enumerate(ak) if d == EXIT]
    assert len(exits) == len(cmd_ids) and exits[-1] == len(ak) - 1 and ENTER not in [d for _, d in ak[len(cmd_ids):]]
    torques = [t for i, d in ak[: exits[0]] if d not in (ENTER, EXIT) for t in b.decode_commands(i, d).values()]
    lsb = 36.0 / 4095  # T_ff: 12 bits over [-18, 18] Nm; zero is the nearest code
    assert len(torques) >= 2 * len(cmd_ids) and all(abs(t) <= lsb / 2 for t in torques)


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed (the Makefile is for boards)")
def test_the_written_makefile_rebuilds_the_binary(tmp_path: Path) -> None:
    out = tmp_path / "rt"
    assert gaitspec_main(["build", str(SPEC), "-o", str(out)]) == 0
    (out / "gaitspec-rt").unlink()
    res = subprocess.run(["make", "-C", str(out)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    res = subprocess.run([str(out / "gaitspec-rt"), "--help"], capture_output=True, text=True)
    assert res.returncode == 0 and "carry_assist" in res.stdout


CORE_HEADERS = {"stdint.h", "stddef.h", "stdbool.h", "string.h"}


def test_the_portable_core_includes_no_posix_and_builds_for_cortex_m4f(tmp_path: Path) -> None:
    core = ROOT / "hw_runtime" / "core"
    for src in sorted(core.glob("*.[ch]")):
        system = set(re.findall(r'^#include <([^>]+)>', src.read_text(encoding="utf-8"), re.M))
        assert system <= CORE_HEADERS, f"{src.name} includes {system - CORE_HEADERS}"
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.skip("arm-none-eabi-gcc is not installed (setup.sh installs gcc-arm-none-eabi); the include check ran")
    out = tmp_path / "rt"
    assert gaitspec_main(["build", str(SPEC), "-o", str(out)]) == 0
    srcs = [*sorted((out / "generated").glob("*.c")), *sorted((out / "runtime" / "core").glob("*.c"))]
    inc = [f"-I{out / d}" for d in ("generated", "runtime", "runtime/core")]
    for src in srcs:  # the same sources the Linux binary links, for the firmware, freestanding
        res = subprocess.run(["arm-none-eabi-gcc", *TARGET_FLAGS, *C_FLAGS, "-ffreestanding", *inc, "-c", str(src),
                              "-o", str(tmp_path / (src.stem + ".o"))], capture_output=True, text=True)
        assert res.returncode == 0, f"{src.name}: {res.stderr}"
