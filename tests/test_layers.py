"""The layers are one way: the import contract (.importlinter, checked by .ci/import-contract)
holds, and it breaks on a back-edge, even one hidden inside a function."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from .conftest import ROOT

CONTRACT = ROOT / ".ci" / "import-contract"


def _check(root: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(CONTRACT), str(root)], capture_output=True, text=True, timeout=300)


def test_the_import_contract_holds() -> None:
    proc = _check(ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "2 kept, 0 broken" in proc.stdout


def test_ci_checks_the_contract_before_the_tests() -> None:
    steps = [line for line in (ROOT / ".ci" / "run").read_text().splitlines() if line and not line.startswith("#")]
    order = ["./setup.sh", "ruff check .", ".ci/typecheck", ".ci/import-contract", "python3 -m pytest"]
    assert [s for s in steps if s in order] == order


def _copy(tmp: Path) -> Path:
    """The package's sources (no data) and the contract, as another checkout."""
    skip = shutil.ignore_patterns("__pycache__", "data", "*.csv", "*.png")
    for folder in ("codegen", "python_sim", "spec", "bench"):
        shutil.copytree(ROOT / folder, tmp / folder, ignore=skip)
    shutil.copy(ROOT / ".importlinter", tmp / ".importlinter")
    return tmp


# A function-level import appended to a module of the copy, and the edge the report must name.
SEEDED = {
    # the verifier running the simulator itself instead of being handed a runner
    "verify imports sim": ("codegen/verify/replay.py", "gaitspec.sim.traces.runner",
                           "gaitspec.verify.replay -> gaitspec.sim.traces.runner"),
    # the IR reaching up to the command line
    "ir imports cli": ("codegen/ir.py", "gaitspec.cli", "gaitspec.ir -> gaitspec.cli"),
    # the variant study calling its report again (the old circle)
    "study imports report": ("python_sim/variants/study.py", "gaitspec.sim.variants.report",
                             "gaitspec.sim.variants.study -> gaitspec.sim.variants.report"),
}


def test_the_copy_is_clean(tmp_path: Path) -> None:
    proc = _check(_copy(tmp_path))
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.parametrize("case", sorted(SEEDED))
def test_a_back_edge_inside_a_function_breaks_the_contract(case: str, tmp_path: Path) -> None:
    path, target, edge = SEEDED[case]
    root = _copy(tmp_path)
    module = root / path
    module.write_text(module.read_text() + f"\n\ndef _seeded() -> object:\n    import {target}\n\n    return {target}\n")
    proc = _check(root)
    assert proc.returncode != 0, proc.stdout
    assert "BROKEN" in proc.stdout and edge in proc.stdout, proc.stdout
