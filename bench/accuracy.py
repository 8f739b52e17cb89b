"""Detection accuracy of the three frameworks on the bundled recordings (whole records).

    python -m bench.accuracy [--spec SPEC] [--set NAME=VALUE ...] [--tuned JSON] [--json]

Prints three Markdown tables (matching rules: docs/evaluation.md):

1. the spec (its defaults, with any --set overrides) on every record, with each framework:
   whether the record is the subject the defaults were tuned on or a test subject, events
   detected, extra detections, F1, heel-strike and toe-off timing error (detected minus
   reference, ms), MAE and per-tick phase accuracy; then the pooled test subjects;
2. leave one subject out: the values bench/tune.py tuned on each subject (read from --tuned,
   default bench/loso_tuned.json), tested on the other subjects, per leg;
3. the foot-sensor frameworks on perturbed insoles (forces scaled, one sensor weakened).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

from gaitspec.frontend import load_spec, parse_overrides
from gaitspec.sim.evaluation.accuracy import (
    SPLITS,
    accuracy_rows,
    bundled_loader,
    format_accuracy,
    format_loso,
    loso_rows,
)
from gaitspec.sim.evaluation.robustness import format_robustness, robustness_rows
from gaitspec.specs import bundled

from .figures import Figure, not_measured

TUNED_JSON = Path(__file__).resolve().parent / "loso_tuned.json"


def figures(quick: bool) -> list[Figure]:
    """F1, events detected and timing MAE of each framework on its pooled test records (the
    spec's defaults, tuned on one subject per dataset; docs/evaluation.md)."""
    spec = load_spec(bundled("carry_assist.yaml"))
    splits = () if quick else SPLITS
    rows = accuracy_rows(spec, splits=splits, load=bundled_loader(spec)) if splits else []
    pooled = {r.framework: r for r in rows if r.role == "pooled"}
    out: list[Figure] = []
    for split in SPLITS:
        fw, key = split.framework, f"accuracy.{split.framework}"
        what = f"{fw} on {', '.join(t.removesuffix('.csv').removesuffix('_01') for t in split.test)}"
        row = pooled.get(fw)
        if row is None:
            why = "skipped in --quick (the Python model over whole records takes seconds)"
            out += [not_measured(f"{key}.f1", f"F1, {what}", "%", why),
                    not_measured(f"{key}.detected", f"events detected, {what}", "events", why),
                    not_measured(f"{key}.mae_ms", f"event timing MAE, {what}", "ms", why)]
            continue
        ev = row.events
        f1 = None if ev["f1"] is None else 100.0 * float(ev["f1"])
        out += [Figure(f"{key}.f1", f"F1, {what}", f1, "%", note=f"{ev['extra']} extra detections"),
                Figure(f"{key}.detected", f"events detected, {what}", float(ev["detected"]), "events",
                       note=f"of {ev['reference']} in the reference contact"),
                Figure(f"{key}.mae_ms", f"event timing MAE, {what}", ev["error_ms"]["mae"], "ms",
                       note="heel strike and toe-off, detected minus reference")]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default=str(bundled("carry_assist.yaml")))
    ap.add_argument("--set", action="append", metavar="NAME=VALUE", default=[])
    ap.add_argument("--tuned", default=str(TUNED_JSON), help="tuned values per fold, written by bench/tune.py")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON instead")
    args = ap.parse_args()
    t0 = time.perf_counter()
    spec = load_spec(args.spec, parse_overrides(args.set))
    load = bundled_loader(spec)
    rows = accuracy_rows(spec, load=load)
    tuned_path = Path(args.tuned)
    tuned_file = json.loads(tuned_path.read_text(encoding="utf-8")) if tuned_path.exists() else {"tuned": {}}
    loso = loso_rows(spec, tuned_file["tuned"], load)
    robust = robustness_rows(spec, load=load)
    if args.json:
        print(json.dumps({"spec": [asdict(r) for r in rows], "loso": [asdict(r) for r in loso],
                          "robustness": [asdict(r) for r in robust]}, indent=1))
        return 0
    print("### The spec's defaults on every record\n")
    print(format_accuracy(rows))
    print("\n### Leave one subject out (values tuned by bench/tune.py on one subject, tested on the others)\n")
    if not tuned_path.exists():
        print(f"no {tuned_path}: run bench/tune.py to tune each subject\n")
    elif tuned_file.get("spec_hash") != load_spec(args.spec).source_hash:
        print(f"note: {tuned_path} was tuned on another version of the spec: run bench/tune.py to refresh it\n")
    print(format_loso(loso))
    print("\n### Foot sensors on perturbed insoles (all three gaitpdb records, the spec's defaults)\n")
    print(format_robustness(robust))
    print(f"\n({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
