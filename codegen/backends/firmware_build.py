"""Build the Cortex-M4F firmware of one spec for one board, measure it and enforce its budgets
(what `gaitspec firmware` does; docs/firmware.md).

`build_firmware` writes the spec's runtime-generated files (the step, the CAN glue, the codecs,
the runtime adapter: `runtime_build.runtime_generated`) into DIR/generated/ and the runtime
sources the target needs (hw_runtime/core, cortex_m4f, and cortex_m4f/stm32f405 for the STM32)
into DIR/runtime/, compiles each source with arm-none-eabi-gcc (C99, hard float, warnings as
errors, call graph and stack usage written beside each object), links DIR/<spec>.elf with libgcc
only, and measures it: `.text`, `.data`, `.bss` of the step's object and of the whole image, the
bytes of the state and parameter structs, and the worst-case stack of one tick (the call graph
from gs_core_tick, `stack_usage.worst_stack`). A figure above its budget is a `BudgetExceeded`
(exit status 2 on the command line) naming the figure, its value, the budget and the target.

The tools are Debian packages (setup.sh installs them); a missing one is `ToolMissing`, naming
the package to install.
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from .. import ir
from ..can import CanBinding
from ..errors import UsageError
from ..outfiles import check_output_dir, write_files
from .ccompile import run_compile_jobs
from .runtime_build import RUNTIME_SRC, runtime_generated
from .stack_usage import StackError, StackReport, function_stacks, worst_stack

TARGET_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")
# The bit-exact numerics need -std=c99 -ffp-contract=off (GNU mode fuses into FMA on the M4F
# too); -fno-tree-loop-distribute-patterns stops GCC from turning loops into memcpy/memset calls,
# which a -nostdlib image does not have.
C_FLAGS = (*TARGET_FLAGS, "-std=c99", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror", "-pedantic",
           "-Wconversion", "-Wdouble-promotion", "-Wshadow", "-fno-tree-loop-distribute-patterns")
# One section per function and object, so that the link drops what nothing calls; the call graph
# with each function's frame (.ci) and the per-function stack usage (.su) beside each object.
SECTION_FLAGS = ("-ffunction-sections", "-fdata-sections")
STACK_FLAGS = ("-fcallgraph-info=su", "-fstack-usage")
PACKAGES = {
    "arm-none-eabi-gcc": "gcc-arm-none-eabi libnewlib-arm-none-eabi",
    "arm-none-eabi-nm": "binutils-arm-none-eabi",
    "arm-none-eabi-size": "binutils-arm-none-eabi",
    "qemu-system-arm": "qemu-system-arm",
}
TICK_ROOT = "gs_core_tick"
BUDGET_NAMES = ("flash", "ram", "stack")
_LABELS = {"flash": "flash (image .text + .data)", "ram": "RAM (image .data + .bss)", "stack": "worst-case tick stack"}


class ToolMissing(UsageError, RuntimeError):
    """An Arm tool or the emulator is not installed (the user's machine to fix: exit status 2)."""


class BudgetExceeded(UsageError):
    """A measured figure of the firmware is above its target's budget."""


def require(*tools: str) -> None:
    """Raise ToolMissing naming the Debian package of the first tool not on PATH."""
    for tool in tools:
        if shutil.which(tool) is None:
            raise ToolMissing(f"{tool} is not installed: run ./setup.sh, or apt-get install {PACKAGES.get(tool, tool)}")


@dataclass(frozen=True)
class Target:
    """A board the firmware builds for: the QEMU machine that emulates it, its linker script and
    sources (paths under hw_runtime/), its defines, and its budgets in bytes."""

    name: str
    machine: str
    linker_script: str
    sources: tuple[str, ...]
    include_dirs: tuple[str, ...]
    defines: tuple[str, ...]
    budgets: Mapping[str, int]
    memory: str  # what the part has, for the table
    instructions_per_count: float  # of gs_board_cycles under QEMU -icount shift=0 (its SysTick clock)


# fw_libc.c: the memset/memcpy the core and glue use and the round() of cantools' encoders, which
# a -nostdlib image has nowhere else.
_COMMON = ("core/gs_core.c", "cortex_m4f/startup.c", "cortex_m4f/semihosting.c", "cortex_m4f/fw_libc.c",
           "cortex_m4f/fw_main.c", "cortex_m4f/fw_fault.c", "cortex_m4f/can_semihost.c")
TARGETS: dict[str, Target] = {
    "mps2-an386": Target(
        "mps2-an386", "mps2-an386", "cortex_m4f/mps2_an386.ld", (*_COMMON, "cortex_m4f/board_mps2.c"),
        ("core", "cortex_m4f"), ("-DGS_CAN_SEMIHOST", "-DGS_PARAM_FLOAT32"),
        # The FPGA image has 4 MB for code and 4 MB of RAM; the budgets are the STM32F405's, the
        # controller the firmware is meant for, so that a build that would not fit it fails here too.
        {"flash": 1024 * 1024, "ram": 112 * 1024, "stack": 1024},
        "4 MB code SSRAM, 4 MB RAM", 40.0),
    "netduinoplus2": Target(
        "netduinoplus2", "netduinoplus2", "cortex_m4f/stm32f405/stm32f405.ld",
        (*_COMMON, "cortex_m4f/stm32f405/vectors_stm32f405.c", "cortex_m4f/stm32f405/board_stm32f405.c",
         "cortex_m4f/stm32f405/bxcan.c"),
        ("core", "cortex_m4f", "cortex_m4f/stm32f405"), ("-DGS_CAN_SEMIHOST", "-DGS_PARAM_FLOAT32"),
        # 1 MB of flash; of the 128 kB of SRAM the linker script keeps the top 16 kB for the stack.
        {"flash": 1024 * 1024, "ram": 112 * 1024, "stack": 1024},
        "STM32F405: 1 MB flash, 128 kB SRAM (the 64 kB CCM is not mapped by QEMU, unused)", 1000.0 / 168.0),
}


@dataclass(frozen=True)
class Sizes:
    text: int
    data: int
    bss: int


@dataclass(frozen=True)
class FirmwareBuild:
    target: Target
    out_dir: Path
    elf: Path
    step: Sizes  # the generated step's object (<spec>.c)
    step_linked: int  # bytes of that object's functions and data kept in the image by --gc-sections
    image: Sizes  # the linked ELF
    state_bytes: int
    params_bytes: int
    stack: StackReport
    budgets: Mapping[str, int]
    figures: Mapping[str, int] = field(default_factory=dict)  # flash, ram, stack: what the budgets bound


def _run(cmd: Sequence[str], what: str) -> str:
    res = subprocess.run(list(cmd), capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{what} failed: {' '.join(cmd)}\n{res.stdout}{res.stderr}")
    return res.stdout


def size_of(path: Path) -> Sizes:
    """`.text` (code and read-only data), `.data`, `.bss` of an object or image (arm-none-eabi-size)."""
    require("arm-none-eabi-size")
    text, data, bss = _run(["arm-none-eabi-size", str(path)], "size").splitlines()[1].split()[:3]
    return Sizes(int(text), int(data), int(bss))


def symbol_sizes(obj: Path) -> dict[str, int]:
    """Defined symbol -> size in bytes (arm-none-eabi-nm -S)."""
    require("arm-none-eabi-nm")
    out: dict[str, int] = {}
    for line in _run(["arm-none-eabi-nm", "-S", "--defined-only", str(obj)], "nm").splitlines():
        parts = line.split()
        if len(parts) == 4:
            out[parts[3]] = int(parts[1], 16)
    return out


def parse_budgets(items: Sequence[str]) -> dict[str, int]:
    """`NAME=BYTES` items (NAME one of flash, ram, stack) -> budgets; a bad one is a UsageError."""
    out: dict[str, int] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or name not in BUDGET_NAMES or not value.isdigit():
            raise UsageError(f"--budget {item!r}: expected NAME=BYTES with NAME one of {', '.join(BUDGET_NAMES)}")
        out[name] = int(value)
    return out


def target_sources(target: Target) -> dict[str, str]:
    """The runtime sources the target compiles, and every header beside them, by path under runtime/."""
    files: dict[str, str] = {"gaitspec_runtime.h": (RUNTIME_SRC / "gaitspec_runtime.h").read_text(encoding="utf-8")}
    for d in target.include_dirs:
        for p in sorted((RUNTIME_SRC / d).glob("*.h")):
            files[f"{d}/{p.name}"] = p.read_text(encoding="utf-8")
    for rel in (*target.sources, target.linker_script):
        src = RUNTIME_SRC / rel
        if not src.is_file():
            raise FileNotFoundError(f"hw_runtime/{rel} is missing: the firmware is built from a source checkout")
        files[rel] = src.read_text(encoding="utf-8")
    return files


_SIZES_C = """\
/* Not linked: `arm-none-eabi-nm -S` of its object gives sizeof of the structs. */
#include "gs_spec.h"
unsigned char gs_sizeof_state[sizeof(gs_state)];
unsigned char gs_sizeof_params[sizeof(gs_params)];
"""


def write_firmware(generated: Mapping[str, str], target: Target, out_dir: Path) -> None:
    check_output_dir(out_dir)
    files = {out_dir / "generated" / name: text for name, text in generated.items()}
    files.update({out_dir / "runtime" / rel: text for rel, text in target_sources(target).items()})
    files[out_dir / "obj" / "fw_sizes.c"] = _SIZES_C
    write_files(files)


def compile_firmware(spec_name: str, target: Target, out_dir: Path, opt: str = "-O2") -> tuple[Path, Path, list[Path]]:
    """Compile and link out_dir's sources; returns (ELF, step object, call-graph files). A compiler
    error in these sources is a defect of gaitspec (RuntimeError), not of the user's input."""
    require("arm-none-eabi-gcc")
    rt = out_dir / "runtime"
    inc = [f"-I{out_dir / 'generated'}", f"-I{rt}", *(f"-I{rt / d}" for d in target.include_dirs)]
    cc = ["arm-none-eabi-gcc", *C_FLAGS, opt, *SECTION_FLAGS, *target.defines, *inc]
    obj_dir = out_dir / "obj"
    sources = sorted((out_dir / "generated").glob("*.c")) + [rt / s for s in target.sources]
    jobs: list[list[str]] = []
    objects: list[Path] = []
    for src in sources:
        obj = obj_dir / f"{src.parent.name}__{src.stem}.o"
        jobs.append([*cc, *STACK_FLAGS, "-c", str(src), "-o", str(obj)])
        objects.append(obj)
    jobs.append([*cc, "-c", str(obj_dir / "fw_sizes.c"), "-o", str(obj_dir / "fw_sizes.o")])
    run_compile_jobs(jobs)
    elf = out_dir / f"{spec_name}.elf"
    # libgcc only: no libc, no libm (a step that needed either would not link). The step is
    # wrapped: fw_main.c's __wrap_<spec>_step times it alone for the gs-fw figures.
    _run([*cc, "-nostartfiles", "-nostdlib", "-Wl,--gc-sections", f"-Wl,--wrap={spec_name}_step", f"-Wl,-Map={out_dir / (spec_name + '.map')}",
          "-T", str(rt / target.linker_script), *map(str, objects), "-lgcc", "-o", str(elf)], "linking the firmware")
    step_obj = obj_dir / f"generated__{spec_name}.o"
    return elf, step_obj, [o.with_suffix(".ci") for o in objects]


def measure(spec_name: str, target: Target, out_dir: Path, elf: Path, step_obj: Path, ci_files: Sequence[Path],
            budgets: Mapping[str, int]) -> FirmwareBuild:
    structs = symbol_sizes(out_dir / "obj" / "fw_sizes.o")
    try:
        stack = tick_stack(ci_files, spec_name)
    except StackError as e:  # recursion, an indirect call, a dynamic frame: no bound to give
        raise BudgetExceeded(f"worst-case tick stack of target {target.name}: no bound: {e}") from e
    image = size_of(elf)
    kept = symbol_sizes(elf)
    linked = sum(kept.get(name, 0) for name in symbol_sizes(step_obj))
    return FirmwareBuild(target, out_dir, elf, size_of(step_obj), linked, image, structs["gs_sizeof_state"],
                         structs["gs_sizeof_params"], stack, budgets,
                         {"flash": image.text + image.data, "ram": image.data + image.bss, "stack": stack.bytes})


def tick_stack(ci_files: Sequence[Path], spec_name: str) -> StackReport:
    """The worst-case stack of one tick. gs_core.o's call graph calls <spec>_step, which the link
    redirects to fw_main.c's timing wrapper: the wrapper's own frame and the deepest of its
    other callees (gs_board_cycles) are added on top, an upper bound whichever path is deepest."""
    deepest = worst_stack(ci_files, TICK_ROOT)
    wrapper = f"__wrap_{spec_name}_step"
    own = function_stacks(ci_files).get(wrapper)
    if own is None:
        return deepest
    extra = own + worst_stack(ci_files, "gs_board_cycles").bytes
    return StackReport(deepest.root, deepest.bytes + extra, (*deepest.path, f"+{extra} B: {wrapper}, gs_board_cycles"))


def _stack_path(b: FirmwareBuild) -> str:
    """The deepest call chain, static functions named by their file in the build folder."""
    prefix = f"{b.out_dir}/"
    names = [p.replace(prefix, "") for p in b.stack.path]
    chain = " -> ".join(n for n in names if not n.startswith("+"))
    extra = [n[1:] for n in names if n.startswith("+")]
    return chain + (f" (timing wrapper {extra[0]})" if extra else "")


def check_budgets(build: FirmwareBuild, where: str) -> None:
    """BudgetExceeded for the first figure above its budget (flash, RAM, stack in that order)."""
    for name in BUDGET_NAMES:
        value, limit = build.figures[name], build.budgets[name]
        if value > limit:
            extra = f" (deepest path: {_stack_path(build)})" if name == "stack" else ""
            raise BudgetExceeded(f"{where}: {_LABELS[name]} {value} B exceeds the budget of {limit} B "
                                 f"of target {build.target.name}{extra}")


def build_firmware(spec: ir.Spec, binding: CanBinding, cited_spec: str, cited_binding: str, target: str,
                   out_dir: Path, *, budgets: Mapping[str, int] | None = None, opt: str = "-O2") -> FirmwareBuild:
    """Generate, write, compile, link and measure the firmware; BudgetExceeded when a figure is
    above the target's budget (or the one given in `budgets`, by name)."""
    if target not in TARGETS:
        raise UsageError(f"no target {target!r}: the targets are {', '.join(TARGETS)}")
    tgt = TARGETS[target]
    limits = {**tgt.budgets, **(budgets or {})}
    check_output_dir(out_dir)
    require("arm-none-eabi-gcc", "arm-none-eabi-size", "arm-none-eabi-nm")  # before anything is written
    write_firmware(runtime_generated(spec, binding, cited_spec, cited_binding), tgt, out_dir)
    elf, step_obj, ci = compile_firmware(spec.name, tgt, out_dir, opt)
    built = measure(spec.name, tgt, out_dir, elf, step_obj, ci, limits)
    check_budgets(built, cited_spec)
    return built


def format_build(b: FirmwareBuild, spec_name: str) -> list[str]:
    """The size table and the budgets, as `gaitspec firmware` prints them."""
    lines = [f"firmware {b.elf} for {b.target.name} (QEMU -M {b.target.machine}; {b.target.memory})",
             f"{'':28} {'.text':>8} {'.data':>8} {'.bss':>8}"]
    for label, s in ((f"step ({spec_name}.o)", b.step), ("whole image", b.image)):
        lines.append(f"{label:28} {s.text:>8} {s.data:>8} {s.bss:>8}")
    lines.append(f"step functions and data kept in the image: {b.step_linked} B")
    lines.append(f"state struct {b.state_bytes} B, parameter struct {b.params_bytes} B")
    lines.append(f"worst-case tick stack {b.stack.bytes} B: {_stack_path(b)}")
    lines.append("budgets:")
    for name in BUDGET_NAMES:
        value, limit = b.figures[name], b.budgets[name]
        lines.append(f"  {_LABELS[name]:30} {value:>8} B of {limit:>8} B  {'ok' if value <= limit else 'EXCEEDED'}")
    return lines
