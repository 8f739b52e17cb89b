"""What every command module of the `gaitspec` command line shares: exit statuses, the spec
argument with its `--set` overrides, trace and backend options, and the runners the commands
hand to lower layers (the verifier's counterexample replay takes them as callables).

A command module (`cli_*.py`) defines `add_parsers(sub)`, which adds its sub-commands with
`add_spec_command` or `sub.add_parser`, each with `set_defaults(fn=...)` returning an exit
status; `gaitspec.cli.build_parser` calls it."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import ir
from .frontend import load_spec, parse_overrides

if TYPE_CHECKING:
    from gaitspec.sim.traces.trace import RunResult, Trace

    from .verify.replay import Runner

EXIT_OK, EXIT_VIOLATED, EXIT_BAD_INPUT, EXIT_INTERNAL = 0, 1, 2, 3
# A closed stdout (`gaitspec diagram SPEC | head -1`): as a process killed by SIGPIPE reports.
EXIT_BROKEN_PIPE = 141

Command = Callable[[argparse.Namespace], int]


def add_spec_command(sub: Any, name: str, help_: str, fn: Command) -> argparse.ArgumentParser:
    """A sub-command whose first argument is a spec file, with repeatable `--set NAME=VALUE`."""
    p: argparse.ArgumentParser = sub.add_parser(name, help=help_, description=help_)
    p.add_argument("spec", help="spec file (YAML)")
    add_set_option(p)
    p.set_defaults(fn=fn)
    return p


def add_set_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a parameter's default (repeatable)")


def add_trace_options(p: argparse.ArgumentParser, trace_help: str) -> None:
    p.add_argument("--trace", required=True, help=trace_help)
    p.add_argument("--binding", help="column binding file (default: detected from the header)")
    p.add_argument("--max-gap", type=float, default=60.0, metavar="SECONDS",
                   help="longest time between two rows that is simulated (default: 60; docs/traces.md)")


def add_backend_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=["python", "c"], default="python",
                   help="run the Python reference model or the generated C, compiled (default: python)")


def overrides_of(args: argparse.Namespace) -> dict[str, str]:
    """The `--set` values by parameter name."""
    return parse_overrides(getattr(args, "set", None) or [])


def spec_of(args: argparse.Namespace) -> ir.Spec:
    """The spec named by the command line, with its `--set` overrides applied."""
    return load_spec(args.spec, overrides_of(args))


def cited(path: str) -> str:
    """The spec path as generated code cites it: relative paths as given, else the file name."""
    p = Path(path)
    return p.as_posix() if not p.is_absolute() else p.name


def run_backend(spec: ir.Spec, trace: Trace, params: Mapping[str, Any] | None, backend: str) -> RunResult:
    """The spec over a trace in the Python model or the compiled C."""
    if backend == "c":
        from gaitspec.sim.native.cbridge import run_c

        return run_c(spec, trace, dict(params or {}))
    from gaitspec.sim.traces.runner import run_python

    return run_python(spec, trace, dict(params or {}))


def _csv_runner(backend: str) -> Runner:
    def runner(spec: ir.Spec, csv_path: Path, params: Mapping[str, Any]) -> RunResult:
        from gaitspec.sim.traces.tracefile import load_trace

        return run_backend(spec, load_trace(spec, csv_path), params, backend)

    return runner


def replay_runners(use_c: bool) -> dict[str, Runner]:
    """What replays a counterexample CSV: the simulator's reader into the Python model (the
    reference) and, when asked, into the generated C."""
    out = {"python": _csv_runner("python")}
    if use_c:
        out["c"] = _csv_runner("c")
    return out
