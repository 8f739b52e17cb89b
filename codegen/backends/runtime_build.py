"""Write and compile the C runtime of one spec: `DIR/gaitspec-rt` (what `gaitspec build` does).

`build_runtime` is the whole of it; DIR/generated/ holds the spec's step, its CAN glue and codecs and the runtime adapter (gs_spec.*);
DIR/runtime/ a copy of the runtime sources (hw_runtime/core, hw_runtime/linux); DIR/Makefile
rebuilds the binary with the same flags (set CC to cross-compile for a board). Everything is
compiled as C99 with -ffp-contract=off (the bit-exact numerics) and warnings as errors; only the
Linux port's files get the POSIX feature macros.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from .. import ir
from ..can import CanBinding
from ..errors import UsageError
from ..outfiles import check_output_dir, write_files
from .c_can import generate_can_c
from .c_dbc import generate_dbc_c
from .c_model import generate_c
from .c_runtime import generate_runtime_adapter
from .ccompile import run_compile_jobs

RUNTIME_SRC = Path(__file__).resolve().parents[2] / "hw_runtime"
C_FLAGS = ("-std=c99", "-ffp-contract=off", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Werror")
POSIX_FLAGS = ("-D_DEFAULT_SOURCE", "-D_XOPEN_SOURCE=700")
BINARY = "gaitspec-rt"

_MAKEFILE = """\
# Rebuilds gaitspec-rt from these sources with the flags `gaitspec build` used.
# Cross-compile for a board: make CC=arm-linux-gnueabihf-gcc
CC ?= cc
CFLAGS = {cflags}
POSIX = {posix}
INC = -Igenerated -Iruntime -Iruntime/core -Iruntime/linux
PORTABLE = $(wildcard generated/*.c) $(wildcard runtime/core/*.c)
LINUX = $(wildcard runtime/linux/*.c)

{binary}: $(PORTABLE) $(LINUX)
\t$(CC) $(CFLAGS) $(INC) -c $(PORTABLE)
\t$(CC) $(CFLAGS) $(POSIX) $(INC) -c $(LINUX)
\t$(CC) -o $@ $(notdir $(PORTABLE:.c=.o) $(LINUX:.c=.o)) -lm

clean:
\trm -f *.o {binary}
"""


@dataclass(frozen=True)
class RuntimeBuild:
    out_dir: Path
    binary: Path
    sources: tuple[Path, ...]
    size_bytes: int


def runtime_sources() -> dict[str, str]:
    """The runtime's own sources, by path under DIR/runtime/."""
    files: dict[str, str] = {"gaitspec_runtime.h": (RUNTIME_SRC / "gaitspec_runtime.h").read_text(encoding="utf-8")}
    for part in ("core", "linux"):
        for p in sorted((RUNTIME_SRC / part).iterdir()):
            if p.suffix in (".c", ".h"):
                files[f"{part}/{p.name}"] = p.read_text(encoding="utf-8")
    return files


def _compiler(cc: str | None) -> list[str]:
    cmd = shlex.split(cc or os.environ.get("CC", "cc"))
    if not cmd or shutil.which(cmd[0]) is None:
        raise UsageError(f"no C compiler {cmd[0] if cmd else cc!r} on PATH (install gcc, or set CC)")
    return cmd


def write_runtime(generated: Mapping[str, str], out_dir: Path) -> list[Path]:
    """Write the generated C (file name -> text) and the runtime sources into out_dir."""
    check_output_dir(out_dir)
    files: dict[Path, str] = {out_dir / "generated" / name: text for name, text in generated.items()}
    files.update({out_dir / "runtime" / name: text for name, text in runtime_sources().items()})
    files[out_dir / "Makefile"] = _MAKEFILE.format(cflags=" ".join(C_FLAGS), posix=" ".join(POSIX_FLAGS), binary=BINARY)
    return write_files(files)


def compile_runtime(out_dir: Path, cc: str | None = None) -> RuntimeBuild:
    """Compile out_dir's sources into out_dir/gaitspec-rt. A compiler error in these sources is
    a defect of gaitspec (RuntimeError), not of the user's input."""
    compiler = _compiler(cc)
    inc = [f"-I{out_dir / d}" for d in ("generated", "runtime", "runtime/core", "runtime/linux")]
    obj_dir = out_dir / "obj"
    obj_dir.mkdir(exist_ok=True)
    portable = sorted((out_dir / "generated").glob("*.c")) + sorted((out_dir / "runtime" / "core").glob("*.c"))
    linux = sorted((out_dir / "runtime" / "linux").glob("*.c"))
    jobs: list[list[str]] = []
    objects: list[str] = []
    for src in portable + linux:
        obj = str(obj_dir / f"{src.parent.name}__{src.stem}.o")
        extra = list(POSIX_FLAGS) if src in linux else []
        jobs.append([*compiler, *C_FLAGS, *extra, *inc, "-c", str(src), "-o", obj])
        objects.append(obj)
    run_compile_jobs(jobs)
    binary = out_dir / BINARY
    res = subprocess.run([*compiler, "-o", str(binary), *objects, "-lm"], capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"C link failed:\n{res.stderr}")
    return RuntimeBuild(out_dir, binary, tuple(portable + linux), binary.stat().st_size)


def runtime_generated(spec: ir.Spec, binding: CanBinding, cited_spec: str, cited_binding: str) -> dict[str, str]:
    """Every generated file of the runtime: the step, the CAN glue, the cantools codecs and the
    runtime adapter (file name -> text)."""
    files = dict(generate_c(spec, cited_spec))
    files.update(generate_can_c(binding, cited_spec, cited_binding))
    files.update(generate_dbc_c(binding.db, spec.name, binding.dbc.file))
    files.update(generate_runtime_adapter(spec, binding.status_machine.name))
    return files


def build_runtime(spec: ir.Spec, binding: CanBinding, cited_spec: str, cited_binding: str, out_dir: Path,
                  cc: str | None = None) -> RuntimeBuild:
    """Generate, write and compile the runtime of a spec and binding into out_dir."""
    check_output_dir(out_dir)
    compiler = cc or os.environ.get("CC", "cc")
    _compiler(compiler)  # a missing compiler is the user's to fix, before anything is written
    write_runtime(runtime_generated(spec, binding, cited_spec, cited_binding), out_dir)
    return compile_runtime(out_dir, compiler)
