"""Commands of the python-can nodes: `playback` (the virtual exoskeleton), `run` (the lab host
runtime) and `replay` (a recorded bus log through the Python model)."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path
from typing import Any

from .errors import UsageError
from .frontend import load_spec, parse_overrides

DEFAULT_BINDING = "can_carry_assist.yaml"


def _spec_and_binding(args: argparse.Namespace) -> tuple[Any, Any]:
    from importlib import resources

    from .can import load_can_binding

    spec_path = args.spec or Path(str(resources.files("gaitspec.specs").joinpath("carry_assist.yaml")))
    spec = load_spec(spec_path, parse_overrides(args.set or []))
    path = args.can
    if path is None:
        bundled = Path(str(resources.files("gaitspec.specs").joinpath("bindings", f"can_{spec.name}.yaml")))
        if not bundled.exists():
            raise UsageError(f"{args.spec}: no bundled CAN binding for spec '{spec.name}': give one with --can BINDING")
        path = bundled
    return spec, load_can_binding(spec, path)


def _bus(args: argparse.Namespace) -> Any:
    from gaitspec.sim.can.bus import open_bus, parse_bus_options

    return open_bus(args.interface, args.channel, parse_bus_options(args.bus_opt))


def _add_bus_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--interface", required=True, help="python-can interface (socketcand, virtual, slcan, pcan, ...)")
    p.add_argument("--channel", required=True,
                   help="python-can channel; for socketcand HOST:PORT[/CANIF] (CANIF default can0)")
    p.add_argument("--bus-opt", action="append", metavar="KEY=VALUE",
                   help="extra keyword argument of can.Bus, e.g. bitrate=1000000 (repeatable)")
    p.add_argument("--can", metavar="BINDING", help="CAN binding (default: the bundled can_<spec name>.yaml)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a parameter of the spec (repeatable)")


def _stop_on_sigterm() -> None:
    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


def cmd_playback(args: argparse.Namespace) -> int:
    from gaitspec.sim.can.playback import Playback, PlaybackOptions
    from gaitspec.sim.can.recorder import Recorder
    from gaitspec.sim.traces.tracefile import load_trace

    if args.as_fast_as_possible and not args.sync:
        raise UsageError("--as-fast-as-possible paces on the controller's replies to SYNC: give --sync too")
    if args.rate_scale <= 0:
        raise UsageError(f"--rate-scale must be positive, not {args.rate_scale:g}")
    spec, binding = _spec_and_binding(args)
    trace = load_trace(spec, args.trace, args.binding)
    bus = _bus(args)
    _stop_on_sigterm()
    try:
        with Recorder(args.log) as rec:
            pb = Playback(spec, binding, trace, bus, rec, PlaybackOptions(
                sync=args.sync, rate_scale=args.rate_scale, duration_s=args.duration,
                as_fast_as_possible=args.as_fast_as_possible, progress=_progress_fn()))
            result = pb.run()
    except KeyboardInterrupt:
        return 130
    finally:
        bus.shutdown()
    print(f"playback of {trace.source}: {result.ticks} ticks at {spec.rate_hz * args.rate_scale:g} Hz"
          f"{' with SYNC' if args.sync else ''} on {args.interface} {args.channel}")
    for line in result.stats.lines():
        print(f"  {line}")
    print(f"  timing: {result.lateness}")
    if args.log:
        print(f"  wrote {args.log} ({rec.count} frames)")
    return 0 if result.stats.lost == 0 else 1


def _progress_fn() -> Any:
    if not sys.stdout.isatty():
        return None

    def show(k: int, total: int, stats: Any) -> None:
        if k % 50 == 0 or k == total - 1:
            sys.stdout.write(f"\rtick {k + 1}/{total}  sent {stats.sent}  received {stats.received}   ")
            sys.stdout.flush()
            if k == total - 1:
                sys.stdout.write("\n")

    return show


def cmd_run(args: argparse.Namespace) -> int:
    from gaitspec.sim.can.host_runtime import HostOptions, HostRuntime, progress_stream
    from gaitspec.sim.can.recorder import Recorder
    from gaitspec.sim.can.steppers import CStepper

    spec, binding = _spec_and_binding(args)
    stepper = CStepper(spec)
    bus = _bus(args)
    _stop_on_sigterm()
    try:
        with Recorder(args.log) as rec:
            host = HostRuntime(spec, binding, bus, rec, HostOptions(tick=args.tick, duration_s=args.duration,
                                                                    progress=progress_stream()), stepper)
            print(f"{spec.name}: host runtime on {args.interface} {args.channel}, {args.tick} tick at "
                  f"{spec.rate_hz:g} Hz", flush=True)
            result = host.run()
    finally:
        bus.shutdown()
    for line in result.lines():
        print(line)
    return 1 if result.transport_failed else 0


def cmd_replay(args: argparse.Namespace) -> int:
    from gaitspec.sim.can.recorder import read_log
    from gaitspec.sim.can.replay import format_replay, replay_log

    spec, binding = _spec_and_binding(args)
    result = replay_log(spec, binding, read_log(args.log))
    for line in format_replay(result, args.log):
        print(line)
    if result.ticks == 0:
        print(f"{args.log}: no SYNC frame: a replay needs a log of a SYNC-ticked run", file=sys.stderr)
        return 1
    return 1 if result.differences else 0


def add_parsers(sub: Any) -> None:
    p = sub.add_parser("playback", help="play a trace onto a CAN bus as the exoskeleton's sensors and drives",
                       description="Play a trace onto a CAN bus in real time as the DBC's sensor frames (the "
                                   "virtual exoskeleton), answer as the drives, record the bus and count lost commands.")
    p.add_argument("trace", help="CSV trace (native schema or a bundled dataset)")
    p.add_argument("--spec", default=None, help="spec file (default: the bundled carry_assist.yaml)")
    p.add_argument("--binding", help="column binding of the trace (default: detected from the header)")
    _add_bus_options(p)
    p.add_argument("--sync", action="store_true", help="send a SYNC frame after each tick's sensor frames")
    p.add_argument("--as-fast-as-possible", action="store_true",
                   help="with --sync: start the next tick as soon as this tick's commands came")
    p.add_argument("--log", help="record every frame on the bus to this python-can log (.blf, .log, .asc)")
    p.add_argument("--rate-scale", type=float, default=1.0, help="play this many times faster than real time (default 1)")
    p.add_argument("--duration", type=float, help="play only the first S seconds of the trace")
    p.set_defaults(fn=cmd_playback)

    r = sub.add_parser("run", help="the lab host runtime: the compiled C step on a python-can bus",
                       description="Run the spec's compiled C step on any python-can bus with the C runtime's "
                                   "supervisor; Ctrl-C or SIGTERM sends the safe state before exit.")
    r.add_argument("spec", help="spec file (YAML)")
    _add_bus_options(r)
    r.add_argument("--tick", choices=["timer", "sync"], default="timer",
                   help="tick source: a timer at the spec's rate, or one tick per SYNC frame (default timer)")
    r.add_argument("--log", help="record every frame on the bus to this python-can log (.blf, .log, .asc)")
    r.add_argument("--duration", type=float, help="stop after S seconds")
    r.set_defaults(fn=cmd_run)

    rp = sub.add_parser("replay", help="check a recorded bus log's torque commands against the Python model",
                        description="Decode the inputs from a recorded bus log with the SYNC timing rule, run the "
                                    "Python model with the runtime's supervisor rules and compare every torque command "
                                    "after DBC quantisation; exit 1 at a difference, 0 when all are equal.")
    rp.add_argument("spec", help="spec file (YAML)")
    rp.add_argument("log", help="python-can log of a SYNC-ticked run (.blf, .log, .asc)")
    rp.add_argument("--can", metavar="BINDING", help="CAN binding (default: the bundled can_<spec name>.yaml)")
    rp.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a parameter of the spec (repeatable)")
    rp.set_defaults(fn=cmd_replay)
