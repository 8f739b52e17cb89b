"""The command line, end to end, on the default spec and the bundled recordings."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest

from gaitspec.cli import main

from .conftest import DEFAULT_SPEC, ROOT

DATA = ROOT / "python_sim" / "data"


def test_validate_reports_what_the_spec_declares(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(DEFAULT_SPEC)]) == 0
    out = capsys.readouterr().out
    assert "ok: carry_assist" in out and "3 machines" in out and "100 Hz float32" in out


def test_generate_writes_the_python_model(tmp_path: Path) -> None:
    assert main(["generate", str(DEFAULT_SPEC), "-o", str(tmp_path)]) == 0
    model = (tmp_path / "carry_assist.py").read_text()
    assert "def step(" in model and "SPEC_HASH" in model


def test_generate_with_set_changes_the_default(tmp_path: Path) -> None:
    assert main(["generate", str(DEFAULT_SPEC), "-o", str(tmp_path), "--set", "k_myo=20"]) == 0
    assert "self.k_myo = R(20.0)" in (tmp_path / "carry_assist.py").read_text()


def test_simulate_writes_states_and_outputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run.csv"
    status = main(["simulate", str(DEFAULT_SPEC), "--trace", str(DATA / "gaitprint_healthy_middle.csv"),
                   "--set", "framework=actuators_velocity", "-o", str(out)])
    assert status == 0
    text = capsys.readouterr().out
    assert "3000 ticks at 100 Hz" in text
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 3000
    assert set(rows[0]) == {"time_s", "leg_l", "leg_r", "gait", "k_l", "k_r", "tau_l", "tau_r"}
    assert {r["gait"] for r in rows} >= {"double_stance", "single_stance_l", "single_stance_r"}


def test_simulate_without_needed_inputs_is_a_fault_not_a_crash(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # hip data read by the foot-sensors framework: the insoles are absent, so the controller
    # faults (zero torque) on every tick
    out = tmp_path / "run.csv"
    assert main(["simulate", str(DEFAULT_SPEC), "--trace", str(DATA / "gaitprint_healthy_middle.csv"), "-o", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    assert {r["gait"] for r in rows} == {"fault"} and {r["tau_l"] for r in rows} == {"0.0"}


def test_demo_runs_on_the_bundled_recordings(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "gaitspec.cli", "demo", "-o", str(tmp_path), "--no-report"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    for name in ("gaitpdb_GaCo01_01", "gaitpdb_GaCo03_01", "gaitprint_healthy_young", "gaitprint_healthy_middle"):
        assert name in proc.stdout
    assert "actuators velocity" in proc.stdout and "2 FSRs per foot" in proc.stdout


def test_simulate_with_the_c_backend_matches_python(tmp_path: Path) -> None:
    rec = str(DATA / "gaitpdb_GaCo01_01.csv")
    assert main(["simulate", str(DEFAULT_SPEC), "--trace", rec, "-o", str(tmp_path / "py.csv")]) == 0
    assert main(["simulate", str(DEFAULT_SPEC), "--trace", rec, "--backend", "c", "-o", str(tmp_path / "c.csv")]) == 0
    assert (tmp_path / "py.csv").read_text() == (tmp_path / "c.csv").read_text()


def test_evaluate_json_has_the_documented_shape(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    assert main(["evaluate", str(DEFAULT_SPEC), "--trace", str(DATA / "gaitprint_healthy_young.csv"),
                 "--set", "framework=actuators_velocity", "--json"]) == 0
    ev = json.loads(capsys.readouterr().out)
    assert ev["framework"] == "actuators_velocity"
    for leg in ("left", "right"):
        for event in ("heel_strike", "toe_off"):
            block = ev["legs"][leg][event]
            assert {"reference", "detected", "missed", "extra", "error_ms"} <= set(block)
            assert {"mean", "sd", "p95", "mae"} <= set(block["error_ms"])
        assert 0.0 <= ev["legs"][leg]["phase_accuracy"] <= 1.0


def test_compare_variants_writes_report_and_plots(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "v"
    assert main(["compare-variants", str(DEFAULT_SPEC), "--trace", str(DATA / "gaitpdb_GaCo03_01.csv"), "-o", str(out)]) == 0
    assert "| instant |" in capsys.readouterr().out
    assert (out / "report.md").exists() and len(list(out.glob("*.png"))) >= 2


def test_diagram_and_verify_keep_status_2_for_a_bad_spec(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("gaitspec: 1\nname: b\nrate_hz: 100\nmachines: {m: {initial: z, states: [a]}}\n")
    for cmd in (["verify", str(bad)], ["diagram", str(bad)], ["generate", str(bad), "-o", str(tmp_path)],
                ["evaluate", str(bad), "--trace", "x.csv"], ["compare-variants", str(bad), "--trace", "x.csv"]):
        assert main(cmd) == 2, cmd
        err = capsys.readouterr().err
        assert f"{bad}:4:" in err and "Traceback" not in err


def test_diagram_dot_to_file(tmp_path: Path) -> None:
    out = tmp_path / "m.dot"
    assert main(["diagram", str(DEFAULT_SPEC), "--format", "dot", "-o", str(out)]) == 0
    assert out.read_text().startswith("digraph")
