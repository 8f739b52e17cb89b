"""Tune the detection thresholds of each framework on ONE subject per dataset.

Coordinate descent over a grid per parameter, starting from the spec's defaults: each round
tries every grid value of one parameter with the others fixed and keeps the best. The cost is
the pooled mean absolute timing error (ms) plus 10 ms for every missed or extra event, so
detection comes first and timing second. Of a numeric parameter, the values within
PLATEAU_MS of the best cost form a plateau, and the middle of the plateau's run around the best
value is kept, not its edge: an edge value is one grid step from failing on the next subject,
and a debounce or a peak height in the middle of its plateau keeps margin against chatter.
The test subjects are only evaluated, never tuned on.

    python bench/tune.py [--spec SPEC] [--framework NAME ...] [--rounds N]

Prints the tuned values and the accuracy table (tune subject, test subjects) with them.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import numpy as np

from gaitspec.frontend import load_spec
from gaitspec.sim.evaluation.accuracy import SPLITS, accuracy_rows, format_accuracy
from gaitspec.sim.evaluation.evaluate import evaluate
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace
from gaitspec.specs import bundled

GRIDS: dict[str, dict[str, list[Any]]] = {
    "foot_sensors": {
        "fsr_on": list(range(20, 201, 10)),
        "fsr_off": list(range(10, 201, 10)),
        "debounce_ms": [0, 20, 40, 60, 80, 100, 120, 150, 200],
    },
    "foot_sensors_2": {
        "fsr2_on": list(range(5, 151, 5)),
        "fsr2_off": list(range(5, 151, 5)),
        "debounce_ms": [0, 20, 40, 60, 80, 100, 120, 150, 200],
    },
    "actuators_velocity": {
        "stance_cross": ["upward", "downward"],
        "hip_lp_ms": [0, 5, 10, 15, 20, 30, 40, 60],
        "peak_min": list(range(0, 201, 10)),
        "debounce_ms": list(range(0, 301, 20)),
    },
}
MISS_COST_MS = 10.0
PLATEAU_MS = 0.5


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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default=str(bundled("carry_assist.yaml")))
    ap.add_argument("--framework", action="append", choices=list(GRIDS))
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    spec = load_spec(args.spec)
    defaults = {p.name: (p.members[int(p.default)] if p.members else p.default) for p in spec.params}
    tuned_all: dict[str, dict[str, Any]] = {}
    for split in SPLITS:
        fw = split.framework
        if args.framework and fw not in args.framework:
            continue
        t0 = time.perf_counter()
        trace = load_trace(spec, bundled_recording(split.tune))
        best = {k: defaults[k] for k in GRIDS[fw]}
        best_cost = float("inf")
        for _ in range(args.rounds):
            changed = False
            for name, grid in GRIDS[fw].items():
                costs = np.array([cost(evaluate(spec, trace, {"framework": fw, **best, name: v})) for v in grid])
                k = int(np.argmin(costs)) if isinstance(grid[0], str) else plateau_centre(costs)
                if grid[k] != best[name]:
                    changed = True
                best[name], best_cost = grid[k], float(costs[k])
            if not changed:
                break
        tuned_all[fw] = best
        print(f"{fw}: tuned on {split.tune}: {best} (cost {best_cost:.2f}, {time.perf_counter() - t0:.0f} s)",
              file=sys.stderr)
    for fw, best in tuned_all.items():
        split = next(s for s in SPLITS if s.framework == fw)
        print(f"\n## {fw} ({', '.join(f'{k}={v}' for k, v in best.items())})\n")
        print(format_accuracy(accuracy_rows(spec, {**best}, (split,))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
