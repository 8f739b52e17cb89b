"""A libFuzzer campaign over the C targets (tests/fuzz/targets/), for long runs by hand:

    python -m tests.fuzz.campaign [--seconds S] [--target NAME ...] [--jobs J] [--keep-corpus DIR]
                                  [--cflags FLAGS]

Prints one row per target (seconds, executions, executions/s, final corpus size, line and
branch coverage of the files it is about, findings), then the coverage per source file and
each finding's reproducer and report. Exit status 1 when there is a finding. --keep-corpus DIR
copies each final corpus to DIR/<target>/ (to seed the next campaign, or to grow the committed
seeds by hand with a minimised selection: never the whole corpus). --cflags adds compiler flags
to every target (e.g. --cflags=-DNDEBUG).
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
import tempfile
from pathlib import Path

from .libfuzzer import FuzzSetupError, campaign, discover, format_files, format_table


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.fuzz.campaign", description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=int, default=600, help="fuzzing time per target (default 600)")
    ap.add_argument("--target", action="append", default=[], metavar="NAME", help="only this target (repeatable)")
    ap.add_argument("--jobs", type=int, default=2, help="targets run at once (default 2)")
    ap.add_argument("--keep-corpus", type=Path, metavar="DIR", help="copy each final corpus to DIR/<target>/")
    ap.add_argument("--cflags", default="", metavar="FLAGS", help="extra compiler flags for every target")
    args = ap.parse_args(argv)
    if args.seconds < 1 or args.jobs < 1:
        ap.error("--seconds and --jobs must be at least 1")
    try:
        targets = [dataclasses.replace(t, cflags=(*t.cflags, *shlex.split(args.cflags))) for t in discover(args.target)]
        with tempfile.TemporaryDirectory(prefix="gs-fuzz-") as tmp:
            results, _ = campaign(targets, args.seconds, Path(tmp), args.jobs, args.keep_corpus)
            findings = [(r.target.name, f) for r in results for f in r.run.findings]
            print(format_table(results))
            print()
            print(format_files(results))
            keep = args.keep_corpus or (Path(tempfile.mkdtemp(prefix="gs-fuzz-findings-")) if findings else None)
            for name, f in findings:
                saved = None
                if f.reproducer and keep:
                    saved = keep / f"{name}-{f.reproducer.name}"
                    saved.parent.mkdir(parents=True, exist_ok=True)
                    saved.write_bytes(f.data)
                print(f"\n{name}: {f.describe()}" + (f"\nreproducer saved as {saved}" if saved else ""))
    except FuzzSetupError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
