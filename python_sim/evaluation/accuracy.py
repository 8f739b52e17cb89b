"""Detection accuracy of each framework on the bundled recordings, tune / test split.

Thresholds are tuned on one subject per dataset (bench/tune.py) and reported on the others;
`accuracy_rows` evaluates a spec on every record of the split, `format_accuracy` prints the
table that README and bench/accuracy.py show.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from gaitspec import ir
from gaitspec.sim.evaluation.evaluate import EVENTS, evaluate, pool_blocks
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace

# Published anchors the issue asks us to beat.
ANCHORS = (
    "insole footswitches vs force plates: 17.7 +- 11.7 ms, F1 97.2 %",
    "shank gyroscope: > 98 % of events detected",
)


@dataclass(frozen=True)
class Split:
    framework: str
    dataset: str
    tune: str  # the one record thresholds are tuned on
    test: tuple[str, ...]  # records reported with the tuned thresholds

    @property
    def records(self) -> tuple[str, ...]:
        return (self.tune, *self.test)


_GAITPDB = ("gaitpdb_GaCo01_01.csv", ("gaitpdb_GaCo02_01.csv", "gaitpdb_GaCo03_01.csv"))
_GAITPRINT = ("gaitprint_healthy_young.csv", ("gaitprint_healthy_middle.csv",))
SPLITS = (
    Split("foot_sensors", "gaitpdb", *_GAITPDB),
    Split("foot_sensors_2", "gaitpdb", *_GAITPDB),
    Split("actuators_velocity", "gaitprint", *_GAITPRINT),
)



@dataclass(frozen=True)
class Row:
    framework: str
    record: str  # file name, or "test (pooled)"
    role: str  # "tune", "test" or "pooled"
    events: dict[str, Any]  # pooled block over legs: counts, recall, f1, error_ms
    heel_strike: dict[str, Any]  # pooled over legs
    toe_off: dict[str, Any]
    phase_accuracy: float | None


def _row(split: Split, record: str, role: str, evs: list[dict[str, Any]]) -> Row:
    legs = [ev["legs"][s] for ev in evs for s in ("left", "right")]
    acc = [leg["phase_accuracy"] for leg in legs if leg["phase_accuracy"] is not None]
    return Row(
        split.framework, record, role,
        pool_blocks([leg[k] for leg in legs for k, _ in EVENTS]),
        pool_blocks([leg["heel_strike"] for leg in legs]),
        pool_blocks([leg["toe_off"] for leg in legs]),
        round(sum(acc) / len(acc), 4) if acc else None,
    )


def accuracy_rows(spec: ir.Spec, params: dict[str, Any] | None = None,
                  splits: tuple[Split, ...] = SPLITS) -> list[Row]:
    """One row per record and framework, plus the pooled test records of each framework."""
    rows: list[Row] = []
    traces: dict[str, Any] = {}
    for split in splits:
        evs: dict[str, dict[str, Any]] = {}
        for rec in split.records:
            if rec not in traces:
                traces[rec] = load_trace(spec, bundled_recording(rec))
            evs[rec] = evaluate(spec, traces[rec], {**(params or {}), "framework": split.framework})
            rows.append(_row(split, rec, "tune" if rec == split.tune else "test", [evs[rec]]))
        rows.append(_row(split, "test (pooled)", "pooled", [evs[r] for r in split.test]))
    return rows


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f}"


def _pm(block: dict[str, Any]) -> str:
    e = block["error_ms"]
    return "-" if e["mean"] is None else f"{e['mean']:+.1f} +- {e['sd']:.1f}"


def _mae(block: dict[str, Any]) -> str:
    e = block["error_ms"]["mae"]
    return "-" if e is None else f"{e:.1f}"


def format_accuracy(rows: list[Row]) -> str:
    """The accuracy table as Markdown (errors: detected minus reference, ms)."""
    out = [
        "| framework | record | role | events | detected % | extra | F1 % | heel strike ms (mean +- SD) | toe-off ms (mean +- SD) | MAE ms | phase acc. % |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        ev = r.events
        name = r.record.removesuffix(".csv")
        if r.role == "pooled":
            name = f"**{name}**"
        out.append(f"| {r.framework} | {name} | {r.role} | {ev['reference']} | {_pct(ev['recall'])} | {ev['extra']} | "
                   f"{_pct(ev['f1'])} | {_pm(r.heel_strike)} | {_pm(r.toe_off)} | {_mae(ev)} | {_pct(r.phase_accuracy)} |")
    out += ["", "Anchors: " + "; ".join(ANCHORS) + "."]
    return "\n".join(out)
