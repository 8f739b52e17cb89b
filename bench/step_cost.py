"""Step-cost benchmark: callgrind instructions per tick of the generated carry_assist step
against a hand-written C step of the same controller (bench/handwritten_carry_assist.c).

Every combination is measured: framework (foot sensors, foot sensors 2, actuators velocity,
auto) x compiler (gcc, clang) x optimisation (-O2, -Os) x {instant switch, minjerk ramps 150/80
ms, fault path}, and auto with the left insole failing (NaN from the middle of the recording on:
the left leg continues on the hips). Both steps are built with `-std=c99 -ffp-contract=off` and
run over the bundled recordings (the gaitpdb insoles for the foot-sensor frameworks, the
GaitPrint hips for the actuators-velocity one, for auto the composite of both: gaitpdb GaCo01's
insoles with GaitPrint hips on the same strides, gaitspec.sim.traces.composite); callgrind counts only the instructions inside the step function
(`--toggle-collect`), which are identical from run to run. The fault path is the same recording
with the EMG stale in its first tick: the gait machine faults there and, the operator's enable
being held, stays in fault for the rest of the run, so every later tick is a faulted step. The
two steps must produce identical outputs and machine states, or the comparison means nothing.

Targets: generated <= 1.00 x hand-written in every combination; at most 250 instructions per
tick for the foot-sensors framework (instant switch, normal path).

    python -m bench.step_cost [--ticks N] [--quick]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaitspec import ir
from gaitspec.backends.c_model import write_c
from gaitspec.frontend import load_spec
from gaitspec.sim.native.cbridge import trace_arrays
from gaitspec.sim.traces.composite import composite_trace
from gaitspec.sim.traces.tracefile import load_trace

from .figures import Figure, at_most, not_measured

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
BASE_FLAGS = ["-std=c99", "-ffp-contract=off"]
COMPILERS = ("gcc", "clang")
OPTS = ("-O2", "-Os")
TARGET = 1.0  # generated / hand-written instructions per tick
FOOT_TARGET = 250.0  # instructions per tick, foot sensors, instant switch, normal path
QUICK_TICKS = 1500
FAULT_TICKS = 1  # leading ticks with a stale EMG on the fault path
OUT_ROW = 32  # bytes per tick in bench_main.c's output: 6 floats, 5 states, padding
GAIT_STATE = 28  # byte of the gait machine's state in a row
FSR_L = slice(0, 8)  # columns of the left insole among the values bench_main.c reads
EMG_AGE = 4  # index of the EMG among the ages bench_main.c reads


@dataclass(frozen=True)
class Framework:
    name: str
    index: int  # member of the spec's `framework` enum
    recording: str  # a bundled recording, or COMPOSITE


COMPOSITE = "composite"  # gaitpdb GaCo01's insoles with GaitPrint hips on the same strides

FRAMEWORKS = (
    Framework("foot_sensors", 0, "gaitpdb_GaCo01_01.csv"),
    Framework("foot_sensors_2", 1, "gaitpdb_GaCo01_01.csv"),
    Framework("actuators_velocity", 2, "gaitprint_healthy_young.csv"),
    Framework("auto", 3, COMPOSITE),
)


@dataclass(frozen=True)
class Case:
    framework: Framework
    ramps: bool = False  # minjerk, 150 ms on, 80 ms off
    fault: bool = False
    insole_fails: bool = False  # the left insole NaN from the middle of the recording on

    @property
    def label(self) -> str:
        return (self.framework.name + (", ramps" if self.ramps else "") + (", fault path" if self.fault else "")
                + (", left insole fails" if self.insole_fails else ""))

    @property
    def key(self) -> str:
        return (self.framework.name + (".ramps" if self.ramps else "") + (".fault" if self.fault else "")
                + (".insole_fails" if self.insole_fails else ""))

    def args(self) -> list[str]:
        ramp, on, off = (3, 150.0, 80.0) if self.ramps else (0, 100.0, 100.0)  # instant: the spec's default durations
        return [str(self.framework.index), str(ramp), repr(on), repr(off)]


@dataclass(frozen=True)
class Row:
    compiler: str
    opt: str
    case: Case
    ticks: int
    generated: float  # instructions per tick
    handwritten: float
    same: bool  # identical outputs and machine states
    faulted: int  # ticks that ended in the gait machine's fault state
    on_hips: int  # ticks that ended with the left leg on the hip encoders

    @property
    def ratio(self) -> float:
        return self.generated / self.handwritten


def all_cases() -> list[Case]:
    """Each framework: instant switch, ramps, fault path (a faulted step holds its ramps settled at 0,
    so ramps change nothing there); auto also with the left insole failing mid-recording."""
    cases = [Case(fw, ramps, fault) for fw in FRAMEWORKS for ramps, fault in ((False, False), (True, False), (False, True))]
    return [*cases, Case(FRAMEWORKS[3], insole_fails=True)]


def _build(work: Path, spec: ir.Spec, compiler: str, opt: str) -> tuple[Path, Path]:
    gen_dir = work / "generated"
    if not (gen_dir / "carry_assist.c").exists():
        write_c(spec, gen_dir, "spec/carry_assist.yaml")
    tag = f"{compiler}{opt}"
    gen, hand = work / f"generated{tag}", work / f"handwritten{tag}"
    flags = [*BASE_FLAGS, opt]
    subprocess.run([compiler, *flags, "-I", str(gen_dir), str(HERE / "bench_main.c"), str(gen_dir / "carry_assist.c"),
                    "-o", str(gen)], check=True)
    subprocess.run([compiler, *flags, "-DHANDWRITTEN", "-I", str(HERE), str(HERE / "bench_main.c"),
                    str(HERE / "handwritten_carry_assist.c"), "-o", str(hand)], check=True)
    return gen, hand


def _trace_file(spec: ir.Spec, case: Case, path: Path, ticks: int | None) -> int:
    if case.framework.recording == COMPOSITE:
        trace = composite_trace(spec)
    else:
        trace = load_trace(spec, ROOT / "python_sim" / "data" / case.framework.recording)
    if ticks is not None:
        trace = trace.slice(0, ticks)
    values, ages = trace_arrays(spec, trace)
    values = np.array(values, np.float32)
    ages = np.array(ages, np.uint32)
    if case.insole_fails:
        values[trace.ticks // 2:, FSR_L] = np.nan
    if case.fault:
        ages[:FAULT_TICKS, EMG_AGE] = np.iinfo(np.uint32).max
    with path.open("wb") as f:
        f.write(np.uint32(trace.ticks).tobytes())
        f.write(np.ascontiguousarray(values, np.float32).tobytes())
        f.write(np.ascontiguousarray(ages, np.uint32).tobytes())
    return trace.ticks


def _instructions(exe: Path, fn: str, args: list[str], out: Path) -> int:
    """Instructions inside `fn` over the whole run; the run also writes the outputs to `out`."""
    prof = out.with_suffix(".callgrind")
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={prof}", f"--toggle-collect={fn}",
                    str(exe), *args, str(out)], check=True, capture_output=True)
    for line in prof.read_text().splitlines():
        if line.startswith(("summary:", "totals:")):
            return int(line.split()[1])
    raise RuntimeError(f"no totals in {prof}")


def _faulted(out: bytes) -> int:
    rows = np.frombuffer(out, np.uint8).reshape(-1, OUT_ROW)
    return int(np.count_nonzero(rows[:, GAIT_STATE] == 4))  # the gait machine's fault state


def _on_hips(out: bytes) -> int:
    rows = np.frombuffer(out, np.uint8).reshape(-1, OUT_ROW)
    return int(np.count_nonzero(rows[:, GAIT_STATE - 4] == 1))  # src_l's hips state


def compilers() -> list[str]:
    return [cc for cc in COMPILERS if shutil.which(cc) is not None]


def run(ticks: int | None = None, cases: Sequence[Case] | None = None, builds: Sequence[tuple[str, str]] | None = None,
        jobs: int = 2) -> list[Row]:
    """One row per (compiler, optimisation, case): every case under every build by default."""
    if shutil.which("valgrind") is None:
        raise RuntimeError("valgrind is not installed")
    spec = load_spec(ROOT / "spec" / "carry_assist.yaml")
    cases = list(cases) if cases is not None else all_cases()
    builds = list(builds) if builds is not None else [(cc, opt) for cc in compilers() for opt in OPTS]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        traces = []
        for n, case in enumerate(cases):
            path = work / f"trace{n}.bin"
            traces.append((path, _trace_file(spec, case, path, ticks)))
        exes = {build: _build(work, spec, *build) for build in builds}

        def measure(job: tuple[tuple[str, str], int]) -> Row:
            (cc, opt), n = job
            gen, hand = exes[(cc, opt)]
            case, (trace, count) = cases[n], traces[n]
            args = [str(trace), *case.args()]
            g_out, h_out = work / f"g.{cc}{opt}.{n}.bin", work / f"h.{cc}{opt}.{n}.bin"
            g = _instructions(gen, "carry_assist_step", args, g_out)
            h = _instructions(hand, "hw_step", args, h_out)
            g_bytes, h_bytes = g_out.read_bytes(), h_out.read_bytes()
            return Row(cc, opt, case, count, g / count, h / count, g_bytes == h_bytes, _faulted(g_bytes),
                       _on_hips(g_bytes))

        with ThreadPoolExecutor(max_workers=jobs) as pool:
            return list(pool.map(measure, [(b, n) for b in builds for n in range(len(cases))]))


# Why a target is missed, as measured per source line (callgrind, gcc -O2, the whole recordings)
# when these were written.
FOOT_WHY = ("of 515 a tick (gcc -O2), about 131 run the stuck detector (6 prev() slots and 8 held() counters, "
            "which the semantics advance every tick whatever the framework), 63 advance the 6 low-pass filters and "
            "4 hip prev() slots, 20 test them and the outputs for finiteness, 90 check the 20 inputs' freshness and "
            "range, 86 ramp and clamp the 6 outputs, 47 step the legs, 37 the gait and source machines, 25 sum the "
            "clusters: 250 would need the stuck detector and more dropped")
_GCC_O2 = ("over only under gcc -O2 (gcc -Os and clang are at or below 1.00x); per source line, the generated step "
           "counts the gait machine's ticks in every state (about 7 a tick; the hand-written step counts only in "
           "fault, the one state whose time a transition reads), computes each hip input's validity as a value of "
           "its own (about 10 against 4), and steps each leg by testing the foot guard and then the hip guard "
           "where the hand-written step picks one rule by the leg's source")
RATIO_WHY = {
    "foot_sensors": _GCC_O2 + "; its 8 held() counters take about 131 against 124; it wins back about 12 on the "
    "filters and outputs and 5 on the cluster sums: 515 against 506",
    "actuators_velocity": _GCC_O2 + " (about 44 against 36); its stuck detector, run on the idle insoles, takes "
    "about 111 against 94 and its input checks 53 against 41; it wins back about 8 on the filters and outputs and "
    "5 on the cluster sums: 451 against 420",
}
RATIO_WHY["foot_sensors_2"] = RATIO_WHY["foot_sensors"].replace("515 against 506", "510 against 500")
RATIO_WHY["auto"] = RATIO_WHY["foot_sensors"].replace("515 against 506", "540 against 532 (534 against 518 with "
                                                      "the left insole failing)")


def _foot_target(row: Row) -> bool:
    return row.case.framework.name == "foot_sensors" and not row.case.ramps and not row.case.fault


def figures(quick: bool) -> list[Figure]:
    """Per combination: the generated step's instructions per tick and its ratio to the
    hand-written one. --quick: gcc -O2, the first 1500 ticks, no ramps."""
    prefix = "step.x86"
    if shutil.which("valgrind") is None:
        return [not_measured(f"{prefix}.ratio", "x86 step cost", "x", "valgrind is not installed", "<= 1.00x")]
    if quick:
        cases = [c for c in all_cases() if not c.ramps]
        rows = run(QUICK_TICKS, cases, [("gcc", "-O2")])
    else:
        rows = run()
    out: list[Figure] = []
    for r in rows:
        key = f"{prefix}.{r.compiler}.{r.opt.lstrip('-')}.{r.case.key}"
        what = f"{r.case.label}, {r.compiler} {r.opt}"
        fault_note = f"; {r.faulted} of {r.ticks} ticks faulted" if r.case.fault else ""
        if r.case.insole_fails:
            fault_note = f"; left leg on the hips {r.on_hips} of {r.ticks} ticks, {r.faulted} faulted"
        target, met = ("", None)
        if _foot_target(r):
            target, met = f"<= {FOOT_TARGET:g}", at_most(r.generated, FOOT_TARGET)
        why = f"; {FOOT_WHY}" if met is False else ""
        out.append(Figure(f"{key}.instr_per_tick", f"step instructions/tick, {what}", r.generated, "instr", target, met,
                          f"hand-written {r.handwritten:.1f}, {r.ticks} ticks{fault_note}{why}"))
        same = "same outputs" if r.same else "OUTPUTS DIFFER: the ratio means nothing"
        ok = bool(r.same and r.ratio <= TARGET)
        why = f"; {RATIO_WHY[r.case.framework.name]}" if not ok and r.case.framework.name in RATIO_WHY else ""
        out.append(Figure(f"{key}.ratio", f"generated / hand-written, {what}", r.ratio, "x", f"<= {TARGET:.2f}x",
                          ok, same + why))
    if quick:  # every key of the full run: those not measured say so
        done = {(r.compiler, r.opt, r.case) for r in rows}
        why = "skipped in --quick (gcc -O2 without ramps only)"
        for cc, opt, c in ((cc, opt, c) for cc in COMPILERS for opt in OPTS for c in all_cases()):
            if (cc, opt, c) not in done:
                key, what = f"{prefix}.{cc}.{opt.lstrip('-')}.{c.key}", f"{c.label}, {cc} {opt}"
                out.append(not_measured(f"{key}.instr_per_tick", f"step instructions/tick, {what}", "instr", why))
                out.append(not_measured(f"{key}.ratio", f"generated / hand-written, {what}", "x", why, f"<= {TARGET:.2f}x"))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--ticks", type=int, default=None, help="use only the first N ticks of each recording")
    ap.add_argument("--quick", action="store_true", help="gcc -O2 only, no ramps, the first 1500 ticks")
    args = ap.parse_args(argv)
    if args.quick:
        rows = run(args.ticks or QUICK_TICKS, [c for c in all_cases() if not c.ramps], [("gcc", "-O2")])
    else:
        rows = run(args.ticks)
    print(f"{'build':10s} {'case':40s} {'ticks':>6s} {'generated':>10s} {'hand':>8s} {'ratio':>6s}  same outputs")
    for r in rows:
        print(f"{r.compiler + ' ' + r.opt:10s} {r.case.label:40s} {r.ticks:>6d} {r.generated:>10.1f} "
              f"{r.handwritten:>8.1f} {r.ratio:>6.2f}  {'yes' if r.same else 'NO'}")
    print(f"instructions per tick of the step (callgrind); targets: ratio <= {TARGET:.2f}, "
          f"foot sensors <= {FOOT_TARGET:g} per tick")
    return 0 if all(r.same for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
