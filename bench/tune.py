"""Tune the detection thresholds of each framework, leaving one subject out.

For every framework and every subject of its dataset (gaitpdb: 3 subjects; GaitPrint: 2), the
thresholds are tuned on that ONE subject and tested on the others; every subject is the tuning
subject once. Tuning is a coordinate descent over a grid per parameter, starting from the
spec's defaults: each round tries every grid value of one parameter with the others fixed and
keeps the best. The cost is the pooled mean absolute timing error (ms) plus 10 ms for every
missed or extra event, so detection comes first and timing second. Of a numeric parameter, the
values within PLATEAU_MS of the best cost form a plateau, and the middle of the plateau's run
around the best value is kept, not its edge: an edge value is one grid step from failing on the
next subject. The test subjects are only evaluated, never tuned on.

    python bench/tune.py [--spec SPEC] [--framework NAME ...] [--rounds N] [--out JSON]

Prints the tuned values and the leave-one-subject-out table (per fold and leg, heel strike and
toe-off F1 and timing error), and writes the tuned values to JSON (default
bench/loso_tuned.json, which bench/accuracy.py reads).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from gaitspec import ir
from gaitspec.frontend import load_spec
from gaitspec.sim.evaluation.accuracy import bundled_loader, format_loso, loso_rows, loso_splits
from gaitspec.sim.evaluation.evaluate import evaluate
from gaitspec.specs import bundled

HERE = Path(__file__).resolve().parent
TUNED_JSON = HERE / "loso_tuned.json"

DEBOUNCE = [0, 20, 40, 60, 80, 100, 120, 150, 200]
FRACTIONS = [0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]
GRIDS: dict[str, dict[str, list[Any]]] = {
    "foot_sensors": {
        "fsr_on": list(range(20, 201, 10)),
        "fsr_off": list(range(10, 201, 10)),
        "debounce_ms": DEBOUNCE,
    },
    "foot_sensors_2": {  # fractions of the foot's mean load; newtons for a spec with absolute thresholds
        "fsr2_on": FRACTIONS,
        "fsr2_off": FRACTIONS,
        "debounce_ms": DEBOUNCE,
    },
    "actuators_velocity": {
        "stance_cross": ["upward", "downward"],
        "hip_lp_ms": [0, 5, 10, 15, 20, 30, 40, 60],
        "peak_min": list(range(0, 201, 10)),
        "debounce_ms": list(range(0, 301, 20)),
    },
}
NEWTON_GRID = list(range(10, 151, 10))
MISS_COST_MS = 10.0
PLATEAU_MS = 0.5


def grid_for(spec: ir.Spec, framework: str, name: str) -> list[Any]:
    """The grid of one parameter; a threshold the spec gives in newtons gets a grid in newtons."""
    p = next(q for q in spec.params if q.name == name)
    if framework == "foot_sensors_2" and p.unit == (("N", 1),):
        return NEWTON_GRID
    return GRIDS[framework][name]


def cost(ev: dict[str, Any]) -> float:
    o = ev["overall"]
    mae = o["error_ms"]["mae"]
    return float((1e3 if mae is None else float(mae)) + MISS_COST_MS * (o["missed"] + o["extra"]))


def plateau_centre(costs: np.ndarray) -> int:
    """Index of the middle of the contiguous run of near-best costs around the best one."""
    best = int(np.argmin(costs))
    good = costs <= costs[best] + PLATEAU_MS
    lo = hi = best
    while lo > 0 and good[lo - 1]:
        lo -= 1
    while hi < len(costs) - 1 and good[hi + 1]:
        hi += 1
    return (lo + hi) // 2


def tune(spec: ir.Spec, framework: str, trace: Any, defaults: dict[str, Any], rounds: int) -> tuple[dict[str, Any], float]:
    """Coordinate descent on one trace; returns the tuned values and their cost."""
    names = list(GRIDS[framework])
    best = {k: defaults[k] for k in names}
    best_cost = float("inf")
    for _ in range(rounds):
        changed = False
        for name in names:
            grid = grid_for(spec, framework, name)
            costs = np.array([cost(evaluate(spec, trace, {"framework": framework, **best, name: v})) for v in grid])
            k = int(np.argmin(costs)) if isinstance(grid[0], str) else plateau_centre(costs)
            if grid[k] != best[name]:
                changed = True
            best[name], best_cost = grid[k], float(costs[k])
        if not changed:
            break
    return best, best_cost


def write_tuned(path: Path, spec: ir.Spec, tuned: dict[str, dict[str, dict[str, Any]]]) -> None:
    """Write the tuned values; frameworks not tuned this time keep theirs if the spec is the same."""
    kept: dict[str, Any] = {}
    if path.exists():
        old = json.loads(path.read_text(encoding="utf-8"))
        if old.get("spec_hash") == spec.source_hash:
            kept = old.get("tuned", {})
    merged = {fw: tuned.get(fw, kept.get(fw)) for fw in GRIDS if fw in tuned or fw in kept}
    path.write_text(json.dumps({"spec": spec.name, "spec_hash": spec.source_hash, "tuned": merged}, indent=1) + "\n",
                    encoding="utf-8")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default=str(bundled("carry_assist.yaml")))
    ap.add_argument("--framework", action="append", choices=list(GRIDS))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", default=str(TUNED_JSON), help="where to write the tuned values (JSON)")
    args = ap.parse_args()
    spec = load_spec(args.spec)
    load = bundled_loader(spec)
    defaults = {p.name: (p.members[int(p.default)] if p.members else p.default) for p in spec.params}
    tuned: dict[str, dict[str, dict[str, Any]]] = {}
    for framework in GRIDS:
        if args.framework and framework not in args.framework:
            continue
        for split in loso_splits(framework):
            t0 = time.perf_counter()
            best, best_cost = tune(spec, framework, load(split.tune), defaults, args.rounds)
            tuned.setdefault(framework, {})[split.tune] = best
            print(f"{framework}: tuned on {split.tune}: {best} (cost {best_cost:.2f}, {time.perf_counter() - t0:.0f} s)",
                  file=sys.stderr, flush=True)
    write_tuned(Path(args.out), spec, tuned)
    print(format_loso(loso_rows(spec, tuned, load)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
