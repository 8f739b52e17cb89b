"""Test helpers: the host runtime and playback in one process over python-can's virtual bus."""

from __future__ import annotations

import itertools
import threading
from pathlib import Path
from typing import Any, TextIO

from gaitspec import ir
from gaitspec.sim.can.bus import open_bus
from gaitspec.sim.can.host_runtime import HostOptions, HostResult, HostRuntime
from gaitspec.sim.can.playback import Playback, PlaybackOptions, PlaybackResult
from gaitspec.sim.can.recorder import Recorder
from gaitspec.sim.can.steppers import CStepper
from gaitspec.sim.traces.trace import Trace

_channels = itertools.count()


def host_and_playback(spec: ir.Spec, binding: Any, trace: Trace, log: Path | None, tick: str = "sync",
                      progress: TextIO | None = None, **options: Any) -> tuple[PlaybackResult, HostResult]:
    """`gaitspec run` in a thread and playback in this one, on a fresh virtual channel."""
    channel = f"host-test-{next(_channels)}"
    host_bus, pb_bus = open_bus("virtual", channel), open_bus("virtual", channel)
    stop = threading.Event()
    host = HostRuntime(spec, binding, host_bus, Recorder(None), HostOptions(tick=tick, should_stop=stop.is_set, progress=progress),
                       CStepper(spec))
    done: list[HostResult] = []
    th = threading.Thread(target=lambda: done.append(host.run()))
    th.start()
    try:
        with Recorder(log) as rec:
            result = Playback(spec, binding, trace, pb_bus, rec, PlaybackOptions(sync=tick == "sync", **options)).run()
    finally:
        stop.set()
        th.join(10)
        host_bus.shutdown()
        pb_bus.shutdown()
    return result, done[0]
