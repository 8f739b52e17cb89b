"""Run a spec's generated C on an emulated Cortex-M4F (QEMU `-M mps2-an386`) and compare it
with the x86 build bit for bit.

`build_firmware` writes the spec's C (`write_c`), a header holding a trace as const arrays with
the glue to the spec's types (`fw_trace.h`, from gaitspec.sim.native.m4f_header), and links them with the bare-metal runner in
hw_runtime/cortex_m4f (startup, semihosting, main) using arm-none-eabi-gcc. `run_qemu` runs the
ELF; `parse_dump` turns its output into a RunResult; `compare_with_x86` runs the same trace
through `cbridge.run_c` and returns the first difference (NaN canonicalised), or None.

The tools come from Debian packages (setup.sh installs them); a missing one raises ToolMissing
with the package to install, so that a test fails with that message rather than skipping.
"""

from __future__ import annotations

import subprocess
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gaitspec import ir
from gaitspec.backends.c_model import write_c
from gaitspec.backends.firmware_build import C_FLAGS as C_FLAGS  # re-exported: the bench builds with them
from gaitspec.backends.firmware_build import TARGET_FLAGS as TARGET_FLAGS
from gaitspec.backends.firmware_build import ToolMissing as ToolMissing  # re-exported: callers catch m4f.ToolMissing
from gaitspec.backends.firmware_build import require as require
from gaitspec.backends.firmware_build import size_of, symbol_sizes
from gaitspec.sim.native.cbridge import first_difference, run_c
from gaitspec.sim.native.m4f_header import trace_header
from gaitspec.sim.traces.trace import RunResult, Trace

RUNTIME = Path(__file__).resolve().parents[2] / "hw_runtime"
FIRMWARE_SRC = RUNTIME / "cortex_m4f"
RUNNER_SOURCES = ("startup.c", "semihosting.c", "main.c", "null_step.c")
INSTRUCTIONS_PER_SYSTICK = 40  # -icount shift=0: 1 ns an instruction; SysTick at 25 MHz
_FNV_OFFSET, _FNV_PRIME = 2166136261, 16777619


def _run(cmd: Sequence[str], what: str) -> str:
    res = subprocess.run(list(cmd), capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{what} failed: {' '.join(cmd)}\n{res.stdout}{res.stderr}")
    return res.stdout


# ---------------------------------------------------------------- building


def step_object(spec: ir.Spec, out_dir: str | Path) -> Path:
    """The object file of the spec's C that build_firmware leaves in out_dir."""
    return Path(out_dir) / f"{spec.name}.o"


def build_firmware(spec: ir.Spec, trace: Trace, params: dict[str, Any] | None, out_dir: str | Path, *,
                   opt: str = "-O2", dump: bool = True, monitor: bool = True, run_ticks: int | None = None,
                   null_step: bool = False) -> Path:
    """Compile the spec's C and the runner over `trace` into `out_dir`/<name>.elf; returns its path.

    `dump` prints every tick (else only the checksum line); `monitor` builds the step with the
    invariant monitor, as run_c does; `run_ticks` runs only the first ticks; `null_step` calls
    an empty function instead of the step (see null_step.c).
    """
    require("arm-none-eabi-gcc")
    if not FIRMWARE_SRC.is_dir():
        raise FileNotFoundError(f"{FIRMWARE_SRC.relative_to(RUNTIME.parent)} is missing: the M4F runner is built from "
                                "a source checkout (pip install -e .)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_c(spec, out)
    (out / "fw_trace.h").write_text(trace_header(spec, trace, params), encoding="utf-8")
    defines = [f"-DFW_DUMP={int(dump)}"]
    if monitor:
        defines.append(f"-D{spec.name.upper()}_CHECK_INVARIANTS=1")
    if run_ticks is not None:
        if not 0 <= run_ticks <= trace.ticks:
            raise ValueError(f"run_ticks must be within [0, {trace.ticks}]")
        defines.append(f"-DFW_RUN_TICKS={run_ticks}u")
    if null_step:
        defines.append("-DFW_NULL_STEP")
    cc = ["arm-none-eabi-gcc", *C_FLAGS, opt, *defines, "-I", str(out), "-I", str(RUNTIME), "-I", str(FIRMWARE_SRC)]
    objects = [step_object(spec, out)]
    _run([*cc, "-c", str(out / f"{spec.name}.c"), "-o", str(objects[0])], "compiling the step")
    for src in RUNNER_SOURCES:
        obj = out / src.replace(".c", ".o")
        _run([*cc, "-c", str(FIRMWARE_SRC / src), "-o", str(obj)], f"compiling {src}")
        objects.append(obj)
    elf = out / f"{spec.name}.elf"
    # libgcc only: the parameter setter's double arithmetic is soft-float on a single-precision
    # FPU. No libc and no libm, so a step that needed either would not link.
    _run([*cc, "-nostartfiles", "-nostdlib", "-T", str(FIRMWARE_SRC / "mps2_an386.ld"), *map(str, objects),
          "-lgcc", "-o", str(elf)], "linking the firmware")
    return elf


def run_qemu(elf: str | Path, icount: bool = False, timeout: float = 60.0) -> tuple[str, int]:
    """Run the firmware under QEMU; returns (its semihosting output, its exit status)."""
    require("qemu-system-arm")
    # Semihosting writes to stderr unless given a chardev: route it to stdout (the serial port and
    # the monitor, which -nographic would put there, are off), leaving stderr to QEMU itself.
    cmd = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
           "-chardev", "stdio,id=semihosting", "-semihosting-config", "enable=on,target=native,chardev=semihosting",
           "-kernel", str(elf)]
    if icount:
        cmd[1:1] = ["-icount", "shift=0"]
    try:
        res = subprocess.run(cmd, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        raise RuntimeError(f"QEMU did not finish within {timeout} s: {' '.join(cmd)}") from e
    if not res.stdout and res.stderr.strip():  # QEMU itself failed (no such file, bad ELF, ...)
        raise RuntimeError(f"QEMU failed with exit status {res.returncode}: {res.stderr.strip()}")
    return res.stdout, res.returncode


# ---------------------------------------------------------------- reading a run


@dataclass(frozen=True)
class M4fRun:
    """What the firmware reported: the per-tick result (dump builds), checksum and SysTick counts."""

    ticks: int
    result: RunResult | None  # None for a build without the dump
    checksum: int
    systick: int | None  # counts since main started; None when the counter wrapped

    def instructions(self) -> int:
        """Instructions since main started, for a run under `-icount shift=0` (to 40)."""
        if self.systick is None:
            raise ValueError("the SysTick counter wrapped: the run is too long to measure")
        return self.systick * INSTRUCTIONS_PER_SYSTICK


def _tick_words(line: str, count: int) -> list[int]:
    parts = line.split()
    if len(parts) != count + 1 or parts[0] != "T":
        raise ValueError(f"malformed firmware line: {line!r}")
    return [int(x, 16) for x in parts[1:]]


def parse_dump(spec: ir.Spec, stdout: str) -> M4fRun:
    """Parse the runner's output (see main.c) into per-tick states, outputs and violations."""
    lines = stdout.splitlines()
    if not lines or not lines[0].startswith(f"gaitspec-m4f {spec.name} ticks "):
        raise ValueError(f"not a {spec.name} firmware run: {stdout[:200]!r}")
    ticks = int(lines[0].split()[-1], 16)
    end = lines[-1].split()
    if len(end) != 6 or end[0] != "end" or int(end[1], 16) != ticks:
        raise ValueError(f"the run did not finish: last line {lines[-1]!r}")
    checksum, systick = int(end[3], 16), int(end[5], 16)
    body = lines[1:-1]
    result = None
    if body:
        if len(body) != ticks:
            raise ValueError(f"{len(body)} tick lines for {ticks} ticks")
        nm, no = len(spec.machines), len(spec.outputs)
        nw = max(1, (len(spec.invariants) + 31) // 32)
        rows = np.array([_tick_words(line, 1 + nm + no + nw) for line in body], dtype=np.uint64)
        if not np.array_equal(rows[:, 0], np.arange(ticks)):
            raise ValueError("tick lines out of order")
        real, np_bits = (np.float32, np.uint32) if spec.real == "float32" else (np.float64, np.uint64)
        outs = rows[:, 1 + nm:1 + nm + no].astype(np_bits).view(real).astype(np.float64)
        words = rows[:, 1 + nm + no:]
        violated = [(int(k), inv.name) for k in range(ticks) for j, inv in enumerate(spec.invariants)
                    if (int(words[k, j // 32]) >> (j % 32)) & 1]
        result = RunResult(
            {o.name: outs[:, j] for j, o in enumerate(spec.outputs)},
            {m.name: rows[:, 1 + j].astype(np.int32) for j, m in enumerate(spec.machines)},
            {m.name: tuple(st.name for st in m.states) for m in spec.machines},
            violated,
        )
    return M4fRun(ticks, result, checksum, None if systick == 0xFFFFFFFF else systick)


def checksum(spec: ir.Spec, result: RunResult, ticks: int | None = None) -> int:
    """The runner's FNV-1a checksum of a result (its first `ticks` ticks), computed on the host."""
    n = len(result.outputs[spec.outputs[0].name]) if ticks is None else ticks
    real, np_bits = (np.float32, np.uint32) if spec.real == "float32" else (np.float64, np.uint64)
    outs = np.stack([result.outputs[o.name][:n] for o in spec.outputs], axis=1).astype(real)
    bits = np.where(np.isnan(outs), real(np.nan), outs).view(np_bits)
    states = np.stack([result.states[m.name][:n] for m in spec.machines], axis=1)
    words = np.zeros((n, max(1, (len(spec.invariants) + 31) // 32)), np.uint32)
    index = {inv.name: inv_k for inv_k, inv in enumerate(spec.invariants)}
    for k, name in result.violated:
        if k < n:
            words[k, index[name] // 32] |= np.uint32(1 << (index[name] % 32))
    h = _FNV_OFFSET
    for k in range(n):
        tick = [int(x) for x in states[k]]
        for b in bits[k]:
            tick += [int(b) & 0xFFFFFFFF] + ([int(b) >> 32] if np_bits is np.uint64 else [])
        tick += [int(w) for w in words[k]]
        for w in tick:
            h = ((h ^ w) * _FNV_PRIME) & 0xFFFFFFFF
    return h


def compare_with_x86(spec: ir.Spec, trace: Trace, params: dict[str, Any] | None, run: M4fRun,
                     x86: RunResult | None = None) -> tuple[int, str] | None:
    """First (tick, what) at which the M4F run differs from the x86 C (cbridge.run_c), or None.

    States, output bit patterns (NaN canonicalised), violated invariants and the checksum count.
    """
    if run.result is None:
        raise ValueError("the firmware was built without the dump")
    with np.errstate(all="ignore"):
        ref = x86 if x86 is not None else run_c(spec, trace, params)
    if run.ticks != trace.ticks:
        return (min(run.ticks, trace.ticks), "number of ticks")
    bad = first_difference(spec, ref, run.result)
    if bad is None and checksum(spec, ref) != run.checksum:
        return (trace.ticks, "checksum")
    return bad


# ---------------------------------------------------------------- the object file


def undefined_symbols(obj: str | Path) -> set[str]:
    """Symbols the object needs from elsewhere (arm-none-eabi-nm --undefined-only)."""
    require("arm-none-eabi-nm")
    return {line.split()[-1] for line in _run(["arm-none-eabi-nm", "--undefined-only", str(obj)], "nm").splitlines()
            if line.strip()}


def libm_symbols() -> set[str]:
    """Every symbol newlib's libm defines for this target's multilib."""
    require("arm-none-eabi-gcc", "arm-none-eabi-nm")
    lib = _run(["arm-none-eabi-gcc", *TARGET_FLAGS, "-print-file-name=libm.a"], "locating libm").strip()
    if not Path(lib).is_file():
        raise ToolMissing(f"newlib's libm.a is not installed ({lib}): apt-get install libnewlib-arm-none-eabi")
    out = _run(["arm-none-eabi-nm", "--defined-only", "--extern-only", lib], "nm libm")
    return {parts[-1] for parts in (line.split() for line in out.splitlines()) if len(parts) == 3}


def text_size(obj: str | Path) -> int:
    """Code and read-only data bytes of an object (the `text` column of arm-none-eabi-size)."""
    return size_of(Path(obj)).text


def symbol_size(obj: str | Path, name: str) -> int:
    """Size in bytes of one symbol of an object (arm-none-eabi-nm -S)."""
    sizes = symbol_sizes(Path(obj))
    if name not in sizes:
        raise ValueError(f"{name} is not defined in {obj}")
    return sizes[name]
