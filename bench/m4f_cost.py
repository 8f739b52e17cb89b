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

    python bench/m4f_cost.py [--ticks N]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gaitspec import ir
from gaitspec.frontend import load_spec
from gaitspec.sim.native import m4f
from gaitspec.sim.native.cbridge import run_c
from gaitspec.sim.traces.trace import Trace
from gaitspec.sim.traces.tracefile import load_trace

ROOT = Path(__file__).resolve().parent.parent
EMPTY_FUNCTION_BYTES = 2  # one 16-bit Thumb instruction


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
