"""The firmware on the STM32F405 board (hw_runtime/cortex_m4f/stm32f405) under QEMU's
`netduinoplus2`: the vector table the part needs, a walk's CAN frames in and the bus log out
(the same frames and checks as the mps2-an386 runs of test_fw_board), the CPU faults, and the
hardware build (bxCAN, RCC, IWDG) compiling and linking clean.

QEMU has no bxCAN model, so these runs take frames from semihosted files (-DGS_CAN_SEMIHOST);
the driver itself is tested against a register model in test_bxcan. QEMU does not model the
IWDG either: a tick that never completes hangs the emulation, so the watchdog case that
test_fw_board runs on mps2-an386 has no counterpart here."""

from __future__ import annotations

import dataclasses
import struct
import subprocess
from pathlib import Path

import pytest

from gaitspec import ir
from gaitspec.backends.firmware_build import TARGETS, compile_firmware, write_firmware

from .test_fw_board import (
    FAULTS,
    PROVOKE_TICK,
    Firmware,
    Run,
    assert_safe_tail,
    build,
    sync_positions,
    walk_records,
)

STM32 = TARGETS["netduinoplus2"]
FLASH, N_VECTORS = 0x08000000, 16 + 82
CAN1_IRQ = {19: "CAN1_TX_IRQHandler", 20: "CAN1_RX0_IRQHandler", 21: "CAN1_RX1_IRQHandler", 22: "CAN1_SCE_IRQHandler"}


def link(fw: Firmware, name: str, *defines: str, semihost: bool = True) -> Path:
    """The netduinoplus2 target of `gaitspec firmware` with extra defines; without `semihost`
    the hardware build (bxCAN, PLL, IWDG) instead of frames from semihosted files."""
    base = STM32.defines if semihost else tuple(d for d in STM32.defines if d != "-DGS_CAN_SEMIHOST")
    target = dataclasses.replace(STM32, defines=(*base, *defines))
    out = fw.root / name
    write_firmware(fw.generated, target, out)
    elf, _, _ = compile_firmware(fw.spec.name, target, out)
    return elf


def qemu_cmd(elf: Path) -> list[str]:
    return ["qemu-system-arm", "-icount", "shift=0", "-M", "netduinoplus2", "-nographic", "-monitor", "none",
            "-serial", "none", "-chardev", "stdio,id=semihosting",
            "-semihosting-config", "enable=on,target=native,chardev=semihosting", "-kernel", str(elf)]


def run(elf: Path, cwd: Path, frames_in: bytes) -> Run:
    cwd.mkdir(exist_ok=True)
    (cwd / "gs_frames.in").write_bytes(frames_in)
    cmd = qemu_cmd(elf)
    res = subprocess.run(cmd, cwd=cwd, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=120)
    out = cwd / "gs_frames.out"
    return Run(res.returncode, res.stdout + res.stderr, out.read_bytes() if out.exists() else b"")


def symbols(elf: Path) -> dict[int, str]:
    res = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True, check=True)
    return {int(a, 16): n for a, _, n in (line.split() for line in res.stdout.splitlines() if len(line.split()) == 3)}


def vector_table(elf: Path) -> list[int]:
    res = subprocess.run(["arm-none-eabi-objcopy", "-O", "binary", "-j", ".text", str(elf), "/dev/stdout"],
                         capture_output=True, check=True)
    return list(struct.unpack_from(f"<{N_VECTORS}I", res.stdout))


@pytest.fixture(scope="module")
def own(tmp_path_factory: pytest.TempPathFactory, default_spec: ir.Spec) -> Firmware:
    return build(default_spec, "can_carry_assist.yaml", tmp_path_factory.mktemp("fw_stm32"))


@pytest.fixture(scope="module")
def own_elf(own: Firmware) -> Path:
    return link(own, "sync")


def test_vector_table_has_the_16_core_and_82_stm32f405_entries(own_elf: Path) -> None:
    vec = vector_table(own_elf)
    names = symbols(own_elf)
    assert vec[0] == 0x20000000 + 128 * 1024  # initial stack pointer: the top of SRAM
    handlers = vec[1:7] + vec[11:13] + vec[14:]
    # every used entry a Thumb address (bit 0 set) inside flash: no hole shifts a handler
    assert all(v & 1 and FLASH <= v < FLASH + 1024 * 1024 for v in handlers), [hex(v) for v in handlers]
    assert names[vec[1] & ~1] == "Reset_Handler" and names[vec[3] & ~1] == "HardFault_Handler"
    # the CAN1 slots at RM0090 table 61's positions; the driver polls, so they hold the default
    for irq, name in CAN1_IRQ.items():
        assert names.get(vec[16 + irq] & ~1) in (name, "stm32_unexpected_irq")
    unexpected = {a for a, n in names.items() if n == "stm32_unexpected_irq"}
    assert all(v & ~1 in unexpected for v in vec[16:]), "an interrupt slot points somewhere else"


def test_sync_walk_commands_equal_the_model_and_end_safe(own: Firmware, own_elf: Path, tmp_path: Path) -> None:
    from gaitspec.sim.can.replay import replay_log

    ticks = 300
    r = run(own_elf, tmp_path, walk_records(own.binding, ticks))
    assert r.status == 0, r.stdout
    recs = r.records()
    res = replay_log(own.spec, own.binding, r.messages())
    assert res.ticks == ticks and res.missing == 0 and res.compared >= 2 * ticks
    assert res.first is None, str(res.first)
    assert_safe_tail(own.binding, [rec for rec in recs if rec[3] == ticks])
    fig = r.figures()
    assert fig["ticks"] == ticks and fig["tx_refused"] == 0 and fig["overruns"] == 0
    # SysTick at QEMU's fixed 168 MHz: the step is timed, and is a part of the tick
    assert 0 < fig["step_cycles"] < fig["tick_cycles"]


@pytest.mark.parametrize("code", [c for c in sorted(FAULTS) if c != 2])  # 2: the IWDG, not in QEMU
def test_a_fault_sends_the_safe_frames_and_exits_64_plus_its_number(own: Firmware, tmp_path: Path, code: int) -> None:
    from gaitspec.sim.can.replay import replay_log

    elf = link(own, f"provoke{code}", f"-DGS_FW_PROVOKE={code}")
    r = run(elf, tmp_path, walk_records(own.binding, 20))
    assert r.status == 64 + code, r.stdout
    assert f"gs-fw-fault: {FAULTS[code]} {code} " in r.stdout
    recs = r.records()
    syncs = sync_positions(own.binding, recs)
    assert len(syncs) == PROVOKE_TICK + 1
    res = replay_log(own.spec, own.binding, [m for n, m in enumerate(r.messages()) if n < syncs[-1] or m.is_rx is False])
    assert res.ticks == PROVOKE_TICK and res.first is None, str(res.first)
    assert_safe_tail(own.binding, recs[syncs[-1] + 1:])


def test_hardware_build_links_with_bxcan_and_fits_the_part(own: Firmware) -> None:
    elf = link(own, "hardware", "-DGS_STM32_HSE_HZ=8000000", semihost=False)  # the binding's ids and bit rate
    names = set(symbols(elf).values())
    # the bxCAN driver is what the board calls on hardware, not the frame files (startup.c's
    # own fallback handler still links sh_exit, for exceptions the firmware never enables)
    assert {"bxcan_init", "bxcan_transmit", "bxcan_receive", "bxcan_timing_for"} <= names
    assert not {"cs_open", "cs_rx", "cs_tx"} & names
    res = subprocess.run(["arm-none-eabi-size", "-A", str(elf)], capture_output=True, text=True, check=True)
    sizes = {w[0]: int(w[1]) for w in (line.split() for line in res.stdout.splitlines()) if len(w) >= 3 and w[0].startswith(".")}
    assert sizes[".text"] < 1024 * 1024 and sizes[".data"] + sizes[".bss"] < 128 * 1024 - 16 * 1024


def test_under_qemu_the_bxcan_build_finds_no_controller_and_says_so(own: Firmware, tmp_path: Path) -> None:
    # The hardware CAN path on the emulated core: QEMU's netduinoplus2 has no bxCAN (its registers
    # read 0), so INRQ is never acknowledged; the driver's poll budget must end the wait and the
    # board report it, then run on off the bus (no watchdog in QEMU ends that: the run is stopped).
    elf = link(own, "bxcan_in_qemu", "-DGS_SEMIHOST", semihost=False)
    cmd = qemu_cmd(elf)
    try:
        res = subprocess.run(cmd, cwd=tmp_path, stdin=subprocess.DEVNULL, capture_output=True, timeout=3)
        out = res.stdout
    except subprocess.TimeoutExpired as exc:
        out = exc.stdout or b""
    assert b"stm32f405: bxCAN off the bus: INAK never set (no controller or no clock)\n" in out, out
    assert b"gs-fw-fault" not in out
