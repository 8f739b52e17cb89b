"""How long the tools take on the default spec: generate and compile, the differential check
of the C against the Python model (hypothesis examples per second), and `gaitspec verify`.

- generate + compile: parse and check the spec, generate the C and the Python model, write
  them, and compile the C (`gcc -std=c99 -O2 -ffp-contract=off -c`), in this process (the
  compiler in its own); the best of a few runs. Also the `gaitspec generate` command whole, in a
  fresh interpreter (start-up and imports included).
- differential examples: a fixed number of hypothesis examples of the C-against-model property
  (random parameters within their ranges, random traces with NaN, infinities, out-of-range and
  stale inputs; the C compiled once), run through `run_python` and `run_c`, states and output
  bits compared at every tick; examples per second of the whole property.
- verify: `gaitspec verify` on the default spec in a fresh interpreter, wall time and the
  number of properties proved. Skipped in --quick (it takes tens of seconds).

    python -m bench.timings [--quick]
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from gaitspec import ir
from gaitspec.backends.c import write_c
from gaitspec.backends.python_model import generate_python
from gaitspec.frontend import load_spec
from gaitspec.sim.native.cbridge import build_c, first_difference, run_c
from gaitspec.sim.traces.runner import run_python
from gaitspec.sim.traces.trace import make_trace
from gaitspec.specs import bundled

from .figures import Figure, at_most, not_measured

GENERATE_TARGET_S = 2.0
C_FLAGS = ["-std=c99", "-O2", "-ffp-contract=off"]


def generate_and_compile(work: Path) -> tuple[float, float, float]:
    """(parse + check, generate + write, compile) seconds of one run."""
    t0 = time.perf_counter()
    spec = load_spec(bundled("carry_assist.yaml"))
    t1 = time.perf_counter()
    write_c(spec, work, "carry_assist.yaml")
    (work / "carry_assist.py").write_text(generate_python(spec, "carry_assist.yaml"), encoding="utf-8")
    t2 = time.perf_counter()
    subprocess.run(["gcc", *C_FLAGS, "-c", str(work / "carry_assist.c"), "-o", str(work / "carry_assist.o")],
                   check=True)
    return t1 - t0, t2 - t1, time.perf_counter() - t2


def _cli(args: list[str]) -> tuple[float, subprocess.CompletedProcess[str]]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "gaitspec.cli", *args], capture_output=True, text=True)
    return time.perf_counter() - t0, proc


# ------------------------------------------------------------------ the differential property


def _strategies(spec: ir.Spec) -> Any:
    from hypothesis import strategies as st

    def param(p: ir.Param) -> Any:
        if p.kind is ir.Ty.ENUM:
            return st.sampled_from(p.members)
        if p.kind is ir.Ty.BOOL:
            return st.booleans()
        return st.one_of(st.sampled_from([p.lo, p.hi, p.default]), st.floats(p.lo, p.hi))

    params = st.fixed_dictionaries({p.name: param(p) for p in spec.params})
    special = st.sampled_from([float("nan"), float("inf"), -float("inf"), -1.0, 1e6])

    @st.composite
    def trace(draw: Any) -> Any:
        ticks = draw(st.integers(20, 300))
        rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
        cols: dict[str, np.ndarray] = {}
        for i in spec.inputs:
            shape = (ticks,) if i.size is None else (ticks, i.size)
            if i.kind is ir.Ty.BOOL:
                v = (rng.random(shape) < 0.9).astype(float)
            else:
                lo, hi = i.lo if i.lo is not None else -1.0, i.hi if i.hi is not None else 1.0
                v = lo + (hi - lo) * (0.5 + 0.5 * np.sin(np.arange(ticks) / rng.uniform(3, 30)))
                v = (v if i.size is None else np.repeat(v[:, None], i.size, 1) * rng.uniform(0, 1, shape)).reshape(shape)
            bad = rng.random(shape) < 0.01
            v[bad] = draw(special)
            cols[i.name] = v
            age = np.zeros(ticks, np.uint32)
            age[rng.random(ticks) < 0.02] = np.uint32(i.fresh_ms + 1)
            cols[f"{i.name}_age_ms"] = age
        return make_trace(spec, cols)

    return params, trace()


def differential_rate(examples: int) -> tuple[float, int]:
    """(examples per second, examples run) of the C-against-model property on the default spec."""
    from hypothesis import HealthCheck, Phase, given, settings

    spec = load_spec(bundled("carry_assist.yaml"))
    model = build_c(spec)  # compiled before the clock starts (cached)
    params, traces = _strategies(spec)
    ran = [0]

    @settings(max_examples=examples, database=None, derandomize=True, deadline=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(params=params, trace=traces)
    def prop(params: dict[str, Any], trace: Any) -> None:
        ran[0] += 1
        with np.errstate(all="ignore"):
            bad = first_difference(spec, run_python(spec, trace, params), run_c(spec, trace, params, model))
        assert bad is None, bad

    t0 = time.perf_counter()
    prop()
    return ran[0] / (time.perf_counter() - t0), ran[0]


# ------------------------------------------------------------------ figures


def figures(quick: bool) -> list[Figure]:
    figs: list[Figure] = []
    with tempfile.TemporaryDirectory() as tmp:
        runs = [generate_and_compile(Path(tmp)) for _ in range(1 if quick else 3)]
        parse, gen, cc = min(runs, key=sum)
        total = parse + gen + cc
        figs += [
            Figure("timings.generate_compile_s", "generate + compile the default spec (C and Python model)", total, "s",
                   f"<= {GENERATE_TARGET_S:g} s", at_most(total, GENERATE_TARGET_S),
                   f"parse and check {parse:.2f} s, generate {gen:.2f} s, gcc -O2 {cc:.2f} s; best of {len(runs)}"),
            Figure("timings.generate_compile.parse_s", "  parse and check the spec", parse, "s"),
            Figure("timings.generate_compile.generate_s", "  generate and write the C and the Python model", gen, "s"),
            Figure("timings.generate_compile.compile_s", "  compile the generated C (gcc -O2 -c)", cc, "s"),
        ]
        if quick:
            figs.append(not_measured("timings.generate_command_s", "`gaitspec generate` command, fresh interpreter", "s",
                                     "skipped in --quick"))
        else:
            cli_s, proc = _cli(["generate", str(bundled("carry_assist.yaml")), "-o", tmp])
            figs.append(Figure("timings.generate_command_s", "`gaitspec generate` command, fresh interpreter", cli_s if
                               proc.returncode == 0 else None, "s", note="interpreter start-up and imports included"
                               if proc.returncode == 0 else f"exit {proc.returncode}: {proc.stderr.strip()[-200:]}"))
    try:
        import hypothesis  # noqa: F401  (the test and bench extras)
    except ImportError:
        figs.append(not_measured("timings.differential.examples_per_s", "differential examples, C against the model",
                                 "examples/s", "hypothesis is not installed: pip install -e '.[bench]'"))
    else:
        rate, n = differential_rate(5 if quick else 40)
        figs.append(Figure("timings.differential.examples_per_s", "differential examples, C against the model",
                           rate, "examples/s", note=f"{n} examples of 20-300 ticks, states and output bits compared"))
    if quick:
        figs += [not_measured("timings.verify_s", "`gaitspec verify` on the default spec", "s", "skipped in --quick"),
                 not_measured("timings.verify.proved", "  properties proved", "properties", "skipped in --quick")]
        return figs
    with tempfile.TemporaryDirectory() as tmp:
        secs, proc = _cli(["verify", str(bundled("carry_assist.yaml")), "--json", "-o", tmp])
    try:
        rep = json.loads(proc.stdout)
    except json.JSONDecodeError:
        rep = None
    if rep is None:
        why = f"exit {proc.returncode}: {proc.stderr.strip()[-300:]}"
        figs += [not_measured("timings.verify_s", "`gaitspec verify` on the default spec", "s", why),
                 not_measured("timings.verify.proved", "  properties proved", "properties", why)]
        return figs
    results = rep["results"]
    proved = sum(1 for r in results if r["verdict"] == "proved")
    verdicts = sorted({r["verdict"] for r in results} - {"proved"})
    others = "; ".join(f"{v}: " + ", ".join(r["name"] for r in results if r["verdict"] == v) for v in verdicts)
    figs += [Figure("timings.verify_s", "`gaitspec verify` on the default spec", secs, "s",
                    note=f"status {rep['status']}, {len(results)} properties; the verifier's own clock: {rep['seconds']} s"),
             Figure("timings.verify.proved", "  properties proved", float(proved), "properties",
                    note=f"of {len(results)}" + (f"; the others: {others}" if others else ""))]
    return figs


def main(argv: list[str] | None = None) -> int:
    from .figures import module_main

    return module_main(figures, __doc__ or "", argv)


if __name__ == "__main__":
    sys.exit(main())
