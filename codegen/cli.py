"""The `gaitspec` command line: validate, generate, simulate, demo (and the verifier's and
evaluation's commands). Spec and data errors print `FILE:LINE:COL: message` and exit with 2;
a violated property exits with 1."""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path

from .errors import SpecError, SpecErrors, UsageError
from .frontend import load_spec, parse_overrides

EXIT_OK, EXIT_VIOLATED, EXIT_BAD_INPUT, EXIT_INTERNAL = 0, 1, 2, 3


def _spec(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    return load_spec(args.spec, parse_overrides(args.set or []))


def _cited(path: str) -> str:
    """The spec path as generated code cites it: relative paths as given, else the file name."""
    p = Path(path)
    return p.as_posix() if not p.is_absolute() else p.name


def cmd_validate(args: argparse.Namespace) -> int:
    from .backends.c_model import generate_c

    spec = _spec(args)
    generate_c(spec, _cited(args.spec))  # the C backend's own refusals (C name clashes) count too
    n_tr = sum(len(m.transitions) for m in spec.machines)
    print(f"{args.spec}: ok: {spec.name}, {len(spec.inputs)} inputs, {len(spec.params)} parameters, "
          f"{len(spec.signals)} signals, {len(spec.machines)} machines ({n_tr} transitions), "
          f"{len(spec.outputs)} outputs, {len(spec.invariants)} invariants, {spec.rate_hz:g} Hz {spec.real}")
    return EXIT_OK


def generate_files(spec_path: str, overrides: dict[str, str], c_dir: Path | None, py_dir: Path | None) -> list[Path]:
    """Regenerate the C and Python outputs of a spec; returns the files written."""
    from .backends.c_model import generate_c
    from .backends.python_model import generate_python

    spec = load_spec(spec_path, overrides)
    written: list[Path] = []
    if py_dir is not None:
        py_dir.mkdir(parents=True, exist_ok=True)
        target = py_dir / f"{spec.name}.py"
        target.write_text(generate_python(spec, _cited(spec_path)), encoding="utf-8")
        written.append(target)
    if c_dir is not None:
        c_dir.mkdir(parents=True, exist_ok=True)
        for name, text in generate_c(spec, _cited(spec_path)).items():
            (c_dir / name).write_text(text, encoding="utf-8")
            written.append(c_dir / name)
    return written


def cmd_generate(args: argparse.Namespace) -> int:
    out = Path(args.output)
    c_dir = Path(args.c_dir) if args.c_dir else out
    py_dir = Path(args.py_dir) if args.py_dir else out
    for f in generate_files(args.spec, parse_overrides(args.set or []), c_dir, py_dir):
        print(f"wrote {f}")
    return EXIT_OK


def _run(spec, trace, params, backend: str):  # type: ignore[no-untyped-def]
    if backend == "c":
        from gaitspec.sim.native.cbridge import run_c

        return run_c(spec, trace, params)
    from gaitspec.sim.traces.runner import run_python

    return run_python(spec, trace, params)


def cmd_simulate(args: argparse.Namespace) -> int:
    from gaitspec.sim.evaluation.summary import format_summary
    from gaitspec.sim.traces.results import write_result
    from gaitspec.sim.traces.tracefile import load_trace

    spec = _spec(args)
    trace = load_trace(spec, args.trace, args.binding)
    result = _run(spec, trace, None, args.backend)
    print(f"{spec.name} on {trace.source}: {trace.ticks} ticks at {spec.rate_hz:g} Hz ({args.backend} backend)")
    print(format_summary(result, trace.ticks / spec.rate_hz))
    if result.violated:
        first = result.violated[0]
        print(f"  invariant {first[1]} violated at tick {first[0]} ({len(result.violated)} violations in all)")
    if args.output:
        write_result(trace, result, args.output)
        print(f"wrote {args.output}")
    return EXIT_VIOLATED if result.violated else EXIT_OK


def cmd_evaluate(args: argparse.Namespace) -> int:
    import json

    from gaitspec.sim.evaluation.evaluate import evaluate_result, format_evaluation
    from gaitspec.sim.traces.tracefile import load_trace

    spec = _spec(args)
    trace = load_trace(spec, args.trace, args.binding)
    ev = evaluate_result(spec, trace, _run(spec, trace, None, args.backend))
    print(json.dumps(ev, indent=2) if args.json else format_evaluation(ev))
    return EXIT_OK


def cmd_compare_variants(args: argparse.Namespace) -> int:
    from gaitspec.sim.traces.tracefile import load_trace
    from gaitspec.sim.variants.study import compare_variants

    spec = _spec(args)
    trace = load_trace(spec, args.trace, args.binding)
    report = compare_variants(spec, trace, Path(args.output))
    print(report.read_text(encoding="utf-8").split("\n\nDefinitions")[0])
    print(f"\nwrote {report} (with the plots beside it)")
    return EXIT_OK


def cmd_verify(args: argparse.Namespace) -> int:
    from .verify.run import run_verify

    spec = _spec(args)
    status, text = run_verify(spec, args.json, out_dir=Path(args.output), replay_c=not args.no_c, strict=args.strict)
    print(text)
    return status


def cmd_diagram(args: argparse.Namespace) -> int:
    from .diagram import render_diagram

    text = render_diagram(_spec(args), args.format)
    if args.output:
        Path(args.output).write_text(text, encoding="utf-8")
        print(f"wrote {args.output}")
    else:
        print(text, end="" if text.endswith("\n") else "\n")
    return EXIT_OK


def cmd_demo(args: argparse.Namespace) -> int:
    from gaitspec.sim.demo import run_demo

    return run_demo(out_dir=Path(args.output), backend_check=not args.no_c, report=not args.no_report,
                    overrides=parse_overrides(args.set or []))


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="gaitspec", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)

    def spec_cmd(name: str, help_: str, fn: Callable[[argparse.Namespace], int]) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_, description=help_)
        p.add_argument("spec", help="spec file (YAML)")
        p.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a parameter (repeatable)")
        p.set_defaults(fn=fn)
        return p

    spec_cmd("validate", "check a spec and report what it declares", cmd_validate)
    g = spec_cmd("generate", "generate the C code and the Python reference model", cmd_generate)
    g.add_argument("-o", "--output", default=".", help="output directory for both (default: .)")
    g.add_argument("--c-dir", help="directory for the C files (default: --output)")
    g.add_argument("--py-dir", help="directory for the Python model (default: --output)")
    s = spec_cmd("simulate", "run the spec over a CSV trace", cmd_simulate)
    s.add_argument("--trace", required=True, help="CSV trace (native schema or a bundled dataset)")
    s.add_argument("--binding", help="column binding file (default: detected from the header)")
    s.add_argument("--backend", choices=["python", "c"], default="python")
    s.add_argument("-o", "--output", help="write per-tick states and outputs to this CSV")
    e = spec_cmd("evaluate", "compare detected gait events with the trace's reference contact", cmd_evaluate)
    e.add_argument("--trace", required=True, help="CSV trace with contact_l and contact_r")
    e.add_argument("--binding", help="column binding file (default: detected from the header)")
    e.add_argument("--backend", choices=["python", "c"], default="python")
    e.add_argument("--json", action="store_true", help="print the evaluation as JSON (docs/evaluation.md)")
    v = spec_cmd("compare-variants", "compare the transition-smoothing variants on a trace", cmd_compare_variants)
    v.add_argument("--trace", required=True, help="CSV trace (a reference contact makes the per-stride metrics)")
    v.add_argument("--binding", help="column binding file (default: detected from the header)")
    v.add_argument("-o", "--output", default="variants", help="directory for the report and plots (default: variants)")
    vf = spec_cmd("verify", "prove determinism, reachability, invariants, fault safety and rate bounds", cmd_verify)
    vf.add_argument("--json", action="store_true", help="print the report as JSON")
    vf.add_argument("-o", "--output", default="out/verify", help="directory for counterexample traces (default: out/verify)")
    vf.add_argument("--no-c", action="store_true", help="replay counterexamples in the Python model only")
    vf.add_argument("--strict", action="store_true", help="treat a bounded (not inductive) result as a failure")
    dg = spec_cmd("diagram", "draw the machines with their guards", cmd_diagram)
    dg.add_argument("--format", choices=["mermaid", "dot"], default="mermaid")
    dg.add_argument("-o", "--output", help="write to this file instead of standard output")
    d = sub.add_parser("demo", help="run the default spec on the bundled recordings")
    d.add_argument("-o", "--output", default="gaitspec-demo", help="directory for the report (default: gaitspec-demo)")
    d.add_argument("--set", action="append", metavar="NAME=VALUE")
    d.add_argument("--no-c", action="store_true", help="skip building and cross-checking the C code")
    d.add_argument("--no-report", action="store_true", help="skip the variant report")
    d.set_defaults(fn=cmd_demo)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.fn(args))
    except SpecErrors as exc:
        for e in exc.errors:
            print(e, file=sys.stderr)
        return EXIT_BAD_INPUT
    except (SpecError, UsageError) as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130
    except Exception as exc:  # a bug in gaitspec, not in the user's input
        if os.environ.get("GAITSPEC_DEBUG"):
            traceback.print_exc()
        print(f"gaitspec: internal error: {type(exc).__name__}: {exc} (set GAITSPEC_DEBUG=1 for details)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
