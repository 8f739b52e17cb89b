"""Every benchmark in one run: `gaitspec bench [--json] [--quick]` (and `python -m bench`).

Each module's `figures(quick)` is measured in this process. The modules that count instructions
(callgrind, QEMU icount) do not depend on the machine's load, so they run side by side first; the
timed ones run after them, one at a time, on an otherwise idle process. The figures are printed as one table, or as JSON keyed by each figure's stable key
(docs/benchmarks.md). A module that fails gives one figure `<module>.error` with the reason,
and the command exits with status 1; a target not met is a figure, not a failure.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

from .figures import Figure, dumps, format_table

# Module, and what it measures (the table's section titles). The cheap ones first.
MODULES = (
    ("timings", "generate + compile, hypothesis differential examples, verify"),
    ("throughput", "ticks per second: C batch, Python model, Python state-machine libraries"),
    ("step_cost", "x86 instructions per tick of the step (callgrind)"),
    ("m4f_cost", "Cortex-M4F: instructions per tick (QEMU icount), sizes, stack"),
    ("accuracy", "gait-event detection on the bundled recordings"),
    ("runtime_latency", "the C runtime over socketcand on loopback, beside a python-can echo floor"),
)

# Instruction counts: the same on a loaded machine, so these run side by side (each mostly waits on
# compilers, valgrind and QEMU in subprocesses).
COUNTED = frozenset({"step_cost", "m4f_cost"})

FigureSource = Callable[[bool], list[Figure]]


def _source(module: str) -> FigureSource:
    mod = importlib.import_module(f".{module}", __package__)
    fn: FigureSource = mod.figures
    return fn


def _measure(module: str, what: str, quick: bool, progress: Callable[[str], None] | None) -> list[Figure]:
    if progress:
        progress(f"bench: {module}: {what} ...")
    t0 = time.perf_counter()
    try:
        got = _source(module)(quick)
    except Exception as exc:  # one broken benchmark must not hide the others' figures
        got = [Figure(f"{module}.error", f"{module}: failed", None, "", note=f"{type(exc).__name__}: {exc}")]
        if progress:
            progress(f"bench: {module}: failed: {type(exc).__name__}: {exc}")
    if progress:
        progress(f"bench: {module}: {len(got)} figures in {time.perf_counter() - t0:.1f} s")
    return got


def collect(quick: bool, only: Sequence[str] = (), progress: Callable[[str], None] | None = None) -> list[Figure]:
    """The figures of every module (or of those named in `only`), in MODULES order: the counted
    modules side by side, then the timed ones one at a time."""
    chosen = [(m, what) for m, what in MODULES if not only or m in only]
    counted = [(m, what) for m, what in chosen if m in COUNTED]
    results: dict[str, list[Figure]] = {}
    if counted:
        with ThreadPoolExecutor(max_workers=len(counted)) as pool:
            futures = {m: pool.submit(_measure, m, what, quick, progress) for m, what in counted}
            results.update({m: f.result() for m, f in futures.items()})
    for m, what in chosen:
        if m not in COUNTED:
            results[m] = _measure(m, what, quick, progress)
    return [fig for m, _ in chosen for fig in results[m]]


def render(figures: Sequence[Figure], as_json: bool, quick: bool, seconds: float) -> str:
    if as_json:
        return dumps(figures)
    mode = "quick run (shorter traces, fewer repetitions; see the notes)" if quick else "full run"
    return "\n".join([
        format_table(figures),
        "",
        f"{mode}, {seconds:.1f} s. Instruction counts and ratios measured in the same run are the",
        "figures to quote; absolute times on a shared machine vary from run to run.",
    ])


def run(as_json: bool, quick: bool, only: Sequence[str] = ()) -> int:
    t0 = time.perf_counter()
    figures = collect(quick, only, progress=lambda line: print(line, file=sys.stderr, flush=True))
    print(render(figures, as_json, quick, time.perf_counter() - t0))
    return 1 if any(f.key.endswith(".error") for f in figures) else 0


def add_options(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--json", action="store_true", help="print {key: {value, unit, target, met, note}} (docs/benchmarks.md)")
    ap.add_argument("--quick", action="store_true",
                    help="under 20 s: short traces, few repetitions, the verifier and the runtime shortened or skipped")
    ap.add_argument("--only", action="append", choices=[m for m, _ in MODULES], default=[], metavar="MODULE",
                    help=f"run only this benchmark (repeatable): {', '.join(m for m, _ in MODULES)}")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench", description=__doc__.split("\n\n")[0])
    add_options(ap)
    args = ap.parse_args(argv)
    return run(args.json, args.quick, args.only)
