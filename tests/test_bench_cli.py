"""`gaitspec bench --quick --json` gives every key docs/benchmarks.md documents, each with a
number or a note saying why it was not measured, and documents every key it gives. No timing
is asserted: speed is measured by the command, not by tests."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from typing import Any

import pytest

from gaitspec.bench.figures import Figure, format_table, to_json

from .conftest import ROOT


def documented_keys() -> list[str]:
    """The first column of the key tables of docs/benchmarks.md ("## Keys" section)."""
    text = (ROOT / "docs" / "benchmarks.md").read_text(encoding="utf-8")
    section = text.split("\n## Keys\n", 1)[1].split("\n## ", 1)[0]
    keys = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("| `") and cells[0].startswith("`"):
            keys.append(cells[0].strip("`"))
    return keys


@pytest.fixture(scope="module")
def quick_json() -> dict[str, Any]:
    exe = shutil.which("gaitspec")
    assert exe is not None, "the gaitspec command is not installed (pip install -e .)"
    proc = subprocess.run([exe, "bench", "--quick", "--json"], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    data: dict[str, Any] = json.loads(proc.stdout)
    return data


def test_docs_list_each_key_once() -> None:
    keys = documented_keys()
    assert len(keys) >= 30, keys
    assert len(keys) == len(set(keys)), sorted(k for k in keys if keys.count(k) > 1)


def test_quick_json_gives_every_documented_key(quick_json: dict[str, Any]) -> None:
    keys = documented_keys()
    missing = [k for k in keys if k not in quick_json]
    assert not missing, f"documented but not in `gaitspec bench --quick --json`: {missing}"
    undocumented = sorted(set(quick_json) - set(keys))
    assert not undocumented, f"given by `gaitspec bench --quick --json` but not in docs/benchmarks.md: {undocumented}"


def test_each_figure_is_a_number_or_says_why_not(quick_json: dict[str, Any]) -> None:
    for key, fig in quick_json.items():
        assert set(fig) == {"value", "unit", "target", "met", "note"}, key
        value = fig["value"]
        if value is None:
            assert fig["note"].strip(), f"{key}: no value and no note saying why"
            assert fig["met"] is None, key
        else:
            assert isinstance(value, (int, float)) and math.isfinite(value), (key, value)
        if fig["met"] is not None:
            assert fig["target"], f"{key}: met/not met without a target"


def test_quick_run_measures_the_core_figures(quick_json: dict[str, Any]) -> None:
    """--quick skips the slow parts, not the figures CI compares: these carry numbers."""
    for key in ("timings.generate_compile_s", "throughput.c_batch.float32.ticks_per_s",
                "throughput.python_model.float64.ticks_per_s", "throughput.peer.transitions.model_speedup"):
        assert isinstance(quick_json[key]["value"], (int, float)), (key, quick_json[key])
    # every target the issue sets is printed beside its figure
    for key in ("timings.generate_compile_s", "throughput.c_batch.float32.ticks_per_s",
                "throughput.python_model.float64.ticks_per_s", "throughput.peer.transitions.model_speedup"):
        assert quick_json[key]["target"], key


def test_python_m_bench_runs_from_a_checkout() -> None:
    proc = subprocess.run([sys.executable, "-m", "bench", "--help"], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert proc.returncode == 0 and "--quick" in proc.stdout, proc.stderr


def test_table_and_json_of_figures() -> None:
    figs = [Figure("a.x", "measured", 2.5e7, "ticks/s", ">= 20 M", True),
            Figure("a.y", "missed", 368.6, "instr", "<= 250", False, "the fault path computes tau_exo"),
            Figure("a.z", "skipped", None, "s", note="skipped in --quick")]
    table = format_table(figs)
    assert "| missed " in table and "NOT MET" in table and "25,000,000" in table and "skipped in --quick" in table
    data = to_json(figs)
    assert data["a.z"] == {"value": None, "unit": "s", "target": "", "met": None, "note": "skipped in --quick"}
    assert data["a.y"]["met"] is False
    with pytest.raises(ValueError, match=r"two figures with the key a\.x"):
        to_json([*figs, figs[0]])
