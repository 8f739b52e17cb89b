"""Step-cost benchmark: callgrind instructions per tick of the generated carry_assist step
against a hand-written C step of the same controller (bench/handwritten_carry_assist.c).

Both are built with `-std=c99 -O2 -ffp-contract=off` and run over the bundled recordings (the
gaitpdb insoles for the foot-sensor framework, the GaitPrint hips for the actuators-velocity
one); callgrind counts only the instructions inside the step function (`--toggle-collect`),
which are identical from run to run. The two steps must also produce identical outputs and
states, or the comparison means nothing. Target: generated <= 1.2 x hand-written.

    python bench/step_cost.py [--ticks N]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaitspec import ir
from gaitspec.backends.c_model import write_c
from gaitspec.frontend import load_spec
from gaitspec.sim.native.cbridge import trace_arrays
from gaitspec.sim.traces.tracefile import load_trace

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
FLAGS = ["-std=c99", "-O2", "-ffp-contract=off"]
TARGET = 1.2


@dataclass(frozen=True)
class Case:
    label: str
    recording: str
    framework: int
    ramp: int = 0
    on_ms: float = 0.0
    off_ms: float = 0.0


CASES = (
    Case("foot_sensors", "gaitpdb_GaCo01_01.csv", 0),
    Case("actuators_velocity", "gaitprint_healthy_young.csv", 2),
    Case("foot_sensors, minjerk ramps 150/80 ms", "gaitpdb_GaCo01_01.csv", 0, 3, 150.0, 80.0),
)


def _build(work: Path, spec: ir.Spec) -> tuple[Path, Path]:
    gen_dir = work / "generated"
    write_c(spec, gen_dir, "spec/carry_assist.yaml")
    gen, hand = work / "bench_generated", work / "bench_handwritten"
    subprocess.run(["gcc", *FLAGS, "-I", str(gen_dir), str(HERE / "bench_main.c"), str(gen_dir / "carry_assist.c"),
                    "-o", str(gen)], check=True)
    subprocess.run(["gcc", *FLAGS, "-DHANDWRITTEN", "-I", str(HERE), str(HERE / "bench_main.c"),
                    str(HERE / "handwritten_carry_assist.c"), "-o", str(hand)], check=True)
    return gen, hand


def _trace_file(spec: ir.Spec, case: Case, path: Path, ticks: int | None) -> int:
    trace = load_trace(spec, ROOT / "python_sim" / "data" / case.recording)
    if ticks is not None:
        trace = trace.slice(0, ticks)
    values, ages = trace_arrays(spec, trace)
    with path.open("wb") as f:
        f.write(np.uint32(trace.ticks).tobytes())
        f.write(np.ascontiguousarray(values, np.float32).tobytes())
        f.write(np.ascontiguousarray(ages, np.uint32).tobytes())
    return trace.ticks


def _args(case: Case, trace: Path, out: Path) -> list[str]:
    return [str(trace), str(case.framework), str(case.ramp), repr(case.on_ms), repr(case.off_ms), str(out)]


def _instructions(exe: Path, fn: str, args: list[str], work: Path) -> int:
    out = work / f"callgrind.{exe.name}.out"
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", f"--toggle-collect={fn}",
                    str(exe), *args], check=True, capture_output=True)
    for line in out.read_text().splitlines():
        if line.startswith(("summary:", "totals:")):
            return int(line.split()[1])
    raise RuntimeError(f"no totals in {out}")


def run(ticks: int | None = None) -> list[dict[str, object]]:
    if shutil.which("valgrind") is None:
        raise SystemExit("valgrind is not installed")
    spec = load_spec(ROOT / "spec" / "carry_assist.yaml")
    rows: list[dict[str, object]] = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        gen, hand = _build(work, spec)
        for n, case in enumerate(CASES):
            trace = work / f"trace{n}.bin"
            count = _trace_file(spec, case, trace, ticks)
            outs = []
            for exe in (gen, hand):
                out = work / f"out.{exe.name}.{n}.bin"
                subprocess.run([str(exe), *_args(case, trace, out)], check=True)
                outs.append(out.read_bytes())
            g = _instructions(gen, "carry_assist_step", _args(case, trace, work / "g.bin"), work)
            h = _instructions(hand, "hw_step", _args(case, trace, work / "h.bin"), work)
            rows.append({"case": case.label, "ticks": count, "generated": g / count, "handwritten": h / count,
                         "ratio": g / h, "same": outs[0] == outs[1]})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=None, help="use only the first N ticks of each recording")
    args = ap.parse_args(argv)
    rows = run(args.ticks)
    print(f"{'case':40s} {'ticks':>6s} {'generated':>10s} {'hand':>8s} {'ratio':>6s}  same outputs")
    for r in rows:
        print(f"{r['case']!s:40s} {r['ticks']!s:>6s} {r['generated']:>10.1f} {r['handwritten']:>8.1f} "
              f"{r['ratio']:>6.2f}  {'yes' if r['same'] else 'NO'}")
    print(f"instructions per tick of the step (callgrind); target ratio <= {TARGET}")
    ok = all(r["same"] for r in rows) and all(float(str(r["ratio"])) <= TARGET for r in rows)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
