"""The command line, end to end, on the default spec and the bundled recordings."""

from __future__ import annotations

import argparse
import csv
import re
import subprocess
import sys
from pathlib import Path

import pytest

from gaitspec.cli import build_parser, main

from .conftest import DEFAULT_SPEC, ROOT

DATA = ROOT / "python_sim" / "data"


def test_validate_reports_what_the_spec_declares(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(DEFAULT_SPEC)]) == 0
    out = capsys.readouterr().out
    assert "ok: carry_assist" in out and "5 machines" in out and "100 Hz float32" in out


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
    rows = list(csv.DictReader(out.open()))
    assert f"{len(rows)} ticks at 100 Hz" in text and len(rows) >= 3000  # 30 s or more of walking
    assert set(rows[0]) == {"time_s", "src_l", "src_r", "leg_l", "leg_r", "gait", "k_l", "k_r", "tau_l", "tau_r",
                            "source_l", "source_r"}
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
    assert "sensor fallback (framework auto)" in proc.stdout and (tmp_path / "fallback.png").stat().st_size > 0
    # The README's count of the ticks the demo checks the C on: the records and the fallback runs.
    readme = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    m = re.search(r"the demo runs the compiled C and the Python model over ([0-9,]+) ticks \(the whole records\), "
                  r"and the sensor-fallback runs over ([0-9,]+) more", readme)
    assert m is not None
    assert f"runs, {sum(int(n.replace(',', '')) for n in m.groups())} ticks:" in proc.stdout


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
    assert main(["compare-variants", str(DEFAULT_SPEC), "--trace", str(DATA / "gaitpdb_GaCo03_01.csv"), "-o", str(out),
                 "--set", "k_myo=12"]) == 0
    shown = capsys.readouterr().out
    assert "| instant |" in shown and "parameter overrides: --set k_myo=12." in shown
    assert (out / "report.md").exists() and len(list(out.glob("*.png"))) >= 2
    assert "parameter overrides: --set k_myo=12." in (out / "report.md").read_text()
    # 0.5 of tau_exo = 0.6 * 12 Nm in one tick: the instant switch's peak rate follows the override
    assert "| instant | 360.0 |" in shown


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


# ------------------------------------------------------------------ output paths


def _tree(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


BAD_OUTPUTS = {
    # a file where a folder goes
    "generate, C folder is a file": (["generate", "SPEC", "--c-dir", "{file}"], "{file}: not a folder"),
    "generate, folder under a file": (["generate", "SPEC", "-o", "{file}/out"], "is a file, not a folder"),
    "generate, /dev/full as folder": (["generate", "SPEC", "-o", "/dev/full"], "/dev/full: not a folder"),
    "compare-variants, report folder is a file": (["compare-variants", "SPEC", "--trace", "none.csv", "-o", "{file}"],
                                                  "{file}: not a folder"),
    "verify, folder is a file": (["verify", "SPEC", "-o", "{file}"], "{file}: not a folder"),
    "demo, folder is a file": (["demo", "-o", "{file}"], "{file}: not a folder"),
    # a missing folder
    "simulate, missing folder": (["simulate", "SPEC", "--trace", "none.csv", "-o", "{tmp}/no/run.csv"],
                                 "no such folder: {tmp}/no"),
    "diagram, missing folder": (["diagram", "SPEC", "-o", "{tmp}/no/m.md"], "no such folder: {tmp}/no"),
    # a folder where a file goes
    "simulate, result is a folder": (["simulate", "SPEC", "--trace", "none.csv", "-o", "{tmp}"], "{tmp}: is a folder"),
    "diagram, file is a folder": (["diagram", "SPEC", "-o", "{tmp}"], "{tmp}: is a folder"),
    # a device that refuses writes
    "simulate, /dev/full": (["simulate", "SPEC", "--trace", "none.csv", "-o", "/dev/full"],
                            "/dev/full: cannot write the result file: No space left on device"),
    "diagram, /dev/full": (["diagram", "SPEC", "-o", "/dev/full"], "/dev/full: cannot write the diagram file: No space left"),
}


@pytest.mark.parametrize("case", sorted(BAD_OUTPUTS))
def test_a_bad_output_path_is_refused_before_any_work(case: str, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    # The trace named does not exist: the output is checked first, so its error is the one shown.
    args, message = BAD_OUTPUTS[case]
    file = tmp_path / "a_file"
    file.write_text("kept\n")
    subs = {"{file}": str(file), "{tmp}": str(tmp_path)}

    def fill(s: str) -> str:
        for k, v in subs.items():
            s = s.replace(k, v)
        return str(DEFAULT_SPEC) if s == "SPEC" else s

    before = _tree(tmp_path)
    assert main([fill(a) for a in args]) == 2
    err = capsys.readouterr().err
    assert fill(message) in err and "Traceback" not in err and "internal error" not in err, err
    assert _tree(tmp_path) == before and file.read_text() == "kept\n"  # nothing written, nothing created


def test_generate_writes_nothing_when_one_of_its_folders_is_bad(tmp_path: Path) -> None:
    (tmp_path / "py").write_text("a file\n")
    assert main(["generate", str(DEFAULT_SPEC), "--c-dir", str(tmp_path / "c"), "--py-dir", str(tmp_path / "py")]) == 2
    assert not (tmp_path / "c").exists()  # the good folder was not even created


def test_generate_c_dir_alone_writes_only_the_c(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert main(["generate", str(DEFAULT_SPEC), "--c-dir", str(tmp_path / "c")]) == 0
    assert _tree(tmp_path / "c") == ["carry_assist.c", "carry_assist.h"]
    assert _tree(work) == []  # no Python model in the working folder
    assert main(["generate", str(DEFAULT_SPEC), "--py-dir", str(tmp_path / "py")]) == 0
    assert _tree(tmp_path / "py") == ["carry_assist.py"] and _tree(work) == []
    assert main(["generate", str(DEFAULT_SPEC), "-o", str(tmp_path / "both"), "--c-dir", str(tmp_path / "c2")]) == 0
    assert _tree(tmp_path / "both") == ["carry_assist.py"] and _tree(tmp_path / "c2") == ["carry_assist.c", "carry_assist.h"]
    assert main(["generate", str(DEFAULT_SPEC)]) == 0  # nothing given: both in the working folder
    assert _tree(work) == ["carry_assist.c", "carry_assist.h", "carry_assist.py"]


def test_generate_replaces_files_whole(tmp_path: Path) -> None:
    assert main(["generate", str(DEFAULT_SPEC), "-o", str(tmp_path)]) == 0
    first = (tmp_path / "carry_assist.c").read_text()
    assert main(["generate", str(DEFAULT_SPEC), "-o", str(tmp_path)]) == 0
    assert (tmp_path / "carry_assist.c").read_text() == first
    assert not list(tmp_path.glob(".*.part"))  # no temporary file left behind


# ------------------------------------------------------------------ the process


def test_a_closed_stdout_exits_quietly() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "gaitspec.cli", "diagram", str(DEFAULT_SPEC)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # the reader is gone before the first line is written (as `| head -0`)
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141
    assert err == ""


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    from gaitspec import GENERATOR_FORMAT, __version__

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"gaitspec {__version__} (generated-code format {GENERATOR_FORMAT})"


def _parsers(p: argparse.ArgumentParser) -> list[tuple[str, argparse.ArgumentParser]]:
    out = [(p.prog, p)]
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            for sp in a.choices.values():
                out += _parsers(sp)
    return out


def test_every_command_and_option_has_a_help_text() -> None:
    parsers = _parsers(build_parser())
    assert len(parsers) >= 9  # gaitspec and its commands
    missing = []
    for prog, p in parsers:
        for a in p._actions:
            if not a.help or a.help == argparse.SUPPRESS:
                missing.append(f"{prog} {'/'.join(a.option_strings) or a.dest}")
            if isinstance(a, argparse._SubParsersAction):
                missing += [f"{prog} {c.dest}" for c in a._choices_actions if not c.help]
        assert p.description, prog
    assert missing == []


def test_an_unexpected_exception_is_an_internal_error(monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    import gaitspec.cli as cli

    def boom(args: argparse.Namespace) -> int:
        raise ZeroDivisionError("seeded")

    monkeypatch.setattr(cli, "cmd_validate", boom)
    assert main(["validate", str(DEFAULT_SPEC)]) == 3
    err = capsys.readouterr().err
    assert "gaitspec: internal error: ZeroDivisionError: seeded" in err and "Traceback" not in err


def test_generate_can_glue_needs_a_c_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    binding = ROOT / "spec" / "bindings" / "can_carry_assist.yaml"
    assert main(["generate", str(DEFAULT_SPEC), "--py-dir", str(tmp_path / "py"), "--can", str(binding)]) == 2
    assert "give --c-dir or -o as well" in capsys.readouterr().err and _tree(tmp_path) == []
