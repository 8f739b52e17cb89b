"""`gaitspec build SPEC [--can BINDING] -o DIR`: the C runtime of a spec, written and compiled
into DIR/gaitspec-rt (docs/runtime.md)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .errors import UsageError
from .frontend import load_spec, parse_overrides


def _binding_path(spec_path: str, spec_name: str, given: str | None) -> Path:
    """--can, else bindings/can_<spec name>.yaml beside the spec, else the bundled one."""
    from importlib import resources

    if given is not None:
        return Path(given)
    beside = Path(spec_path).parent / "bindings" / f"can_{spec_name}.yaml"
    if beside.exists():
        return beside
    bundled = Path(str(resources.files("gaitspec.specs").joinpath("bindings", f"can_{spec_name}.yaml")))
    if bundled.exists():
        return bundled
    raise UsageError(f"{spec_path}: no CAN binding can_{spec_name}.yaml beside the spec: give one with --can BINDING")


def _cited(path: str | Path) -> str:
    p = Path(path)
    return p.as_posix() if not p.is_absolute() else p.name


def cmd_build(args: argparse.Namespace) -> int:
    from .backends.runtime_build import build_runtime
    from .can import load_can_binding
    from .outfiles import check_output_dir

    out = check_output_dir(args.output)  # before any work
    spec = load_spec(args.spec, parse_overrides(args.set or []))
    bpath = _binding_path(args.spec, spec.name, args.can)
    binding = load_can_binding(spec, bpath)
    built = build_runtime(spec, binding, _cited(args.spec), _cited(bpath), out, args.cc)
    print(f"{args.spec}: {spec.name} with {bpath}: {len(built.sources)} C sources in {out}")
    print(f"built {built.binary} ({built.size_bytes} bytes); run it with --help for its options")
    return 0


def add_parsers(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser(
        "build", help="write and compile the C runtime (DIR/gaitspec-rt) of a spec and its CAN binding",
        description="Write the generated step, CAN glue and codecs and the runtime sources into DIR and "
                    "compile DIR/gaitspec-rt (C99, warnings as errors).")
    p.add_argument("spec", help="spec file (YAML)")
    p.add_argument("--can", metavar="BINDING",
                   help="CAN binding (default: bindings/can_<spec name>.yaml beside the spec, or the bundled one)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a parameter's default (repeatable)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder (created if missing)")
    p.add_argument("--cc", help="C compiler (default: $CC, else cc)")
    p.set_defaults(fn=cmd_build)
