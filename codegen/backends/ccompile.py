"""Running a C build's compile commands: one process per source, in parallel, failing on the
first command that fails. Shared by the runtime build and the cffi bridge."""

from __future__ import annotations

import os
import shlex
import subprocess
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor


def run_compile_jobs(jobs: Sequence[Sequence[str]]) -> None:
    """Run every command (compile steps, independent of each other) on all cores; a failing one
    is a defect of gaitspec's generated or bundled C, so it raises RuntimeError with its stderr."""
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
        results = list(pool.map(lambda cmd: subprocess.run(list(cmd), capture_output=True, text=True), jobs))
    for cmd, res in zip(jobs, results, strict=True):
        if res.returncode != 0:
            raise RuntimeError(f"C build failed: {shlex.join(cmd)}\n{res.stderr}")
