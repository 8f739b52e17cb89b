"""`gaitspec bench [--json] [--quick]`: every benchmark figure measured in one run, with its
target (docs/benchmarks.md). The benchmarks live in gaitspec.bench, imported only when the
command runs."""

from __future__ import annotations

import argparse
from typing import Any


def cmd_bench(args: argparse.Namespace) -> int:
    from gaitspec.bench.suite import run

    return run(args.json, args.quick, args.only)


def add_parsers(sub: Any) -> None:
    from gaitspec.bench.suite import add_options  # argparse options only: no benchmark runs here

    p: argparse.ArgumentParser = sub.add_parser(
        "bench", help="measure speed, size and accuracy, with the targets (table or --json)",
        description="Measure every benchmark figure in one run (step instructions, M4F cost, throughput against "
                    "Python state-machine libraries, CAN runtime latency, generate/compile/verify times, "
                    "detection accuracy) and print it beside its target.")
    add_options(p)
    p.set_defaults(fn=cmd_bench)
