"""Detection accuracy of each framework on the bundled recordings.

Two views, both over whole records:

* the spec as it is (`accuracy_rows`): its defaults were tuned on one subject per dataset
  (`SPLITS`: gaitpdb GaCo01, GaitPrint young adult) and are reported on the others;
* leave one subject out (`loso_rows`): for each subject of a dataset, parameters tuned on that
  subject alone (bench/tune.py) are tested on the other subjects, per leg; every subject is
  the tuning subject once.

`format_accuracy` and `format_loso` print the Markdown tables that README, docs/evaluation.md
and bench/accuracy.py show.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from gaitspec import ir
from gaitspec.sim.evaluation.evaluate import EVENTS, evaluate, pool_blocks
from gaitspec.sim.traces.trace import Trace
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace

# Published anchors the issue asks us to beat.
ANCHORS = (
    "insole footswitches vs force plates: 17.7 +- 11.7 ms, F1 97.2 %",
    "shank gyroscope: > 98 % of events detected",
)

DATASETS: dict[str, tuple[str, ...]] = {
    "gaitpdb": ("gaitpdb_GaCo01_01.csv", "gaitpdb_GaCo02_01.csv", "gaitpdb_GaCo03_01.csv"),
    "gaitprint": ("gaitprint_healthy_young.csv", "gaitprint_healthy_middle.csv"),
}
FRAMEWORK_DATASET = {"foot_sensors": "gaitpdb", "foot_sensors_2": "gaitpdb", "actuators_velocity": "gaitprint"}


@dataclass(frozen=True)
class Split:
    framework: str
    dataset: str
    tune: str  # the one record thresholds are tuned on
    test: tuple[str, ...]  # records reported with the tuned thresholds

    @property
    def records(self) -> tuple[str, ...]:
        return (self.tune, *self.test)


def split_for(framework: str, tune: str) -> Split:
    """Tune on `tune`, test on the other records of the framework's dataset."""
    dataset = FRAMEWORK_DATASET[framework]
    return Split(framework, dataset, tune, tuple(r for r in DATASETS[dataset] if r != tune))


def loso_splits(framework: str) -> tuple[Split, ...]:
    """Leave one subject out: each record of the dataset is the tuning record once."""
    return tuple(split_for(framework, r) for r in DATASETS[FRAMEWORK_DATASET[framework]])


# The split the spec's defaults were tuned on.
SPLITS = (
    split_for("foot_sensors", "gaitpdb_GaCo01_01.csv"),
    split_for("foot_sensors_2", "gaitpdb_GaCo01_01.csv"),
    split_for("actuators_velocity", "gaitprint_healthy_young.csv"),
)

TraceLoader = Callable[[str], Trace]


def bundled_loader(spec: ir.Spec) -> TraceLoader:
    """Loads bundled records by file name, each once."""
    cache: dict[str, Trace] = {}

    def load(record: str) -> Trace:
        if record not in cache:
            cache[record] = load_trace(spec, bundled_recording(record))
        return cache[record]

    return load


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
                  splits: tuple[Split, ...] = SPLITS, load: TraceLoader | None = None) -> list[Row]:
    """One row per record and framework, plus the pooled test records of each framework."""
    load = load or bundled_loader(spec)
    rows: list[Row] = []
    for split in splits:
        evs: dict[str, dict[str, Any]] = {}
        for rec in split.records:
            evs[rec] = evaluate(spec, load(rec), {**(params or {}), "framework": split.framework})
            rows.append(_row(split, rec, "tune" if rec == split.tune else "test", [evs[rec]]))
        rows.append(_row(split, "test (pooled)", "pooled", [evs[r] for r in split.test]))
    return rows


# ------------------------------------------------------------------ leave one subject out


@dataclass(frozen=True)
class LosoRow:
    framework: str
    tuned_on: str  # record the parameters were tuned on
    tested_on: tuple[str, ...]  # the other records, pooled
    leg: str  # "left" or "right"
    params: dict[str, Any]  # the tuned values
    heel_strike: dict[str, Any]  # event block pooled over the test records
    toe_off: dict[str, Any]


def loso_rows(spec: ir.Spec, tuned: Mapping[str, Mapping[str, Mapping[str, Any]]],
              load: TraceLoader | None = None) -> list[LosoRow]:
    """Per framework, fold and leg: the parameters tuned on one record, tested on the others.

    `tuned[framework][record]` holds the parameters tuned on that record (bench/tune.py).
    """
    load = load or bundled_loader(spec)
    rows: list[LosoRow] = []
    for framework, folds in tuned.items():
        for tune_rec, params in folds.items():
            split = split_for(framework, tune_rec)
            evs = [evaluate(spec, load(r), {**params, "framework": framework}) for r in split.test]
            for leg in ("left", "right"):
                rows.append(LosoRow(framework, tune_rec, split.test, leg, dict(params),
                                    pool_blocks([ev["legs"][leg]["heel_strike"] for ev in evs]),
                                    pool_blocks([ev["legs"][leg]["toe_off"] for ev in evs])))
    return rows


def loso_worst(rows: list[LosoRow]) -> dict[str, dict[str, float]]:
    """Per framework: the lowest F1 and the largest MAE (ms) over folds, legs and both events."""
    out: dict[str, dict[str, float]] = {}
    for r in rows:
        w = out.setdefault(r.framework, {"f1": 1.0, "mae_ms": 0.0})
        for b in (r.heel_strike, r.toe_off):
            w["f1"] = min(w["f1"], float(b["f1"] or 0.0))
            mae = b["error_ms"]["mae"]
            w["mae_ms"] = max(w["mae_ms"], float("inf") if mae is None else float(mae))
    return out


# ------------------------------------------------------------------ text


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f}"


def mean_sd(block: dict[str, Any]) -> str:
    """An event block's signed timing error as 'mean +- SD' (ms), '-' without matches."""
    e = block["error_ms"]
    return "-" if e["mean"] is None else f"{e['mean']:+.1f} +- {e['sd']:.1f}"


def _mae(block: dict[str, Any]) -> str:
    e = block["error_ms"]["mae"]
    return "-" if e is None else f"{e:.1f}"


def _short(record: str) -> str:
    return record.removesuffix(".csv").removesuffix("_01").removeprefix("gaitpdb_").removeprefix("gaitprint_healthy_")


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
                   f"{_pct(ev['f1'])} | {mean_sd(r.heel_strike)} | {mean_sd(r.toe_off)} | {_mae(ev)} | {_pct(r.phase_accuracy)} |")
    out += ["", "Anchors: " + "; ".join(ANCHORS) + "."]
    return "\n".join(out)


def format_loso(rows: list[LosoRow]) -> str:
    """The leave-one-subject-out table as Markdown: per fold and leg, both event kinds."""
    out = [
        "| framework | tuned on | tested on | leg | heel strikes (missed / extra) | HS F1 % | HS error ms | "
        "toe-offs (missed / extra) | TO F1 % | TO error ms | MAE ms |",
        "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        hs, to = r.heel_strike, r.toe_off
        mae = pool_blocks([hs, to])
        out.append(f"| {r.framework} | {_short(r.tuned_on)} | {', '.join(_short(t) for t in r.tested_on)} | {r.leg} | "
                   f"{hs['reference']} ({hs['missed']} / {hs['extra']}) | {_pct(hs['f1'])} | {mean_sd(hs)} | "
                   f"{to['reference']} ({to['missed']} / {to['extra']}) | {_pct(to['f1'])} | {mean_sd(to)} | {_mae(mae)} |")
    worst = loso_worst(rows)
    out.append("")
    out += [f"{fw}: lowest F1 {100 * w['f1']:.1f} %, largest MAE {w['mae_ms']:.1f} ms (over folds, legs, events)"
            for fw, w in worst.items()]
    return "\n".join(out)
