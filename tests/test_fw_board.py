"""The Cortex-M4F firmware (hw_runtime/cortex_m4f: fw_main.c over the portable core, the
mps2-an386 emulation board) under qemu-system-arm: a walk's CAN frames in, the bus log out.

The firmware is built as `gaitspec firmware` builds it (backends.firmware_build: the spec's
runtime-generated C and the target's runtime sources, the firmware flags with warnings as errors,
-nostdlib -lgcc, the step timed through -Wl,--wrap), with a test build's defines added. Its frames
come from gs_frames.in and go to gs_frames.out in QEMU's working folder; the log's commands must
equal the Python model's (replay_log), and every CPU fault, and a tick that never ends (the
watchdog), must leave the safe frames in the log and the fault's exit status.
"""

from __future__ import annotations

import dataclasses
import struct
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import pytest

from gaitspec import ir
from gaitspec.backends.firmware_build import TARGETS, compile_firmware, require, write_firmware
from gaitspec.backends.runtime_build import runtime_generated
from gaitspec.can import CanBinding, load_can_binding
from gaitspec.sim.can.replay import replay_log

from .conftest import ROOT
from .runtime_peer import FAULT, walk

FW = ROOT / "hw_runtime" / "cortex_m4f"
BINDINGS = ROOT / "spec" / "bindings"
RECORD = struct.Struct("<IBBH8s")
EXTENDED = 0x80000000
MPS2 = TARGETS["mps2-an386"]
FAULTS = {2: "NMI", 3: "HardFault", 4: "MemManage", 5: "BusFault", 6: "UsageFault"}
PROVOKE_TICK = 5  # fw_main.c's default GS_FW_PROVOKE_TICK


@dataclass(frozen=True)
class Firmware:
    """One spec and binding's generated C; `variant` builds an ELF with extra defines."""

    spec: ir.Spec
    binding: CanBinding
    generated: dict[str, str]
    root: Path

    def variant(self, name: str, *defines: str) -> Path:
        out = self.root / name
        target = dataclasses.replace(MPS2, defines=(*MPS2.defines, *defines))
        write_firmware(self.generated, target, out)
        elf, _, _ = compile_firmware(self.spec.name, target, out)
        return elf


def build(spec: ir.Spec, binding_file: str, root: Path) -> Firmware:
    require("arm-none-eabi-gcc", "qemu-system-arm")
    binding = load_can_binding(spec, BINDINGS / binding_file)
    generated = runtime_generated(spec, binding, "spec/carry_assist.yaml", f"spec/bindings/{binding_file}")
    return Firmware(spec, binding, generated, root)


@pytest.fixture(scope="module")
def own(tmp_path_factory: pytest.TempPathFactory, default_spec: ir.Spec) -> Firmware:
    return build(default_spec, "can_carry_assist.yaml", tmp_path_factory.mktemp("fw_own"))


@pytest.fixture(scope="module")
def own_elf(own: Firmware) -> Path:
    return own.variant("sync")


# ---------------------------------------------------------------- frame files and runs


def walk_records(binding: CanBinding, ticks: int, first: int = 0) -> bytes:
    """gs_frames.in for a scripted walk: each tick's sensor frames, then its SYNC, tick field k."""
    out = bytearray()
    for k in range(first, first + ticks):
        for fid, data in [*binding.encode_inputs(walk(k), k), binding.encode_sync()]:
            out += RECORD.pack(fid | (EXTENDED if fid > 0x7FF else 0), len(data), 0, k & 0xFFFF, data.ljust(8, b"\0"))
    return bytes(out)


@dataclass
class Run:
    status: int
    stdout: str
    log: bytes  # gs_frames.out

    def records(self) -> list[tuple[int, bool, bytes, int]]:
        """(id, sent by the firmware, data, tick field) per record."""
        assert len(self.log) % RECORD.size == 0
        out = []
        for n in range(0, len(self.log), RECORD.size):
            word, dlc, flags, tick, data = RECORD.unpack_from(self.log, n)
            assert dlc <= 8 and flags in (0, 1)
            out.append((word & 0x1FFFFFFF, bool(flags & 1), bytes(data[:dlc]), tick))
        return out

    def messages(self, upto: int | None = None) -> list[can.Message]:
        return [can.Message(arbitration_id=fid, data=data, is_extended_id=fid > 0x7FF, is_rx=not tx)
                for fid, tx, data, _ in self.records()[:upto]]

    def figures(self) -> dict[str, int]:
        got: dict[str, int] = {}
        for line in self.stdout.splitlines():
            if line.startswith("gs-fw: "):
                words = line.split()[1:]
                got.update(zip(words[::2], map(int, words[1::2]), strict=True))
        return got


def qemu_command(elf: Path, icount: bool) -> list[str]:
    cmd = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
           "-chardev", "stdio,id=semihosting", "-semihosting-config", "enable=on,target=native,chardev=semihosting",
           "-kernel", str(elf)]
    return [cmd[0], "-icount", "shift=0", *cmd[1:]] if icount else cmd


def run(elf: Path, cwd: Path, frames_in: bytes | None, icount: bool = True, extra: Sequence[str] = ()) -> Run:
    cwd.mkdir(exist_ok=True)
    if frames_in is not None:
        (cwd / "gs_frames.in").write_bytes(frames_in)
    res = subprocess.run([*qemu_command(elf, icount), *extra], cwd=cwd, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=120)
    out = cwd / "gs_frames.out"
    return Run(res.returncode, res.stdout + res.stderr, out.read_bytes() if out.exists() else b"")


def decoded(binding: CanBinding, frames: Sequence[tuple[int, bool, bytes, int]]) -> list[Any]:
    return [binding.decode_frame(fid, data) for fid, tx, data, _ in frames if tx]


def assert_safe_tail(binding: CanBinding, tail: Sequence[tuple[int, bool, bytes, int]]) -> None:
    """The frames after the last completed tick: zero torque on every drive and a status with the
    SHUTDOWN bit (and the drives' stop frames, for a protocol that has them), nothing else."""
    torques: dict[str, float] = {}
    status = []
    for d in decoded(binding, tail):
        if d.kind == "command":
            torques.update(d.torques)
        elif d.kind == "status":
            status.append(d.status)
    assert torques == {dr.name: 0.0 for dr in binding.drives}, torques
    assert len(status) == 1 and status[0].fault_bits & FAULT["SHUTDOWN"]
    assert all(tx for _, tx, _, _ in tail), "a frame was read after the firmware went safe"


def sync_positions(binding: CanBinding, recs: Sequence[tuple[int, bool, bytes, int]]) -> list[int]:
    sync_id = binding.encode_sync()[0]
    return [n for n, (fid, tx, _, _) in enumerate(recs) if not tx and fid == sync_id]


# ---------------------------------------------------------------- the runs


def test_sync_walk_commands_equal_the_model_and_end_safe(own: Firmware, own_elf: Path, tmp_path: Path) -> None:
    ticks = 300
    frames_in = walk_records(own.binding, ticks)
    r = run(own_elf, tmp_path, frames_in)
    assert r.status == 0, r.stdout
    recs = r.records()
    # every frame read is echoed where it was consumed, in order, with its tick
    rx = b"".join(RECORD.pack(fid | (EXTENDED if fid > 0x7FF else 0), len(d), 0, t, d.ljust(8, b"\0"))
                  for fid, tx, d, t in recs if not tx)
    assert rx == frames_in
    res = replay_log(own.spec, own.binding, r.messages())
    assert res.ticks == ticks and res.missing == 0 and res.compared >= 2 * ticks
    assert res.first is None, str(res.first)
    torques = [t for d in decoded(own.binding, recs) if d.kind == "command" for t in d.torques.values()]
    assert max(abs(t) for t in torques) > 1.0  # the walk was assisted, not a run of zeros
    # sent frames carry the tick that sent them; the safe frames come after the last tick
    assert_safe_tail(own.binding, [rec for rec in recs if rec[3] == ticks])
    assert {rec[3] for rec in recs if rec[1]} == set(range(ticks + 1))
    fig = r.figures()
    assert fig["ticks"] == ticks and fig["rx"] == len(frames_in) // RECORD.size
    assert fig["tx_refused"] == 0 and fig["overruns"] == 0 and fig["fault_bits"] == FAULT["SHUTDOWN"]
    # the step alone is timed inside the tick: both measured, the step the smaller part
    assert 0 < fig["step_cycles"] < fig["tick_cycles"] and 0 < fig["step_max"] <= fig["tick_max"]


@pytest.mark.parametrize("code", sorted(FAULTS))
def test_a_fault_sends_the_safe_frames_and_exits_64_plus_its_number(own: Firmware, tmp_path: Path, code: int) -> None:
    elf = own.variant(f"provoke{code}", f"-DGS_FW_PROVOKE={code}")
    r = run(elf, tmp_path, walk_records(own.binding, 20), icount=code != 2)
    assert r.status == 64 + code, r.stdout
    assert f"gs-fw-fault: {FAULTS[code]} {code} " in r.stdout
    assert "gs-fw: ticks" not in r.stdout  # the run did not reach its normal end
    recs = r.records()
    syncs = sync_positions(own.binding, recs)
    assert len(syncs) == PROVOKE_TICK + 1  # the tick that faulted read its SYNC and stopped there
    # ticks before the fault: the model's commands; without the faulted tick's SYNC, what
    # follows must be the safe state
    res = replay_log(own.spec, own.binding, [m for n, m in enumerate(r.messages()) if n < syncs[-1] or m.is_rx is False])
    assert res.ticks == PROVOKE_TICK and res.first is None, str(res.first)
    assert_safe_tail(own.binding, recs[syncs[-1] + 1:])


def test_a_hung_watchdog_handler_ends_in_the_watchdog_reset(own: Firmware, tmp_path: Path) -> None:
    # GS_FW_PROVOKE=7: the tick hangs and so does the NMI handler of the watchdog's first expiry;
    # only its second expiry (RESEN) ends the run, with a system reset, which -no-reboot turns
    # into QEMU's exit (without it the firmware would boot again).
    elf = own.variant("provoke7", "-DGS_FW_PROVOKE=7")
    frames_in = walk_records(own.binding, 20)
    r = run(elf, tmp_path / "reset", frames_in, icount=False, extra=("-no-reboot",))
    assert r.status == 0 and "gs-fw" not in r.stdout, r.stdout  # no report: the reset cut it short
    # the same run with QEMU told to report the watchdog's reset instead of doing it: it fires
    (tmp_path / "debug").mkdir()
    (tmp_path / "debug" / "gs_frames.in").write_bytes(frames_in)
    with subprocess.Popen([*qemu_command(elf, icount=False), "-action", "watchdog=debug"], cwd=tmp_path / "debug",
                          stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) as p:
        try:
            assert p.stderr is not None
            assert p.stderr.readline().strip() == "watchdog: timer fired"
        finally:
            p.kill()


def test_a_full_mailbox_is_counted_and_a_transport_fault_never_a_wait(own: Firmware, tmp_path: Path) -> None:
    # -DGS_MPS2_TX_FULL_TICK=7: the board refuses every frame of tick 7 (no mailbox free)
    elf = own.variant("txfull", "-DGS_MPS2_TX_FULL_TICK=7")
    r = run(elf, tmp_path, walk_records(own.binding, 20))
    assert r.status == 0, r.stdout
    recs = r.records()
    assert not [rec for rec in recs if rec[1] and rec[3] == 7]  # tick 7 sent nothing
    fig = r.figures()
    assert fig["ticks"] == 20 and fig["tx_refused"] >= len(own.binding.drives) + 1  # commands and status
    assert fig["fault_bits"] & FAULT["TRANSPORT"]
    # the next ticks are zero torque with the TRANSPORT bit in their status: the replay (which
    # counts commands per drive, so it takes the lost tick for a loss where the zero torque
    # begins) finds the transport fault and no difference
    res = replay_log(own.spec, own.binding, r.messages())
    assert res.first is None, str(res.first)
    assert res.port_faults == [7]
    status = [d.status for d in decoded(own.binding, [rec for rec in recs if rec[3] == 8]) if d.kind == "status"]
    assert status and status[0].fault_bits & FAULT["TRANSPORT"]


def test_a_malformed_frame_file_exits_2_after_the_safe_frames(own: Firmware, own_elf: Path, tmp_path: Path) -> None:
    good = walk_records(own.binding, 10)
    bad = bytearray(walk_records(own.binding, 1, first=10))
    bad[4] = 9  # dlc 9: no classic frame
    r = run(own_elf, tmp_path / "dlc", good + bytes(bad))
    assert r.status == 2, r.stdout
    recs = r.records()
    res = replay_log(own.spec, own.binding, r.messages())
    assert res.ticks == 10 and res.first is None, str(res.first)
    assert_safe_tail(own.binding, [rec for rec in recs if rec[3] == 10])
    cut = run(own_elf, tmp_path / "cut", good + bytes(bad[:5]))
    assert cut.status == 2 and cut.figures()["ticks"] == 10


def test_without_a_frame_file_the_run_is_an_io_error(own_elf: Path, tmp_path: Path) -> None:
    r = run(own_elf, tmp_path, None)
    assert r.status == 1 and r.figures()["ticks"] == 0


def test_timer_mode_ticks_on_its_own_clock_and_never_reads_a_frame_early(own: Firmware, tmp_path: Path) -> None:
    # -icount shift=7: 128 ns of emulated time per instruction, so the 10 ms between ticks pass
    # in 78k instructions of polling and the run is deterministic (on the host's clock a delayed
    # tick is an overrun, latched until the enable is released). Frames are stamped with their
    # arrival time, not the tick's, so the inputs' ages differ from a SYNC run's and the
    # commands are not compared with the model tick for tick.
    elf = own.variant("timer", "-DGS_FW_TIMER")
    ticks = 60
    frames_in = walk_records(own.binding, ticks)
    r = run(elf, tmp_path, frames_in, icount=False, extra=("-icount", "shift=7"))
    assert r.status == 0, r.stdout
    assert r.figures()["overruns"] == 0
    recs = r.records()
    echoed = [rec for rec in recs if not rec[1]]
    assert [(fid, d) for fid, _, d, _ in echoed] == [(fid, d) for fid, _, d, _ in Run(0, "", frames_in).records()]
    # the paced reader hands out tick k's frames only once the core has reached tick k
    sent_for = [RECORD.unpack_from(frames_in, n)[3] for n in range(0, len(frames_in), RECORD.size)]
    assert all(echo[3] >= k for echo, k in zip(echoed, sent_for, strict=True))
    res = replay_log(own.spec, own.binding, r.messages())
    assert r.figures()["ticks"] == ticks and res.ticks == ticks and res.missing == 0
    torques = [t for d in decoded(own.binding, recs) if d.kind == "command" for t in d.torques.values()]
    assert max(abs(t) for t in torques) > 1.0
    assert_safe_tail(own.binding, [rec for rec in recs if rec[1] and rec[3] == ticks])


def test_ak_drives_get_their_start_frames_first_and_stop_frames_last(default_spec: ir.Spec, tmp_path: Path) -> None:
    ak = build(default_spec, "can_carry_assist_ak.yaml", tmp_path / "ak")
    r = run(ak.variant("sync"), tmp_path / "run", walk_records(ak.binding, 30))
    assert r.status == 0, r.stdout
    recs = r.records()
    enter, stop = bytes.fromhex("ffffffffffffff" "fc"), bytes.fromhex("ffffffffffffff" "fd")
    drives = len(ak.binding.drives)
    assert [(tx, d) for _, tx, d, _ in recs[:drives]] == [(True, enter)] * drives  # before any frame is read
    assert [(tx, d) for _, tx, d, _ in recs[-drives:]] == [(True, stop)] * drives
    res = replay_log(default_spec, ak.binding, r.messages())
    assert res.ticks == 30 and res.first is None, str(res.first)


ROUND_CHECK = r"""
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
double fw_round(double x);
void *fw_memmove(void *dst, const void *src, size_t n);
static int differ(double a, double b) { return memcmp(&a, &b, sizeof a) != 0 && !(isnan(a) && isnan(b)); }
int main(void)
{
    static const double edge[] = {0.5, -0.5, 1.5, -1.5, 2.5, 0.49999999999999994, -0.49999999999999994,
        2.4999999999999996, 0.9999999999999999, 4503599627370495.5, 4503599627370496.0, -0.0, 0.0,
        1e300, -1e-300, INFINITY, -INFINITY, NAN, -12.5, 3.0517578125e-05};
    uint64_t s = 88172645463325252u;
    long bad = 0;
    long i;
    char buf[8] = "abcdefg";
    for (i = 0; i < (long)(sizeof edge / sizeof edge[0]); i++) {
        bad += differ(fw_round(edge[i]), round(edge[i]));
    }
    for (i = 0; i < 2000000; i++) {
        uint64_t u;
        double x;
        s ^= s << 13; s ^= s >> 7; s ^= s << 17;
        u = s;
        if (i & 1) { /* exponents 2^-10 .. 2^60, where rounding has work to do */
            u = (u & 0x800FFFFFFFFFFFFFu) | ((uint64_t)(1013u + (s >> 40) % 70u) << 52);
        }
        memcpy(&x, &u, sizeof x);
        bad += differ(fw_round(x), round(x));
    }
    fw_memmove(buf + 1, buf, 6); /* overlapping, forwards */
    bad += strcmp(buf, "aabcdef") != 0;
    fw_memmove(buf, buf + 1, 6); /* overlapping, backwards */
    bad += strcmp(buf, "abcdeff") != 0;
    printf("%ld\n", bad);
    return bad != 0;
}
"""


def test_fw_libc_round_equals_the_c_library_on_every_kind_of_double(tmp_path: Path) -> None:
    # fw_libc.c replaces libm's round() in the image (cantools' encoders call it): it must give
    # the very codes the Linux runtime's glibc gives. Compiled for the host under other names.
    (tmp_path / "check.c").write_text(ROUND_CHECK, encoding="utf-8")
    names = ["-Dround=fw_round", "-Dmemset=fw_memset", "-Dmemcpy=fw_memcpy", "-Dmemmove=fw_memmove"]
    exe = tmp_path / "check"
    res = subprocess.run(["cc", "-std=c99", "-O2", "-fno-builtin", "-Wall", "-Wextra", "-Werror", "-c", *names,
                          str(FW / "fw_libc.c"), "-o", str(tmp_path / "fw_libc.o")], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    res = subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", str(tmp_path / "check.c"),
                          str(tmp_path / "fw_libc.o"), "-lm", "-o", str(exe)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "0", out.stdout

