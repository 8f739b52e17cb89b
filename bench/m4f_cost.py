"""Step cost on a Cortex-M4F: QEMU `-icount shift=0` instructions per tick of the generated
carry_assist step, beside its code size.

The firmware (hw_runtime/cortex_m4f, built as gaitspec.sim.native.m4f builds it, -O2, no invariant
monitor, no per-tick output) steps a whole bundled recording and reads SysTick, which under
-icount shift=0 counts one per 40 instructions. Each figure is a difference of two runs so that
fixed costs cancel: the loop with N ticks minus the loop with 0 ticks, divided by N, gives the
loop's cost per tick; the same with an empty function in place of the step gives the loop's own
overhead (loading inputs, hashing outputs, the call); the step costs the difference plus the
empty function's one instruction (`bx lr`), which counts what callgrind counts on x86: the
instructions inside the step. Quantisation: 80 instructions a difference, under 0.03 a tick
here; a count of every executed instruction (`-singlestep -d exec,nochain`) agreed to 0.05. The runs must hash to the
x86 result, or the numbers mean nothing. Instructions, not cycles: QEMU does not model the M4's
pipeline, flash wait states or FPU latencies, so no ratio to the x86 callgrind count is printed.
`text` is the whole generated object (parameter setter included), `step` the step function.

Besides the instruction counts, `figures()` gives the sizes issue budgets bound: the step's
linked code and constants at -O2 and -Os (an image whose main calls only init, the defaults and
the step, minus the same image without the step call), the state and parameter structs, the
worst-case stack of the step and of one firmware tick (gcc's call graph, backends.stack_usage),
and what a parameter setter call adds to the image, in double and in single precision.

    python -m bench.m4f_cost [--ticks N]
"""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gaitspec import ir
from gaitspec.backends import firmware_build as fw
from gaitspec.backends.c import generate_c
from gaitspec.backends.stack_usage import StackError, worst_stack
from gaitspec.can.binding import load_can_binding
from gaitspec.frontend import load_spec
from gaitspec.sim.native import m4f
from gaitspec.sim.native.cbridge import run_c
from gaitspec.sim.traces.trace import Trace
from gaitspec.sim.traces.tracefile import load_trace

from .figures import Figure, at_most, not_measured

ROOT = Path(__file__).resolve().parent.parent
EMPTY_FUNCTION_BYTES = 2  # one 16-bit Thumb instruction
STEP_OS_TARGET = 2048  # issue budgets: step code at -Os, state RAM, worst-case tick stack
STATE_TARGET = 128
TICK_STACK_TARGET = 512


@dataclass(frozen=True)
class Case:
    label: str
    recording: str
    params: dict[str, Any] | None = None


CASES = (
    Case("foot_sensors", "gaitpdb_GaCo01_01.csv"),
    Case("actuators_velocity", "gaitprint_healthy_young.csv", {"framework": "actuators_velocity"}),
)


def _instructions(spec: ir.Spec, trace: Trace, case: Case, work: Path, ticks: int, null_step: bool) -> tuple[int, int]:
    """(instructions since main started, checksum) of one quiet run of the first `ticks` ticks."""
    out = work / f"{'null' if null_step else 'step'}{ticks}"
    elf = m4f.build_firmware(spec, trace, case.params, out, dump=False, monitor=False, run_ticks=ticks,
                             null_step=null_step)
    stdout, status = m4f.run_qemu(elf, icount=True)
    if status != 0:
        raise RuntimeError(f"{case.label}: the firmware exited with {status}:\n{stdout}")
    run = m4f.parse_dump(spec, stdout)
    return run.instructions(), run.checksum


def measure(spec: ir.Spec, case: Case, work: Path, ticks: int | None) -> dict[str, object]:
    trace = load_trace(spec, ROOT / "python_sim" / "data" / case.recording)
    if ticks is not None:
        trace = trace.slice(0, ticks)
    n = trace.ticks
    loop, h = _instructions(spec, trace, case, work, n, False)
    loop0, _ = _instructions(spec, trace, case, work, 0, False)
    empty, _ = _instructions(spec, trace, case, work, n, True)
    empty0, _ = _instructions(spec, trace, case, work, 0, True)
    x86 = dataclasses.replace(run_c(spec, trace, case.params), violated=[])  # the firmware has no monitor
    obj = m4f.step_object(spec, work / f"step{n}")
    if m4f.symbol_size(work / f"null{n}" / "null_step.o", "fw_null_step") != EMPTY_FUNCTION_BYTES:
        raise RuntimeError("the empty step is not a lone `bx lr`: its cost is not one instruction")
    per_loop, per_empty = (loop - loop0) / n, (empty - empty0) / n
    return {"case": case.label, "ticks": n, "loop": per_loop, "empty": per_empty, "step": per_loop - per_empty + 1,
            "text": m4f.text_size(obj), "step_bytes": m4f.symbol_size(obj, f"{spec.name}_step"),
            "same": h == m4f.checksum(spec, x86)}


def run(ticks: int | None = None) -> list[dict[str, object]]:
    spec = load_spec(ROOT / "spec" / "carry_assist.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        return [measure(spec, case, Path(tmp) / f"case{k}", ticks) for k, case in enumerate(CASES)]


# ---------------------------------------------------------------- sizes and stack (figures)

_MAIN = """#include "{n}.h"
int main(void);
volatile double gs_bench_d = 1.0;
volatile float gs_bench_f = 1.0f;
volatile int gs_bench_id = 0;
{n}_params gs_bench_p;
{n}_state gs_bench_s;
{n}_inputs gs_bench_in;
{n}_outputs gs_bench_out;
int main(void)
{{
    int rc = 0;
    {n}_params_init(&gs_bench_p);
    {n}_init(&gs_bench_s);
#if GS_BENCH_SETTER == 1
    rc = {n}_set_param(&gs_bench_p, ({n}_param_id)gs_bench_id, gs_bench_d);
#elif GS_BENCH_SETTER == 2
    rc = {n}_set_param_f(&gs_bench_p, ({n}_param_id)gs_bench_id, gs_bench_f);
#endif
#if GS_BENCH_STEP
    {n}_step(&gs_bench_s, &gs_bench_p, &gs_bench_in, &gs_bench_out);
#endif
    return rc;
}}
"""


def _sh(cmd: list[str]) -> str:
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


def _image_text(spec: ir.Spec, work: Path, opt: str, setter: int, step: bool) -> int:
    """.text of an image (no startup, --gc-sections) whose main calls init, the defaults and
    optionally one setter (1 double, 2 float) and the step."""
    m4f.require("arm-none-eabi-gcc", "arm-none-eabi-size")
    elf = work / f"img{opt}_{setter}{int(step)}.elf"
    _sh(["arm-none-eabi-gcc", *fw.C_FLAGS, opt, "-ffunction-sections", "-fdata-sections",
         f"-DGS_BENCH_SETTER={setter}", f"-DGS_BENCH_STEP={int(step)}", "-I", str(work), "-nostdlib",
         "-nostartfiles", "-Wl,--gc-sections", "-e", "main", str(work / "bench_main.c"),
         str(work / f"{spec.name}.c"), "-lgcc", "-o", str(elf)])
    return int(_sh(["arm-none-eabi-size", str(elf)]).splitlines()[1].split()[0])


def _write(spec: ir.Spec, work: Path) -> None:
    work.mkdir(parents=True, exist_ok=True)
    for name, text in generate_c(spec, "carry_assist.yaml").items():
        (work / name).write_text(text, encoding="utf-8")
    (work / "bench_main.c").write_text(_MAIN.format(n=spec.name), encoding="utf-8")


def _step_object(spec: ir.Spec, work: Path, opt: str) -> Path:
    obj = work / f"step{opt}.o"
    subprocess.run(["arm-none-eabi-gcc", *fw.C_FLAGS, opt, "-ffunction-sections", "-fcallgraph-info=su", "-c",
                    f"{spec.name}.c", "-o", obj.name], check=True, capture_output=True, text=True, cwd=work)
    return obj


def _symbols(elf: Path) -> dict[str, int]:
    rows = [line.split() for line in _sh(["arm-none-eabi-nm", "-S", str(elf)]).splitlines()]
    return {r[3]: int(r[1], 16) for r in rows if len(r) == 4 and r[2] in "tTrR"}


def _largest(with_step: Path, without: Path, count: int = 6) -> str:
    """What calling the step adds to an image, biggest first (nm --size-sort of the difference)."""
    base = _symbols(without)
    added = [(size, name) for name, size in _symbols(with_step).items() if name not in base]
    return ", ".join(f"{name} {size} B" for size, name in sorted(added, reverse=True)[:count])


def _struct_sizes(spec: ir.Spec, work: Path) -> tuple[int, int]:
    """sizeof the state and parameter structs, from the cross compiler."""
    src = work / "sizes.c"
    src.write_text(f'#include "{spec.name}.h"\nunsigned char gs_sizeof_state[sizeof({spec.name}_state)];\n'
                   f"unsigned char gs_sizeof_params[sizeof({spec.name}_params)];\n", encoding="utf-8")
    obj = work / "sizes.o"
    _sh(["arm-none-eabi-gcc", *fw.C_FLAGS, "-c", str(src), "-I", str(work), "-o", str(obj)])
    return m4f.symbol_size(obj, "gs_sizeof_state"), m4f.symbol_size(obj, "gs_sizeof_params")


def size_figures(spec: ir.Spec, work: Path) -> list[Figure]:
    _write(spec, work)
    figs: list[Figure] = []
    base = {opt: _image_text(spec, work, opt, 0, False) for opt in ("-O2", "-Os")}
    for opt in ("-O2", "-Os"):
        code = _image_text(spec, work, opt, 0, True) - base[opt]
        obj = _step_object(spec, work, opt)
        fn = m4f.symbol_size(obj, f"{spec.name}_step")
        key = f"m4f.step.{opt[1:]}.text_bytes"
        label = f"M4F step code {opt} (linked, with its helpers and constants)"
        if opt == "-Os":
            met = at_most(code, STEP_OS_TARGET)
            why = "" if met else f"; what it links: {_largest(work / 'img-Os_01.elf', work / 'img-Os_00.elf')}"
            figs.append(Figure(key, label, code, "B", f"<= {STEP_OS_TARGET} B", met,
                               f"the step function alone {fn} B{why}"))
        else:
            figs.append(Figure(key, label, code, "B", note=f"the step function alone {fn} B"))
        try:
            st = worst_stack([obj.with_suffix(".ci")], f"{spec.name}_step")
            figs.append(Figure(f"m4f.step.{opt[1:]}.stack_bytes", f"M4F worst-case stack of the step {opt}",
                               st.bytes, "B", note="path " + " -> ".join(p.rsplit(":", 1)[-1] for p in st.path)))
        except StackError as e:
            figs.append(not_measured(f"m4f.step.{opt[1:]}.stack_bytes", f"M4F worst-case stack of the step {opt}",
                                     "B", f"no bound: {e}"))
    state, params = _struct_sizes(spec, work)
    figs.append(Figure("m4f.state_bytes", "M4F state struct", state, "B", f"<= {STATE_TARGET} B",
                       at_most(state, STATE_TARGET)))
    figs.append(Figure("m4f.params_bytes", "M4F parameter struct", params, "B"))
    core = base["-O2"]
    step_image = _image_text(spec, work, "-O2", 0, True)
    dbl = _image_text(spec, work, "-O2", 1, True)
    flt = _image_text(spec, work, "-O2", 2, True)
    figs.append(Figure("m4f.image.step_init_defaults.text_bytes", "M4F image: step, init, defaults -O2", step_image,
                       "B", note=f"main and init alone {core} B"))
    figs.append(Figure("m4f.image.setter_double.text_bytes", "M4F image: + one double setter call", dbl, "B",
                       note=f"+{dbl - step_image} B: the setter and libgcc's soft-double helpers"))
    figs.append(Figure("m4f.image.setter_float.text_bytes", "M4F image: + one float setter call", flt, "B",
                       f"< {dbl} B (double setter)", flt < dbl,
                       f"+{flt - step_image} B: the setter and its integer helpers, no soft double"))
    return figs


def tick_figures(spec: ir.Spec, work: Path) -> list[Figure]:
    """The firmware's worst-case tick stack, and what the soft-double helpers still cost in it."""
    key, label = "m4f.firmware.tick_stack_bytes", "M4F firmware worst-case tick stack (gs_core_tick)"
    binding = load_can_binding(spec, ROOT / "spec" / "bindings" / "can_carry_assist.yaml")
    target = fw.TARGETS["mps2-an386"]
    figs: list[Figure] = []
    texts: dict[bool, int] = {}
    helpers: dict[bool, int] = {}
    for floats in (False, True):
        defines = tuple(d for d in target.defines if d != "-DGS_PARAM_FLOAT32")
        fw.TARGETS["mps2-an386"] = dataclasses.replace(target, defines=(*defines, *(("-DGS_PARAM_FLOAT32",) if floats
                                                                                  else ())))
        try:
            built = fw.build_firmware(spec, binding, "carry_assist.yaml", "can_carry_assist.yaml", "mps2-an386",
                                      work / f"fw{int(floats)}")
        finally:
            fw.TARGETS["mps2-an386"] = target
        texts[floats] = built.image.text
        helpers[floats] = _soft_double_bytes(built.elf)
        if floats:
            path = " -> ".join(p.rsplit("/", 1)[-1] for p in built.stack.path)
            figs.append(Figure(key, label, built.stack.bytes, "B", f"<= {TICK_STACK_TARGET} B",
                               at_most(built.stack.bytes, TICK_STACK_TARGET), f"path {path}"))
    figs.append(Figure("m4f.firmware.text_bytes", "M4F firmware image .text, float parameter path", texts[True], "B",
                       note=f"{texts[False]} B with the double setter (-DGS_PARAM_FLOAT32 not given)"))
    figs.append(Figure("m4f.firmware.soft_double_bytes", "M4F firmware: libgcc soft-double code still linked",
                       helpers[True], "B", note=f"{helpers[False]} B with the double setter: cantools' codecs and "
                       "the CAN glue decode and encode in double, so the helpers stay"))
    return figs


def _soft_double_bytes(elf: Path) -> int:
    """Bytes of libgcc's double-precision and 64-bit helpers in an image (aliases counted once)."""
    seen: dict[str, int] = {}
    for line in _sh(["arm-none-eabi-nm", "-S", str(elf)]).splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[3].startswith("__") and (
                parts[3].startswith("__aeabi_d") or (parts[3].startswith("__aeabi_")
                and parts[3][8:] in ("f2d", "i2d", "ui2d", "l2d", "ul2d", "cdcmpeq", "cdcmple", "cdrcmple"))
                or parts[3].endswith("df2") or parts[3].endswith("df3") or parts[3].endswith("dfsi")
                or parts[3].endswith("dfsf2") or parts[3].endswith("sfdf2") or parts[3] == "__cmpdf2"):
            seen[parts[0]] = int(parts[1], 16)
    return sum(seen.values())


def icount_figures(spec: ir.Spec, work: Path, ticks: int | None) -> list[Figure]:
    figs: list[Figure] = []
    # Instruction counts do not depend on load: the cases build and run side by side.
    with ThreadPoolExecutor(max_workers=len(CASES)) as pool:
        runs = list(pool.map(lambda kc: measure(spec, kc[1], work / f"case{kc[0]}", ticks), enumerate(CASES)))
    for case, r in zip(CASES, runs, strict=True):
        note = f"{r['ticks']} ticks; the trace loop {r['loop']:.1f}, an empty step {r['empty']:.1f}"
        if not r["same"]:
            note += "; THE RUN DID NOT HASH TO THE x86 RESULT"
        value = float(r["step"]) if r["same"] else None  # type: ignore[arg-type]
        figs.append(Figure(f"m4f.step.O2.{case.label}.instr_per_tick", f"M4F step instructions per tick, {case.label}",
                           value, "instr", note=note))
    return figs


def figures(quick: bool) -> list[Figure]:
    spec = load_spec(ROOT / "spec" / "carry_assist.yaml")
    try:
        m4f.require("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size", "qemu-system-arm")
    except m4f.ToolMissing as e:
        return [not_measured("m4f.error", "M4F figures", "", str(e))]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        with ThreadPoolExecutor(max_workers=2) as pool:  # subprocess-bound: builds, QEMU runs
            counted = pool.submit(icount_figures, spec, work / "icount", 300 if quick else None)
            sized = pool.submit(size_figures, spec, work / "sizes")
            figs = counted.result() + sized.result()
        if quick:
            figs.append(not_measured("m4f.firmware.tick_stack_bytes", "M4F firmware worst-case tick stack (gs_core_tick)",
                                     "B", "--quick: the firmware is not built", f"<= {TICK_STACK_TARGET} B"))
            figs += [not_measured("m4f.firmware.text_bytes", "M4F firmware image .text, float parameter path", "B",
                                  "--quick: the firmware is not built"),
                     not_measured("m4f.firmware.soft_double_bytes", "M4F firmware: libgcc soft-double code still linked",
                                  "B", "--quick: the firmware is not built")]
        else:
            figs += tick_figures(spec, work / "firmware")
    return figs



def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=None, help="use only the first N ticks of each recording")
    args = ap.parse_args(argv)
    try:
        rows = run(args.ticks)
    except m4f.ToolMissing as e:
        raise SystemExit(str(e)) from e
    print(f"{'framework':20s} {'ticks':>6s} {'loop':>8s} {'empty':>7s} {'step':>7s} {'text B':>7s} {'step B':>7s}"
          "  same as x86")
    for r in rows:
        print(f"{r['case']!s:20s} {r['ticks']!s:>6s} {r['loop']:>8.1f} {r['empty']:>7.1f} {r['step']:>7.1f} "
              f"{r['text']!s:>7s} {r['step_bytes']!s:>7s}  {'yes' if r['same'] else 'NO'}")
    print("instructions per tick on the Cortex-M4F (QEMU -icount shift=0, -O2): the trace loop with the step,")
    print("with an empty function instead, and inside the step; bytes: text of the generated object")
    print("(arm-none-eabi-size) and of the step function")
    return 0 if all(r["same"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
