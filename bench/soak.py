"""Soak: the C runtime against playback of a recording at 1 kHz over socketcand, for minutes.

gaitspec-rt, built as `gaitspec build` builds it for the 1 kHz test spec, ticks on its own clock
(`--tick timer`) and serves socketcand on 127.0.0.1; playback (`gaitspec.sim.can.playback`) plays
the bundled recording gaitpdb_GaCo01_01 (121 s, resampled to 1 kHz, looped to fill the time) as
the sensors' frames at their cycle times. Every 10 s the operator's enable is released for half
a second: a fault latched since (an overrun on a busy machine latches zero torque until the
enable is released) is cleared and the torque comes back, so that the soak keeps stepping the
walking states and goes through the recovery again and again.

What it reports, and the bounds it checks (exit status 1 when one is not met):

- frames playback sent and the runtime received (its exit report): lost = sent - received, 0;
- the torque commands playback was owed (one per drive for every tick the status frames'
  counter says ran) and did not receive: 0; the frames the runtime dropped: 0; and of the
  frames it sent, those playback did not read: only the dropped ones and those before it joined
  (at most those of the ticks up to the first status frame it read). A playback that reads
  slower than the runtime sends (Python on a busy machine) falls behind, the backlog waiting in
  TCP's buffers: after its last tick it reads on until caught up, before the runtime is stopped.
  Once the backlog outgrows the buffers the runtime drops frames for the slow reader, as it
  should, counted: then the playback, not the runtime, was too slow, and its backlog says by how
  much;
- crashes: the runtime's exit status after SIGTERM, 0 (a signal counts as a crash);
- every tick in the per-tick log (rows = the ticks it reports, numbered 0..n-1) and every
  period either ticked or counted as a deadline miss;
- deadline misses and the latency (newest sensor frame read to commands sent, per tick, from
  the log): reported, no bound, since a shared machine sets them;
- resident memory (VmRSS) of the runtime after a 5 s warm-up and at the end, sampled every
  second in between: its growth outside the static memory (the executable's text, data and bss,
  from /proc/PID/smaps) at most 64 KiB at every sample, since the runtime allocates nothing
  after start. Pages of the static buffers first touched later (a latency histogram bin never
  reached before, a deeper output backlog) are VmRSS growth too, bounded by their fixed size:
  reported beside it. Its open descriptors at both ends: the same.

    python -m gaitspec.bench.soak [--minutes M | --seconds S] [--json] [--rt-priority N]
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import can
import numpy as np

from gaitspec import ir
from gaitspec.backends.runtime_build import build_runtime
from gaitspec.can import CanBinding, load_can_binding
from gaitspec.frontend import load_spec
from gaitspec.sim.can.bus import open_bus
from gaitspec.sim.can.playback import Playback, PlaybackOptions, PlaybackResult
from gaitspec.sim.can.recorder import Recorder
from gaitspec.sim.native.rtlog import read_runtime_log
from gaitspec.sim.traces.trace import Trace
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace

from .figures import Figure, at_most, dumps, format_table
from .runtime_latency import BINDING_1KHZ, SPEC_1KHZ, exit_stat, start_runtime

RECORDING = "gaitpdb_GaCo01_01.csv"
WARMUP_S = 5.0  # memory and descriptors are first read this long after playback starts
SAMPLE_EVERY_S = 1.0
RSS_GROWTH_KIB = 64  # the bound on VmRSS growth outside the static memory: nothing is allocated after start
CAUGHT_UP_S = 0.02  # playback has read what the runtime sent up to this long ago
CATCH_UP_S = 120.0  # the most time given to reading a backlog after the last tick
ENABLE_EVERY_S = 10.0  # the enable is released this often (from the start) ...
ENABLE_RELEASED_S = 0.5  # ... for this long
NO_LATENCY = 4294967295  # latency_us of a tick that read no sensor frame


def static_memory_kib(pid: int) -> tuple[int, int]:
    """(resident, size) in KiB of a process's static memory: the mappings of its executable and
    the anonymous one right after them, its bss (from /proc/PID/smaps)."""
    exe = os.readlink(f"/proc/{pid}/exe")
    resident = size = 0
    end = -1  # where the executable's last mapping ended
    counting = False
    for line in Path(f"/proc/{pid}/smaps").read_text().splitlines():
        head = line.split()
        if "-" in head[0] and ":" not in head[0]:  # a mapping: "start-end perms offset dev inode [path]"
            lo, hi = (int(x, 16) for x in head[0].split("-"))
            path = head[5] if len(head) > 5 else ""
            counting = path == exe or (path == "" and lo == end)
            if path == exe:
                end = hi
            if counting:
                size += (hi - lo) // 1024
        elif counting and head[0] == "Rss:":
            resident += int(head[1])
    return resident, size


@dataclass
class Memory:
    """The runtime's VmRSS, the part of it that is its static memory, and its open descriptors,
    read from /proc while it runs."""

    pid: int
    rss_kib: list[int] = field(default_factory=list)
    static_kib: list[int] = field(default_factory=list)
    static_size_kib: int = 0
    fds: list[int] = field(default_factory=list)

    def sample(self) -> None:
        status = Path(f"/proc/{self.pid}/status").read_text()
        rss = [x for x in status.splitlines() if x.startswith("VmRSS:")]
        if not rss:  # exited, not yet reaped
            raise ProcessLookupError(f"process {self.pid} has exited")
        self.rss_kib.append(int(rss[0].split()[1]))
        resident, self.static_size_kib = static_memory_kib(self.pid)
        self.static_kib.append(resident)
        self.fds.append(len(os.listdir(f"/proc/{self.pid}/fd")))


@dataclass
class SoakResult:
    seconds: float  # the time played
    loops: float  # how many times the recording was played
    rt_priority: int  # 0: the default scheduler
    frames_sent: int  # by playback
    frames_received: int  # by the runtime (its exit report)
    commands_owed: int
    commands_lost: int
    rt_frames_sent: int  # by the runtime, from its start (before playback joined too)
    rt_frames_dropped: int
    pb_frames_received: int  # by playback, until the runtime exited
    unread_bound: int  # the most frames the runtime can have sent before playback joined
    backlog_s: float  # how far behind playback's reading was at its last tick
    max_backlog_s: float  # ... and at the most, while it played
    exit_status: int | None  # None: it did not exit when told
    ticks: int  # the runtime's
    ticks_logged: int
    ticks_numbered: bool  # the log's tick column is 0..n-1
    periods: int  # periods from the first deadline to the last logged tick's
    misses_after_bound: int  # at most this many periods skipped after the last logged tick (it overran)
    deadline_misses: int
    faults: str
    latency_us: np.ndarray  # per tick that read a sensor frame
    torque_ticks: int  # ticks that commanded torque (the others: disabled, or a fault latched)
    rss_kib: list[int]  # VmRSS at each sample
    static_kib: list[int]  # of it, the static memory's (its pages are taken as first touched)
    static_size_kib: int  # the static memory in all: text, data, bss
    fds: list[int]
    playback_timing: str
    playback_error: str = ""

    @property
    def frames_lost(self) -> int:
        return self.frames_sent - self.frames_received

    @property
    def unread(self) -> int:
        """Frames the runtime sent that playback did not read."""
        return self.rt_frames_sent - self.pb_frames_received

    @property
    def accounted(self) -> bool:
        """Every frame the runtime sent was read by playback, or counted dropped, or sent before
        playback joined: none vanished uncounted."""
        return 0 <= self.unread - self.rt_frames_dropped <= self.unread_bound

    @property
    def crashes(self) -> int:
        return 0 if self.exit_status == 0 else 1

    @property
    def rss_growth_kib(self) -> int:
        return self.rss_kib[-1] - self.rss_kib[0]

    @property
    def static_growth_kib(self) -> int:
        return self.static_kib[-1] - self.static_kib[0]

    def dynamic_growth_kib(self, at: int = -1) -> int:
        """VmRSS growth outside the static memory (heap, stack, mappings) by sample `at`."""
        return (self.rss_kib[at] - self.static_kib[at]) - (self.rss_kib[0] - self.static_kib[0])

    @property
    def dynamic_growth_max_kib(self) -> int:
        return max(self.dynamic_growth_kib(i) for i in range(len(self.rss_kib)))

    @property
    def every_tick_logged(self) -> bool:
        """Each tick in the log, and each period up to the last logged tick either ticked or was
        counted missed (the misses counted after it: those its own overrun skipped)."""
        after = self.deadline_misses - (self.periods - self.ticks)
        return (self.ticks_logged == self.ticks and self.ticks_numbered
                and 0 <= after <= self.misses_after_bound)


def looped(trace: Trace, ticks: int, release_every: int, released_ticks: int) -> Trace:
    """The recording repeated to `ticks` ticks, the enable released for `released_ticks` every
    `release_every` ticks from the start; ages and reference columns repeat with it, time runs on."""
    reps = -(-ticks // trace.ticks)

    def rep(a: np.ndarray) -> np.ndarray:
        return np.concatenate([a] * reps)[:ticks]

    values = {k: rep(v) for k, v in trace.values.items()}
    enable = values["enable"]
    for start in range(0, ticks, release_every):
        enable[start:start + released_ticks] = 0.0
    return Trace(trace.rate_hz, np.arange(ticks) / trace.rate_hz, values,
                 {k: rep(v) for k, v in trace.ages_ms.items()}, {k: rep(v) for k, v in trace.reference.items()},
                 f"{trace.source} x {ticks / trace.ticks:.2f}", trace.warnings)


class _LastRead(Recorder):
    """Playback's recorder here: keeps no log, notes when the newest frame read was sent (its
    socketcand time stamp, the runtime's wall clock), which says how far behind the reading is."""

    def __init__(self) -> None:
        super().__init__(None)
        self.sent_at = time.time()
        self.max_lag_s = 0.0  # the most the reading was ever behind

    def record(self, msg: can.Message, *, rx: bool) -> None:
        if rx:
            self.sent_at = msg.timestamp
            self.max_lag_s = max(self.max_lag_s, time.time() - msg.timestamp)


@dataclass
class _Session:
    result: PlaybackResult | None
    pb_received: int  # every frame playback read, until the runtime exited
    first_status_tick: int  # the runtime's tick counter in the first status frame playback read
    backlog_s: float  # how far behind playback's reading was at its last tick
    max_backlog_s: float  # ... and at the most, while it played
    exit_status: int | None  # None: it did not exit when told
    report: str  # the runtime's exit report
    error: str


def _session(p: subprocess.Popen[str], port: int, spec: ir.Spec, binding: CanBinding, trace: Trace,
             mem: Memory) -> _Session:
    """Play the trace (sampling the runtime's memory after the warm-up and every second after,
    and once more at the end), read what the runtime sent until caught up, then stop it with
    SIGTERM while still reading (its zero-torque frames go out at exit), and count the commands
    owed and lost over the whole run."""
    warmup = round(WARMUP_S * trace.rate_hz)
    every = round(SAMPLE_EVERY_S * trace.rate_hz)

    def progress(k: int, total: int, _stats: object) -> None:
        if k >= warmup and (k - warmup) % every == 0:
            mem.sample()

    rec = _LastRead()
    bus = open_bus("socketcand", f"127.0.0.1:{port}")
    pb = Playback(spec, binding, trace, bus, rec, PlaybackOptions(progress=progress))
    result: PlaybackResult | None = None
    error = ""
    backlog = most = float("nan")
    try:
        result = pb.run()
        backlog, most = time.time() - rec.sent_at, rec.max_lag_s
        mem.sample()
        give_up = time.monotonic() + CATCH_UP_S
        while time.time() - rec.sent_at > CAUGHT_UP_S and time.monotonic() < give_up:
            pb.receive(0.05)
    except (can.CanError, OSError) as exc:  # the runtime went away: its exit status tells why
        error = f"playback stopped: {exc}"
    p.send_signal(signal.SIGTERM)
    end = time.monotonic() + 10.0
    with contextlib.suppress(can.CanError, OSError):
        while time.monotonic() < end:
            before = pb.stats.received
            pb.receive(0.05)
            if pb.stats.received == before and p.poll() is not None:
                break
    with contextlib.suppress(can.CanError, OSError):
        bus.shutdown()
    pb.count_lost()
    try:
        out = p.communicate(timeout=max(1.0, end - time.monotonic()))[0]
        status: int | None = p.returncode
    except subprocess.TimeoutExpired:
        p.kill()
        out, status = p.communicate()[0], None
    first = pb.statuses[0]["tick"] if pb.statuses else -1
    return _Session(result, pb.stats.received, int(first), backlog, most, status, out, error)


def run_soak(seconds: float, rt_priority: int = 0, work_dir: Path | None = None) -> SoakResult:
    """Build the 1 kHz runtime, soak it for `seconds` of playback, and collect the figures."""
    logging.getLogger("can").setLevel(logging.ERROR)  # python-can warns of every split TCP read
    spec = load_spec(SPEC_1KHZ)
    binding = load_can_binding(spec, BINDING_1KHZ)
    recording = load_trace(spec, bundled_recording(RECORDING))
    ticks = round(seconds * spec.rate_hz)
    trace = looped(recording, ticks, round(ENABLE_EVERY_S * spec.rate_hz), round(ENABLE_RELEASED_S * spec.rate_hz))
    with tempfile.TemporaryDirectory(dir=work_dir) as tmp:
        binary = build_runtime(spec, binding, SPEC_1KHZ.name, BINDING_1KHZ.name, Path(tmp) / "rt").binary
        log = Path(tmp) / "soak.gsrt"
        extra = ["--log", str(log), *(["--rt-priority", str(rt_priority)] if rt_priority else [])]
        p, port = start_runtime(binary, "socketcand", "timer", extra)
        mem = Memory(p.pid)
        try:
            ses = _session(p, port, spec, binding, trace, mem)
        finally:
            if p.poll() is None:
                p.kill()
                p.communicate()
        df = read_runtime_log(log)
    period = float(df.attrs["period_us"])
    tick = df["tick"].to_numpy().astype(np.int64)
    lat = df["latency_us"].to_numpy()
    # the deadline of the last logged tick, in periods since start (the first is one period in),
    # and how many periods its own overrun can have skipped after it
    last = df.iloc[-1] if len(df) else None
    periods = round((float(last["time_us"]) - float(last["late_us"])) / period) if last is not None else 0
    after = int((float(last["late_us"]) + float(last["exec_us"])) // period) + 1 if last is not None else 0
    out, result = ses.report, ses.result
    faults = next((x.split(": ", 1)[1] for x in out.splitlines() if x.startswith("faults: ")), "?")
    per_tick = len(binding.drives) + 2  # the most frames a tick sends: the commands, a status, a heartbeat
    return SoakResult(
        seconds=ticks / spec.rate_hz, loops=ticks / recording.ticks, rt_priority=rt_priority,
        frames_sent=result.stats.sent if result else -1, frames_received=exit_stat(out, "frames received"),
        commands_owed=result.stats.expected if result else -1, commands_lost=result.stats.lost if result else -1,
        rt_frames_sent=exit_stat(out, "frames sent"), rt_frames_dropped=exit_stat(out, "frames dropped"),
        pb_frames_received=ses.pb_received,
        unread_bound=per_tick * (ses.first_status_tick + 1) + len(binding.drives), backlog_s=ses.backlog_s,
        max_backlog_s=ses.max_backlog_s,
        exit_status=ses.exit_status, ticks=exit_stat(out, "ticks"),
        ticks_logged=len(df), ticks_numbered=bool((tick == np.arange(len(tick))).all()), periods=periods,
        misses_after_bound=after, deadline_misses=exit_stat(out, "deadline misses"), faults=faults,
        latency_us=lat[lat != NO_LATENCY].astype(np.float64),
        torque_ticks=int(((df["tau_l"] > 0) | (df["tau_r"] > 0)).sum()), rss_kib=mem.rss_kib or [-1],
        static_kib=mem.static_kib or [-1], static_size_kib=mem.static_size_kib, fds=mem.fds or [-1],
        playback_timing=result.lateness if result else "-", playback_error=ses.error)


def figures(r: SoakResult) -> list[Figure]:
    """The soak's figures; a figure with a target is one of the bounds the exit status checks."""
    lat = r.latency_us if r.latency_us.size else np.array([float("nan")])
    p50, p99 = (float(x) for x in np.percentile(lat, [50, 99]))
    sched = f"SCHED_FIFO priority {r.rt_priority}" if r.rt_priority else "the default scheduler"
    zero = "0"
    rss_note = f"sampled every {SAMPLE_EVERY_S:g} s from {WARMUP_S:g} s: max {max(r.rss_kib)} KiB"
    measured = r.rss_kib[0] >= 0

    def exactly(value: float, want: float) -> bool:
        return value == want

    return [
        Figure("soak.seconds", f"played: {RECORDING} at 1 kHz, looped", r.seconds, "s",
               note=f"{r.loops:.2f} times the recording; playback timing: {r.playback_timing}"),
        Figure("soak.frames_sent", "frames sent by playback (sensors, drive replies)", float(r.frames_sent), "frames"),
        Figure("soak.frames_received", "frames received by the runtime", float(r.frames_received), "frames"),
        Figure("soak.frames_lost", "frames lost (sent - received)", float(r.frames_lost), "frames", zero,
               exactly(r.frames_lost, 0)),
        Figure("soak.commands_lost", "torque commands owed to playback and not received", float(r.commands_lost),
               "commands", zero, exactly(r.commands_lost, 0), f"of {r.commands_owed} owed"),
        Figure("soak.runtime_frames_dropped", "frames the runtime dropped (its peer not reading)",
               float(r.rt_frames_dropped), "frames", zero, exactly(r.rt_frames_dropped, 0)),
        Figure("soak.runtime_frames_unread", "frames the runtime sent that playback did not read", float(r.unread),
               "frames", "dropped + before it joined", r.accounted,
               f"of {r.rt_frames_sent} sent from its start; at most {r.unread_bound} before the first status "
               f"playback read; its reading was {r.backlog_s:.2f} s behind at its last tick, at most {r.max_backlog_s:.2f} s"),
        Figure("soak.crashes", "crashes (exit status after SIGTERM not 0)", float(r.crashes), "", zero,
               exactly(r.crashes, 0), f"exit status {r.exit_status}" + (f"; {r.playback_error}" if r.playback_error else "")),
        Figure("soak.ticks", "ticks the runtime ran", float(r.ticks), "ticks", "every tick logged",
               r.every_tick_logged, f"{r.ticks_logged} logged; {r.ticks} ran + {r.deadline_misses} missed "
               f"= {r.ticks + r.deadline_misses} of {r.periods} periods; faults seen: {r.faults}"),
        Figure("soak.torque_ticks", "ticks that commanded torque", float(r.torque_ticks), "ticks",
               note=f"the others: the enable released ({ENABLE_RELEASED_S:g} s every {ENABLE_EVERY_S:g} s), or a "
               "fault latched until the next release"),
        Figure("soak.deadline_misses", "deadline misses (each an OVERRUN, zero torque)", float(r.deadline_misses),
               "ticks", note=sched),
        Figure("soak.latency_p50_us", "sensor frame read -> commands sent, p50", p50, "us",
               note=f"from the per-tick log, {r.latency_us.size} ticks that read a sensor frame"),
        Figure("soak.latency_p99_us", "sensor frame read -> commands sent, p99", p99, "us"),
        Figure("soak.latency_max_us", "sensor frame read -> commands sent, max", float(np.max(lat)), "us"),
        Figure("soak.rss_start_kib", f"runtime VmRSS after {WARMUP_S:g} s", float(r.rss_kib[0]), "KiB"),
        Figure("soak.rss_end_kib", "runtime VmRSS at the end", float(r.rss_kib[-1]), "KiB", note=rss_note),
        Figure("soak.rss_growth_kib", "runtime VmRSS growth, end - start", float(r.rss_growth_kib), "KiB",
               note=f"of which {r.static_growth_kib} KiB of its static memory first touched (text, data and bss, "
               f"{r.static_size_kib} KiB in all: latency histograms, frame ring, output buffers)"),
        Figure("soak.rss_growth_dynamic_kib", "runtime VmRSS growth outside its static memory (heap, stack, maps)",
               float(r.dynamic_growth_kib()), "KiB", f"<= {RSS_GROWTH_KIB} KiB",
               at_most(float(r.dynamic_growth_max_kib), RSS_GROWTH_KIB) if measured else False,
               f"at most {r.dynamic_growth_max_kib} KiB at any sample"),
        Figure("soak.fds_start", f"runtime open descriptors after {WARMUP_S:g} s", float(r.fds[0]), "fds"),
        Figure("soak.fds_end", "runtime open descriptors at the end", float(r.fds[-1]), "fds", "= start",
               exactly(r.fds[-1], r.fds[0]) and r.fds[0] >= 0, f"{min(r.fds)}-{max(r.fds)} over the samples"),
    ]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    length = ap.add_mutually_exclusive_group()
    length.add_argument("--minutes", type=float, help="how long to play (default 10)")
    length.add_argument("--seconds", type=float, help="how long to play, in seconds")
    ap.add_argument("--rt-priority", type=int, default=0, metavar="N",
                    help="run the runtime under SCHED_FIFO at priority N (default: the default scheduler)")
    ap.add_argument("--json", action="store_true", help="the figures as JSON ({key: {value, unit, target, met, note}})")
    args = ap.parse_args(argv)
    seconds = args.seconds if args.seconds is not None else 60.0 * (args.minutes if args.minutes is not None else 10.0)
    if seconds < WARMUP_S + 2 * SAMPLE_EVERY_S:
        ap.error(f"the soak needs more than the {WARMUP_S:g} s warm-up: give at least {WARMUP_S + 2 * SAMPLE_EVERY_S:g} s")
    if not 0 <= args.rt_priority <= 99:
        ap.error(f"--rt-priority must be 1..99 (0: the default scheduler), not {args.rt_priority}")
    try:
        figs = figures(run_soak(seconds, args.rt_priority))
    except RuntimeError as exc:  # the runtime did not build or start (SCHED_FIFO not allowed, say)
        print(f"soak: {exc}", file=sys.stderr)
        return 1
    print(dumps(figs) if args.json else format_table(figs))
    return verdict(figs)


def verdict(figs: list[Figure]) -> int:
    """The exit status: 1 when a bound is not met (a loss, a crash, growth, a tick not logged)."""
    return 1 if any(f.met is False for f in figs) else 0


if __name__ == "__main__":
    sys.exit(main())
