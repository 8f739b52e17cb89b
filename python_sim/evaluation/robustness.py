"""Foot-sensor detection under perturbed insoles: beyond the three recorded subjects.

Each perturbation changes the insole forces of a recorded trace as another wearer or insole
would: all forces scaled (a lighter or heavier person, a softer or stiffer insole), or one
sensor weakened (a foot that loads it less: a heel off the sensor's centre, a lateral
roll-over). The reference contact stays that of the record: it is the same walk, and a total
force threshold at a fixed share of the force span (the gaitpdb reference) moves with a
uniform scale.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from gaitspec import ir
from gaitspec.sim.evaluation.accuracy import DATASETS, TraceLoader, bundled_loader, mean_sd
from gaitspec.sim.evaluation.evaluate import EVENTS, evaluate, pool_blocks
from gaitspec.sim.traces.trace import Trace

FEET = ("fsr_l", "fsr_r")


def scaled(factor: float, sensor: int | None = None) -> Callable[[Trace], Trace]:
    """Insole forces times `factor`: every sensor, or only `sensor` (0-based) of each foot."""

    def apply(trace: Trace) -> Trace:
        values = dict(trace.values)
        for foot in FEET:
            v = np.array(values[foot], dtype=np.float64)
            if sensor is None:
                v *= factor
            else:
                v[:, sensor] *= factor
            values[foot] = v
        return replace(trace, values=values)

    return apply


@dataclass(frozen=True)
class Perturbation:
    name: str
    apply: Callable[[Trace], Trace]


PERTURBATIONS = (
    Perturbation("as recorded", lambda t: t),
    Perturbation("all forces x0.5", scaled(0.5)),
    Perturbation("all forces x2", scaled(2.0)),
    Perturbation("heel sensor (1) x0.3", scaled(0.3, 0)),
    Perturbation("metatarsal sensor (7) x0.3", scaled(0.3, 6)),
)


@dataclass(frozen=True)
class RobustnessRow:
    framework: str
    perturbation: str
    worst_f1: float  # lowest F1 over records, legs and both events
    events: dict[str, Any]  # pooled block over records, legs and events
    heel_strike: dict[str, Any]
    toe_off: dict[str, Any]


def robustness_rows(spec: ir.Spec, frameworks: tuple[str, ...] = ("foot_sensors", "foot_sensors_2"),
                    params: dict[str, Any] | None = None, records: tuple[str, ...] = DATASETS["gaitpdb"],
                    perturbations: tuple[Perturbation, ...] = PERTURBATIONS,
                    load: TraceLoader | None = None) -> list[RobustnessRow]:
    """Each framework under each perturbation, on every gaitpdb record."""
    load = load or bundled_loader(spec)
    rows: list[RobustnessRow] = []
    for framework in frameworks:
        for p in perturbations:
            legs = [ev["legs"][s] for ev in (evaluate(spec, p.apply(load(r)), {**(params or {}), "framework": framework})
                                            for r in records) for s in ("left", "right")]
            blocks = [leg[k] for leg in legs for k, _ in EVENTS]
            rows.append(RobustnessRow(framework, p.name, min(float(b["f1"] or 0.0) for b in blocks), pool_blocks(blocks),
                                      pool_blocks([leg["heel_strike"] for leg in legs]),
                                      pool_blocks([leg["toe_off"] for leg in legs])))
    return rows


def format_robustness(rows: list[RobustnessRow]) -> str:
    out = [
        "| framework | insoles | events | missed | extra | F1 % | lowest F1 % (record, leg, event) | "
        "heel strike ms (mean +- SD) | toe-off ms (mean +- SD) | MAE ms |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        e = r.events
        mae = e["error_ms"]["mae"]
        out.append(f"| {r.framework} | {r.perturbation} | {e['reference']} | {e['missed']} | {e['extra']} | "
                   f"{100 * (e['f1'] or 0.0):.1f} | {100 * r.worst_f1:.1f} | {mean_sd(r.heel_strike)} | {mean_sd(r.toe_off)} | "
                   f"{'-' if mae is None else f'{mae:.1f}'} |")
    return "\n".join(out)
