"""The `gaitspec` command line: validate, generate, simulate, demo (and the verifier's and
evaluation's commands). Spec and data errors print `FILE:LINE:COL: message` and exit with 2;
a violated property exits with 1."""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path

from . import GENERATOR_FORMAT, __version__, cli_bench, cli_build, cli_can, cli_firmware, cli_host
from .cli_common import (
    EXIT_BAD_INPUT,
    EXIT_BROKEN_PIPE,
    EXIT_INTERNAL,
    EXIT_OK,
    EXIT_VIOLATED,
    add_backend_option,
    add_set_option,
    add_spec_command,
    add_trace_options,
    cited,
    overrides_of,
    replay_runners,
    run_backend,
    spec_of,
)
from .errors import SpecError, SpecErrors, UsageError
from .outfiles import check_output_dir, check_output_file, replacing, write_files, write_text


def cmd_validate(args: argparse.Namespace) -> int:
    from .backends.c_model import generate_c
    from .backends.python_model import generate_python

    spec = spec_of(args)
    generate_c(spec, cited(args.spec))  # the C backend's own refusals (C name clashes) count too
    generate_python(spec, cited(args.spec))  # and the Python backend's
    n_tr = sum(len(m.transitions) for m in spec.machines)
    print(f"{args.spec}: ok: {spec.name}, {len(spec.inputs)} inputs, {len(spec.params)} parameters, "
          f"{len(spec.signals)} signals, {len(spec.machines)} machines ({n_tr} transitions), "
          f"{len(spec.outputs)} outputs, {len(spec.invariants)} invariants, {spec.rate_hz:g} Hz {spec.real}")
    if args.can:
        print("\n".join(cli_can.can_report(spec, args.can)))
    return EXIT_OK


def generate_dirs(args: argparse.Namespace) -> tuple[Path | None, Path | None]:
    """Where `generate` writes the C and the Python model. `--c-dir` or `--py-dir` alone writes
    that part only; `-o` gives the folder of the parts not given their own; nothing: both in `.`."""
    if args.output is None and args.c_dir is None and args.py_dir is None:
        return Path("."), Path(".")
    c = args.c_dir or args.output
    py = args.py_dir or args.output
    return (Path(c) if c is not None else None), (Path(py) if py is not None else None)


def cmd_generate(args: argparse.Namespace) -> int:
    from .backends.c_model import generate_c
    from .backends.python_model import generate_python

    spec = spec_of(args)
    c_dir, py_dir = generate_dirs(args)
    if args.can and c_dir is None:
        raise UsageError("generate --can writes the CAN glue beside the C: give --c-dir or -o as well")
    for d, what in ((c_dir, "C folder"), (py_dir, "Python model folder")):
        if d is not None:
            check_output_dir(d, what)
    files: dict[Path, str] = {}  # every text is generated before the first file is written
    if c_dir is not None:
        files.update({c_dir / name: text for name, text in generate_c(spec, cited(args.spec)).items()})
    if py_dir is not None:
        files[py_dir / f"{spec.name}.py"] = generate_python(spec, cited(args.spec))
    if args.can:
        assert c_dir is not None
        files.update(cli_can.generate_can(spec, args.spec, args.can, c_dir))
    for f in write_files(files):
        print(f"wrote {f}")
    return EXIT_OK


def cmd_simulate(args: argparse.Namespace) -> int:
    from gaitspec.sim.evaluation.summary import format_summary
    from gaitspec.sim.traces.results import write_result
    from gaitspec.sim.traces.tracefile import load_trace

    spec = spec_of(args)
    if args.output:
        check_output_file(args.output, "result file")
    trace = load_trace(spec, args.trace, args.binding, max_gap_s=args.max_gap)
    result = run_backend(spec, trace, None, args.backend)
    print(f"{spec.name} on {trace.source}: {trace.ticks} ticks at {spec.rate_hz:g} Hz ({args.backend} backend)")
    print(format_summary(result, trace.ticks / spec.rate_hz))
    if result.violated:
        first = result.violated[0]
        print(f"  invariant {first[1]} violated at tick {first[0]} ({len(result.violated)} violations in all)")
    if args.output:
        with replacing(args.output) as tmp:
            write_result(trace, result, tmp)
        print(f"wrote {args.output}")
    return EXIT_VIOLATED if result.violated else EXIT_OK


def cmd_evaluate(args: argparse.Namespace) -> int:
    import json

    from gaitspec.sim.evaluation.evaluate import evaluate_result, format_evaluation
    from gaitspec.sim.evaluation.fallback import fallback_report, parse_fault, set_values
    from gaitspec.sim.traces.tracefile import load_trace

    spec = spec_of(args)
    trace = load_trace(spec, args.trace, args.binding, max_gap_s=args.max_gap)
    faults = [parse_fault(text, spec, trace, n) for n, text in enumerate(args.fault or [], start=1)]
    ev = evaluate_result(spec, trace, run_backend(spec, trace, None, args.backend))
    text = format_evaluation(ev)
    if faults:  # the sensor fallback, measured on the same trace (docs/evaluation.md)
        rep = fallback_report(spec, trace, faults, set_values(spec, overrides_of(args)),
                              runner=lambda s, t, p: run_backend(s, t, p, args.backend))
        ev["fallback"] = rep.to_dict()
        text += "\n\n" + rep.format()
    print(json.dumps(ev, indent=2) if args.json else text)
    return EXIT_OK


def cmd_compare_variants(args: argparse.Namespace) -> int:
    from gaitspec.sim.traces.tracefile import load_trace
    from gaitspec.sim.variants.report import compare_variants, verifier_peak_rates

    spec = spec_of(args)
    out = check_output_dir(args.output, "report folder")
    trace = load_trace(spec, args.trace, args.binding, max_gap_s=args.max_gap)
    report = compare_variants(spec, trace, out, peak_rates=verifier_peak_rates(), overrides=overrides_of(args))
    print(report.read_text(encoding="utf-8").split("\n\nDefinitions")[0])
    print(f"\nwrote {report} (with the plots beside it)")
    return EXIT_OK


def cmd_verify(args: argparse.Namespace) -> int:
    from .verify.run import run_verify

    spec = spec_of(args)
    out = check_output_dir(args.output, "counterexample folder")
    status, text = run_verify(spec, args.json, out_dir=out, runners=replay_runners(use_c=not args.no_c),
                              strict=args.strict)
    print(text)
    return status


def cmd_diagram(args: argparse.Namespace) -> int:
    from .diagram import render_diagram

    spec = spec_of(args)
    if args.output:
        check_output_file(args.output, "diagram file")
    text = render_diagram(spec, args.format)
    if args.output:
        write_text(args.output, text)
        print(f"wrote {args.output}")
    else:
        print(text, end="" if text.endswith("\n") else "\n")
    return EXIT_OK


def cmd_demo(args: argparse.Namespace) -> int:
    from gaitspec.sim.demo import run_demo

    out = check_output_dir(args.output, "demo folder")
    return run_demo(out_dir=out, backend_check=not args.no_c, report=not args.no_report,
                    overrides=overrides_of(args))


def add_parsers(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The spec commands: validate, generate, simulate, evaluate, compare-variants, verify,
    diagram, and the demo."""
    va = add_spec_command(sub, "validate", "check a spec and report what it declares", cmd_validate)
    cli_can.add_can_option(va, "also check this CAN binding against its DBC and the spec, and print the bus load")
    g = add_spec_command(sub, "generate", "generate the C code and the Python reference model", cmd_generate)
    cli_can.add_can_option(g, "also write the CAN glue and the cantools codec of this binding with the C")
    g.add_argument("-o", "--output", help="folder for both, or for the part without its own folder (default: .)")
    g.add_argument("--c-dir", help="folder for the C files (given alone: only the C is written)")
    g.add_argument("--py-dir", help="folder for the Python model (given alone: only the model is written)")
    s = add_spec_command(sub, "simulate", "run the spec over a CSV trace", cmd_simulate)
    add_trace_options(s, "CSV trace (native schema or a bundled dataset)")
    add_backend_option(s)
    s.add_argument("-o", "--output", help="write per-tick states and outputs to this CSV")
    e = add_spec_command(sub, "evaluate", "compare detected gait events with the trace's reference contact", cmd_evaluate)
    add_trace_options(e, "CSV trace with contact_l and contact_r")
    add_backend_option(e)
    e.add_argument("--json", action="store_true", help="print the evaluation as JSON (docs/evaluation.md)")
    e.add_argument("--fault", action="append", metavar="INPUT:KIND@START[+DURATION][:ELEMENT]",
                   help="inject a sensor fault (dropout, nan, spike, stuck, zero; seconds of trace time; repeatable) "
                        "and report the sensor fallback: framework auto against foot_sensors")
    v = add_spec_command(sub, "compare-variants", "compare the transition-smoothing variants on a trace",
                         cmd_compare_variants)
    add_trace_options(v, "CSV trace (a reference contact makes the per-stride metrics)")
    v.add_argument("-o", "--output", default="variants", help="folder for the report and plots (default: variants)")
    vf = add_spec_command(sub, "verify", "prove determinism, reachability, invariants, fault safety and rate bounds",
                          cmd_verify)
    vf.add_argument("--json", action="store_true", help="print the report as JSON")
    vf.add_argument("-o", "--output", default="out/verify",
                    help="folder for counterexample traces (default: out/verify)")
    vf.add_argument("--no-c", action="store_true", help="replay counterexamples in the Python model only")
    vf.add_argument("--strict", action="store_true", help="treat a bounded (not inductive) result as a failure")
    dg = add_spec_command(sub, "diagram", "draw the machines with their guards", cmd_diagram)
    dg.add_argument("--format", choices=["mermaid", "dot"], default="mermaid",
                    help="Mermaid state diagram or Graphviz DOT (default: mermaid)")
    dg.add_argument("-o", "--output", help="write to this file instead of standard output")
    d = sub.add_parser("demo", help="run the default spec on the bundled recordings",
                       description="run the default spec on the bundled recordings")
    d.add_argument("-o", "--output", default="gaitspec-demo", help="folder for the report (default: gaitspec-demo)")
    add_set_option(d)
    d.add_argument("--no-c", action="store_true", help="skip building and cross-checking the C code")
    d.add_argument("--no-report", action="store_true", help="skip the variant report")
    d.set_defaults(fn=cmd_demo)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="gaitspec", description=__doc__)
    ap.add_argument("--version", action="version", version=f"gaitspec {__version__} (generated-code format {GENERATOR_FORMAT})",
                    help="print the version and exit")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND", help="the command to run (gaitspec COMMAND -h for its options)")
    add_parsers(sub)
    # Further command modules (cli_*.py) register here, one line each: `cli_xxx.add_parsers(sub)`.
    cli_host.add_parsers(sub)
    cli_build.add_parsers(sub)
    cli_firmware.add_parsers(sub)
    cli_bench.add_parsers(sub)
    return ap


def _quiet_stdout() -> None:
    """After the reader of stdout has gone: send what is still buffered nowhere, so that the
    interpreter's last flush does not complain."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        status = int(args.fn(args))
        sys.stdout.flush()  # a closed pipe shows here, inside the handlers, not at exit
        return status
    except BrokenPipeError:
        _quiet_stdout()
        return EXIT_BROKEN_PIPE
    except (SpecErrors, SpecError) as exc:
        print(exc.render(), file=sys.stderr)  # FILE:LINE:COL: error: message, source line, caret
        return EXIT_BAD_INPUT
    except UsageError as exc:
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
