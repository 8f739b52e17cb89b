"""Detection accuracy of the three frameworks on the bundled recordings.

    python bench/accuracy.py [--spec SPEC] [--set NAME=VALUE ...] [--json]

Runs the spec (its defaults, with any --set overrides) on every bundled recording with each
framework and prints the Markdown table: per record, whether it is the subject the thresholds
were tuned on (bench/tune.py) or a test subject, the events detected, extra detections, F1,
heel-strike and toe-off timing error (detected minus reference, ms), MAE and the per-tick
phase accuracy; then the pooled test subjects. Matching rules: docs/evaluation.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict

from gaitspec.frontend import load_spec, parse_overrides
from gaitspec.sim.evaluation.accuracy import accuracy_rows, format_accuracy
from gaitspec.specs import bundled


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default=str(bundled("carry_assist.yaml")))
    ap.add_argument("--set", action="append", metavar="NAME=VALUE", default=[])
    ap.add_argument("--json", action="store_true", help="print the rows as JSON instead")
    args = ap.parse_args()
    t0 = time.perf_counter()
    spec = load_spec(args.spec, parse_overrides(args.set))
    rows = accuracy_rows(spec)
    if args.json:
        print(json.dumps([asdict(r) for r in rows], indent=1))
    else:
        print(format_accuracy(rows))
        print(f"\n({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
