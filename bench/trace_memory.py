"""Trace memory benchmark: peak resident memory and wall time of `gaitspec simulate` on long logs.

Writes a gaitpdb-format recording (21 columns: time, 2 x 8 insole sensors, 2 total forces,
2 reference contacts) of N rows by repeating the bundled excerpt's rows under a steady clock,
then runs `gaitspec simulate` on it in a child process and reads the child's peak RSS from the
operating system (getrusage of the waited-for child). Cases:

- N rows at 100 Hz with the default spec (the Python model; and the compiled C with `--c`);
- a one-hour log at 1 kHz (3.6 M rows) read by the default 100 Hz spec (and, with
  `--hour-at-1khz`, by the spec set to 1 kHz: 3.6 M ticks).

Target: under 2 GB for 10 M rows. CPU time is the child's own (user + system); wall times on a
shared machine are indications only.

    python bench/trace_memory.py [--rows N] [--c] [--no-hour] [--hour-at-1khz]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from gaitspec.sim.traces.tracefile import bundled_recording

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SPEC = ROOT / "spec" / "carry_assist.yaml"
BINDING = ROOT / "spec" / "bindings" / "physionet_gaitpdb.yaml"
TARGET_MB = 2048.0
# Measure the child alone: a fresh interpreter waits for the command and reports its peak.
_PEAK = ("import resource, subprocess, sys; rc = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL).returncode; "
         "u = resource.getrusage(resource.RUSAGE_CHILDREN); print(u.ru_maxrss, rc, u.ru_utime + u.ru_stime)")


@dataclass(frozen=True)
class Row:
    case: str
    rows: int
    file_mb: float
    ticks: int
    peak_mb: float
    cpu_s: float
    wall_s: float


def write_recording(path: Path, rows: int, rate_hz: float) -> None:
    """`rows` rows of the bundled insole excerpt, repeated, timed at `rate_hz`."""
    lines = bundled_recording("gaitpdb_GaCo01_01.csv").read_text(encoding="utf-8").splitlines()
    body = [line.split(",", 1)[1] for line in lines[1:]]
    digits = 3 if rate_hz > 100 else 2
    with path.open("w", encoding="utf-8") as fh:
        fh.write(lines[0] + "\n")
        step = 100_000
        for start in range(0, rows, step):
            fh.write("".join(f"{i / rate_hz:.{digits}f},{body[i % len(body)]}\n"
                             for i in range(start, min(start + step, rows))))


def measure(case: str, spec: Path, trace: Path, rows: int, ticks: int, backend: str, *extra: str) -> Row:
    cmd = [sys.executable, "-c", _PEAK, sys.executable, "-m", "gaitspec.cli", "simulate", str(spec),
           "--trace", str(trace), "--backend", backend, *extra]
    t0 = time.perf_counter()
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.split()
    wall = time.perf_counter() - t0
    if out[1] != "0":
        raise SystemExit(f"{case}: simulate exited with status {out[1]}")
    return Row(case, rows, trace.stat().st_size / 2**20, ticks, int(out[0]) / 1024, float(out[2]), wall)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rows", type=int, default=10_000_000, help="rows of the 100 Hz log (default: 10 M)")
    ap.add_argument("--c", action="store_true", help="also run the compiled C backend on it")
    ap.add_argument("--no-hour", action="store_true", help="skip the one-hour 1 kHz log")
    ap.add_argument("--hour-at-1khz", action="store_true", help="also run the hour with the spec set to 1 kHz")
    args = ap.parse_args()
    results: list[Row] = []
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        log = d / "long_100hz.csv"
        write_recording(log, args.rows, 100.0)
        results.append(measure(f"{args.rows} rows at 100 Hz, python", SPEC, log, args.rows, args.rows, "python"))
        if args.c:
            results.append(measure(f"{args.rows} rows at 100 Hz, c", SPEC, log, args.rows, args.rows, "c"))
        log.unlink()
        if not args.no_hour:
            hour = d / "hour_1khz.csv"
            write_recording(hour, 3_600_000, 1000.0)
            binding = d / "insoles_1khz.yaml"  # the bundled insole binding, at the log's rate
            binding.write_text(BINDING.read_text(encoding="utf-8").replace("rate_hz: 100}", "rate_hz: 1000}"),
                               encoding="utf-8")
            results.append(measure("1 h at 1 kHz, 100 Hz spec, python", SPEC, hour, 3_600_000, 360_000, "python",
                                   "--binding", str(binding)))
            if args.hour_at_1khz:
                spec_1k = d / "carry_assist_1khz.yaml"
                spec_1k.write_text(SPEC.read_text(encoding="utf-8").replace("\nrate_hz: 100\n", "\nrate_hz: 1000\n"),
                                   encoding="utf-8")
                results.append(measure("1 h at 1 kHz, 1 kHz spec, python", spec_1k, hour, 3_600_000, 3_600_000,
                                       "python", "--binding", str(binding)))
    print("| case | rows | file MB | ticks | peak RSS MB | CPU s | wall s |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for r in results:
        print(f"| {r.case} | {r.rows} | {r.file_mb:.0f} | {r.ticks} | {r.peak_mb:.0f} | {r.cpu_s:.0f} | {r.wall_s:.0f} |")
    worst = max(r.peak_mb for r in results)
    print(f"\npeak {worst:.0f} MB, target under {TARGET_MB:.0f} MB: {'met' if worst < TARGET_MB else 'MISSED'}")
    return 0 if worst < TARGET_MB else 1


if __name__ == "__main__":
    sys.exit(main())
