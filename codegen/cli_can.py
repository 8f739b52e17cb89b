"""The `--can BINDING` option of `gaitspec validate` and `gaitspec generate`: check a CAN
binding against its DBC and the spec and print the bus load, or write the CAN glue and the
cantools codec beside the generated C. Binding errors are located (FILE:LINE:COL, status 2)."""

from __future__ import annotations

import argparse
from pathlib import Path

from . import ir
from .can import format_load, load_can_binding, message_loads
from .can.busload import LOAD_LIMIT, load, max_rate_hz
from .cli_common import cited


def add_can_option(p: argparse.ArgumentParser, help_: str) -> None:
    p.add_argument("--can", metavar="BINDING", help=help_)


def can_report(spec: ir.Spec, binding_path: str) -> list[str]:
    """Check the binding (raises located SpecError / SpecErrors) and describe it with its bus load."""
    b = load_can_binding(spec, binding_path)
    loads = message_loads(b)
    drives = ", ".join(f"{d.name} {d.protocol}" + (f" (motor {d.motor_id})" if d.motor_id is not None else "") for d in b.drives)
    lines = [f"{binding_path}: ok: {len(b.inputs)} inputs on {len(b.input_messages())} messages of "
             f"{Path(b.dbc.file).name}, drives {drives}, SYNC 0x{b.sync_id:03X}"]
    lines += [f"{w.replace(': drive', ': warning: drive', 1)}" for w in b.warnings]
    lines += format_load(loads, spec.rate_hz)
    share = load(loads, spec.rate_hz, b.bitrate)
    lines.append(f"  the binding's bus ({b.bitrate // 1000} kbit/s): {100 * share:.1f} % of the {100 * LOAD_LIMIT:.0f} % allowed; "
                 f"this set supports at most {max_rate_hz(loads, b.bitrate):.0f} Hz")
    return lines


def generate_can(spec: ir.Spec, spec_path: str, binding_path: str, c_dir: Path) -> dict[Path, str]:
    """The CAN glue and cantools codec files of a binding, by target path (not yet written)."""
    from .backends.c_can import generate_can_outputs

    b = load_can_binding(spec, binding_path)
    return {c_dir / name: text for name, text in generate_can_outputs(b, cited(spec_path), cited(binding_path)).items()}


def add_parsers(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """No commands of its own: `--can` joins validate and generate (see add_can_option)."""
    del sub
