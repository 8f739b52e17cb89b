"""`gaitspec firmware SPEC --target BOARD [--can BINDING] [-o DIR] [--qemu TRACE]`: the Cortex-M4F
firmware of a spec, built, measured against the target's budgets and, with --qemu, run under
QEMU on a trace's CAN frames (docs/firmware.md)."""

from __future__ import annotations

import argparse
from typing import Any

from .cli_build import _binding_path, _cited
from .frontend import load_spec, parse_overrides


def cmd_firmware(args: argparse.Namespace) -> int:
    from .backends.firmware_build import build_firmware, format_build, parse_budgets
    from .can import load_can_binding
    from .outfiles import check_output_dir

    out = check_output_dir(args.output or f"firmware-{args.target}")  # before any work
    budgets = parse_budgets(args.budget or [])
    spec = load_spec(args.spec, parse_overrides(args.set or []))
    bpath = _binding_path(args.spec, spec.name, args.can)
    binding = load_can_binding(spec, bpath)
    trace = None
    if args.qemu is not None:
        from gaitspec.sim.traces.tracefile import load_trace

        trace = load_trace(spec, args.qemu, args.binding)  # a bad trace is refused before the build
    built = build_firmware(spec, binding, _cited(args.spec), _cited(bpath), args.target, out, budgets=budgets,
                           opt=f"-{args.opt}")
    print("\n".join(format_build(built, spec.name)))
    if trace is None:
        return 0
    return _run_qemu(spec, binding, trace, built)


def _run_qemu(spec: Any, binding: Any, trace: Any, built: Any) -> int:
    from gaitspec.sim.can.replay import format_replay
    from gaitspec.sim.can.schedule import SyncSchedule
    from gaitspec.sim.native.firmware_run import compare_with_model, run_qemu

    run = run_qemu(built.elf, built.target, SyncSchedule(spec, binding, trace).ticks())
    print(f"QEMU -M {built.target.machine} on {trace.source}: {run.status_text} (status {run.status}), "
          f"{run.wall_s:.1f} s")
    if run.figures is not None and run.figures["ticks"]:
        n = run.figures["ticks"]
        print(f"  {n} ticks; instructions per tick (QEMU icount): step {run.per_tick('step'):.1f} "
              f"(max {run.max_instructions('step'):.0f}), whole tick {run.per_tick('tick'):.1f} "
              f"(max {run.max_instructions('tick'):.0f})")
    res = compare_with_model(spec, binding, run)
    print("\n".join("  " + line for line in format_replay(res, "commands against the Python model")))
    if run.status != 0:
        return int(run.status)
    return 1 if res.differences or res.missing or res.ticks != trace.ticks else 0


def add_parsers(sub: Any) -> None:
    from .backends.firmware_build import TARGETS

    p: argparse.ArgumentParser = sub.add_parser(
        "firmware", help="build the Cortex-M4F firmware of a spec, check its budgets, run it under QEMU",
        description="Write and compile the Cortex-M4F firmware (the runtime core on a board) of a spec and its "
                    "CAN binding with arm-none-eabi-gcc, print the sizes of the step and the image, the state and "
                    "parameter structs and the worst-case tick stack, and fail (status 2) when one exceeds the "
                    "target's budget. With --qemu, run it under QEMU on a trace's CAN frames and check every "
                    "command against the Python model (exit: the firmware's status, else 1 on a difference).")
    p.add_argument("spec", help="spec file (YAML)")
    p.add_argument("--target", required=True, choices=sorted(TARGETS), help="the board")
    p.add_argument("--can", metavar="BINDING",
                   help="CAN binding (default: bindings/can_<spec name>.yaml beside the spec, or the bundled one)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a parameter's default (repeatable)")
    p.add_argument("-o", "--output", metavar="DIR", help="output folder (default: firmware-TARGET)")
    p.add_argument("--budget", action="append", metavar="NAME=BYTES",
                   help="override a budget of the target: flash, ram or stack (repeatable)")
    p.add_argument("--opt", default="O2", choices=["O0", "O1", "O2", "O3", "Os"],
                   help="gcc optimisation level (default: O2)")
    p.add_argument("--qemu", metavar="TRACE", help="run the firmware under QEMU on this trace's CAN frames")
    p.add_argument("--binding", help="column binding of the trace (default: chosen from its columns)")
    p.set_defaults(fn=cmd_firmware)
