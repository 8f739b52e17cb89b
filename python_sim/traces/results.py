"""Per-tick results as CSV: time, machine states by name, outputs."""

from __future__ import annotations

import csv
from pathlib import Path

from gaitspec.sim.traces.trace import RunResult, Trace


def write_result(trace: Trace, result: RunResult, path: str | Path) -> None:
    machines = list(result.states)
    outputs = list(result.outputs)
    with Path(path).open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["time_s", *machines, *outputs])
        for k in range(trace.ticks):
            row = [f"{trace.time_s[k]:.6f}"]
            row += [result.state_names[m][int(result.states[m][k])] for m in machines]
            row += [repr(float(result.outputs[o][k])) for o in outputs]
            w.writerow(row)
