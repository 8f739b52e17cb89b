"""One benchmark figure, and the two ways `gaitspec bench` shows a list of them.

Every benchmark module has `figures(quick: bool) -> list[Figure]`. The command prints all of
them as one table (`format_table`) or, with `--json`, one object keyed by each figure's stable
dotted key (`to_json`), documented in docs/benchmarks.md so that runs compare over time.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Figure:
    key: str  # stable JSON key, dotted: "step.x86.gcc.O2.foot_sensors.instr_per_tick"
    label: str  # table text
    value: float | None  # None: not measured (note says why)
    unit: str
    target: str = ""  # e.g. "<= 1.00x hand-written", "<= 2048 B"
    met: bool | None = None  # None: no target, or not measured
    note: str = ""


def at_most(value: float | None, limit: float) -> bool | None:
    """Whether a measured value meets an upper bound (None when it was not measured)."""
    return None if value is None or math.isnan(value) else value <= limit


def at_least(value: float | None, limit: float) -> bool | None:
    """Whether a measured value meets a lower bound (None when it was not measured)."""
    return None if value is None or math.isnan(value) else value >= limit


def not_measured(key: str, label: str, unit: str, why: str, target: str = "") -> Figure:
    """A figure this run could not measure, saying why."""
    return Figure(key, label, None, unit, target, None, why)


def _number(value: float | None) -> str:
    if value is None or math.isnan(value):
        return "-"
    if value == int(value) and abs(value) < 1e15:
        return f"{int(value):,}"
    magnitude = abs(value)
    if magnitude >= 1000:
        return f"{value:,.0f}"
    if magnitude >= 10:
        return f"{value:.1f}"
    return f"{value:.3g}" if magnitude < 0.01 else f"{value:.2f}"


def _verdict(met: bool | None) -> str:
    return {True: "met", False: "NOT MET", None: ""}[met]


def format_table(figures: Sequence[Figure]) -> str:
    """A Markdown table: label, value, unit, target, met, note (one row per figure)."""
    head = ("figure", "value", "unit", "target", "met", "note")
    rows = [(f.label, _number(f.value), f.unit, f.target, _verdict(f.met), f.note) for f in figures]
    widths = [max([len(h), *(len(r[i]) for r in rows)]) for i, h in enumerate(head)]
    widths[-1] = len(head[-1])  # the note runs on: no padding to the longest one

    def line(cells: Sequence[str]) -> str:
        out = []
        for i, c in enumerate(cells):
            out.append(c.rjust(widths[i]) if i == 1 else c.ljust(widths[i]))
        return "| " + " | ".join(out) + " |"

    rule = "|" + "|".join(("-" * (w + 1) + ":") if i == 1 else "-" * (w + 2) for i, w in enumerate(widths)) + "|"
    return "\n".join([line(head), rule, *(line(r) for r in rows)])


def to_json(figures: Iterable[Figure]) -> dict[str, dict[str, object]]:
    """{key: {value, unit, target, met, note}}; a NaN value becomes null. Keys must be unique."""
    out: dict[str, dict[str, object]] = {}
    for f in figures:
        if f.key in out:
            raise ValueError(f"two figures with the key {f.key}")
        value = None if f.value is None or math.isnan(f.value) else f.value
        out[f.key] = {"value": value, "unit": f.unit, "target": f.target, "met": f.met, "note": f.note}
    return out


def dumps(figures: Iterable[Figure]) -> str:
    """The JSON text `gaitspec bench --json` prints."""
    return json.dumps(to_json(figures), indent=1)


def module_main(figures: Callable[[bool], list[Figure]], doc: str, argv: list[str] | None = None) -> int:
    """`python -m bench.<module> [--quick]` for a module whose only output is its figures."""
    import argparse

    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    print(format_table(figures(args.quick)))
    return 0
