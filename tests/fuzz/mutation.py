"""The mutation check of the step target: a copy of the generated step with its fault zeroing
removed must be caught by the fuzzer.

The mutation makes the generated step's fault guard on the torque outputs never taken: in the
fault state the torque is then computed as in any other state, `k * tau_exo` with the allocation
factor k ramping down to 0. With ramp `none` k drops to 0 in the tick the fault comes, so the
torque is zero anyway; only a fault during a ramp (a ramp shape, `ramp_off_ms` > 0, a valid EMG)
shows the defect. The step target must find that input, starting from seeds that have ramps
and faults but never both at once.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from .libfuzzer import Finding, Target, Tools, compile_target, run_fuzzer

STEP = "generated/carry_assist.c"
# The torque outputs' fault guard: `if (st__gait == ..._GAIT_FAULT) {` then the zero assignments.
_GUARD = re.compile(r"if \((st__gait == CARRY_ASSIST_GAIT_FAULT)\) \{(\n\s+o__tau_l = 0\.0f;[^\n]*\n\s+o__tau_r = 0\.0f;)")


class MutationError(RuntimeError):
    """The generated step no longer has the code this mutation removes."""


@dataclass(frozen=True)
class MutationResult:
    caught: bool
    seconds: float  # wall time until the fuzzer stopped (at the finding, or the budget)
    execs: int
    finding: Finding | None
    trap_line: int | None  # the target's line that trapped
    passes_unmutated: bool  # the reproducer runs clean on the real step


def mutate_step(text: str) -> str:
    """The step's C with the fault guard of the torque outputs never taken."""
    mutated, n = _GUARD.subn(r"if (0 && (\1)) { /* mutation: fault zeroing removed */\2", text)
    if n != 1:
        raise MutationError(f"{STEP}: expected one fault guard on tau_l/tau_r, found {n}: update tests/fuzz/mutation.py")
    return mutated


def mutated_tree(tree: Path, out: Path) -> Path:
    """A copy of the build folder with the mutated step."""
    if out.exists():
        shutil.rmtree(out)
    shutil.copytree(tree, out, ignore=shutil.ignore_patterns("obj-fuzz", "obj"))
    step = out / STEP
    step.write_text(mutate_step(step.read_text(encoding="utf-8")), encoding="utf-8")
    return out


def check_mutation(tools: Tools, target: Target, tree: Path, work: Path, budget_s: int) -> MutationResult:
    """Fuzz the step target on the mutated step for at most budget_s; the first finding stops it."""
    work.mkdir(parents=True, exist_ok=True)
    mtree = mutated_tree(tree, work / "tree")
    binary = compile_target(tools, target, mtree, work / "step_mutated.fuzz")
    start = time.monotonic()
    run = run_fuzzer(binary, target, target.corpus, work, budget_s)
    seconds = time.monotonic() - start
    finding = run.findings[0] if run.findings else None
    line = None
    clean = False
    if finding is not None:
        frames = re.findall(rf"in (\w+) \S*{re.escape(target.source.name)}:(\d+)", finding.report)
        line = next((int(n) for fn, n in frames if fn != "fuzz_fail"), None)
        if finding.reproducer is not None:
            real = compile_target(tools, target, tree, work / "step_real.fuzz")
            res = subprocess.run([str(real), str(finding.reproducer)], capture_output=True, text=True, timeout=60)
            clean = res.returncode == 0
    return MutationResult(finding is not None and finding.kind == "crash", seconds, run.execs, finding, line, clean)
