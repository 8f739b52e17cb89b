"""The STM32F405 bxCAN driver against a register model on the host (QEMU has no bxCAN).

tests/c/bxcan_test.c includes hw_runtime/cortex_m4f/stm32f405/bxcan.c with the hardware's side
of each handshake played by a model (INRQ -> INAK, RFOM releases, FOVR cleared by a write of 1);
each C test asserts the register values RM0090 chapter 32 prescribes. Compiled with the
firmware's warning set, so the driver stays clean under -Wconversion -pedantic on the host too."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from gaitspec.backends.runtime_build import RUNTIME_SRC

from .runtime_procs import C_TESTS

STM32 = RUNTIME_SRC / "cortex_m4f" / "stm32f405"
HOST_FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion", "-Wshadow")
TESTS = (
    "register_layout", "init_handshake", "init_timeout", "leave_init_timeout", "bit_timing", "filters_ids",
    "filters_accept_all_and_refusals", "transmit_mailboxes", "transmit_refuses_what_bxcan_cannot_carry",
    "receive_fifo0_release", "receive_fifo1_in_bus_order", "receive_extended_and_dlc",
    "receive_remote_and_overrun", "bus_off_reported", "tx_queue_keeps_the_order", "tx_queue_full_and_refusals",
    "tx_abort_after_bus_off",
)


@pytest.fixture(scope="module")
def bxcan_test(tmp_path_factory: pytest.TempPathFactory) -> Path:
    exe = tmp_path_factory.mktemp("bxcan") / "bxcan_test"
    cmd = ["cc", *HOST_FLAGS, f"-I{RUNTIME_SRC / 'core'}", f"-I{STM32}", str(C_TESTS / "bxcan_test.c"), "-o", str(exe)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return exe


def test_every_c_test_is_run_here(bxcan_test: Path) -> None:
    listed = subprocess.run([str(bxcan_test)], capture_output=True, text=True, check=True).stdout.split()
    assert tuple(listed) == TESTS


@pytest.mark.parametrize("name", TESTS)
def test_bxcan(bxcan_test: Path, name: str) -> None:
    res = subprocess.run([str(bxcan_test), name], capture_output=True, text=True)
    assert res.returncode == 0 and res.stdout.strip() == f"PASS {name}", res.stdout + res.stderr
