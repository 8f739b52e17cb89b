"""Per-run summaries: time in each state, entries into each state, output statistics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitspec.sim.traces.trace import RunResult


@dataclass
class MachineSummary:
    name: str
    share: dict[str, float]  # state -> fraction of ticks
    entries: dict[str, int]  # state -> number of transitions into it


@dataclass
class OutputSummary:
    name: str
    mean: float
    peak: float


def summarize(result: RunResult) -> tuple[list[MachineSummary], list[OutputSummary]]:
    machines = []
    for m, seq in result.states.items():
        names = result.state_names[m]
        n = max(len(seq), 1)
        share = {s: float(np.count_nonzero(seq == i)) / n for i, s in enumerate(names)}
        entered = seq[1:][seq[1:] != seq[:-1]]
        entries = {s: int(np.count_nonzero(entered == i)) for i, s in enumerate(names)}
        machines.append(MachineSummary(m, share, entries))
    outputs = [OutputSummary(o, float(np.mean(v)) if len(v) else 0.0, float(np.max(np.abs(v))) if len(v) else 0.0)
               for o, v in result.outputs.items()]
    return machines, outputs


def format_summary(result: RunResult, duration_s: float) -> str:
    machines, outputs = summarize(result)
    lines = []
    for ms in machines:
        parts = [f"{s} {100 * f:5.1f}% ({ms.entries[s]} entries)" for s, f in ms.share.items()]
        lines.append(f"  {ms.name:<8} " + ", ".join(parts))
    lines.append("  outputs  " + ", ".join(f"{o.name} mean {o.mean:.3f} peak {o.peak:.3f}" for o in outputs))
    lines.append(f"  duration {duration_s:.1f} s")
    return "\n".join(lines)
