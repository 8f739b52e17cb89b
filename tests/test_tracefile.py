"""Reading recordings: bindings, sample-and-hold resampling, ages, and clear data errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitspec import ir
from gaitspec.cli import main
from gaitspec.errors import SpecError
from gaitspec.sim.traces.trace import NEVER_MS
from gaitspec.sim.traces.tracefile import load_trace, write_trace

from .conftest import ROOT

DATA = ROOT / "python_sim" / "data"


def test_gaitpdb_columns_bound_without_conversion(default_spec: ir.Spec,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    lines = (DATA / "gaitpdb_GaCo01_01.csv").read_text().splitlines()
    rows = len(lines) - 1
    t = load_trace(default_spec, DATA / "gaitpdb_GaCo01_01.csv")
    assert "physionet_gaitpdb" in t.source and t.ticks == rows
    assert t.values["fsr_l"].shape == (rows, 8)
    # timed by index at the binding's 100 Hz: tick k is data row k, whatever its rounded clock reads
    for k in (0, rows // 2, rows - 1):
        assert list(t.values["fsr_l"][k]) == [np.float32(v) for v in lines[k + 1].split(",")[1:9]]
    assert set(t.ages_ms["fsr_l"]) == {0}
    assert set(t.ages_ms["hip_vel_l"]) == {NEVER_MS}  # not recorded: absent, never fresh
    assert set(t.values["emg"]) == {np.float32(0.6)} and set(t.ages_ms["emg"]) == {0}
    assert set(np.unique(t.reference["contact_l"])) <= {0.0, 1.0}
    assert t.warnings == [] and capsys.readouterr().err == ""


def test_gaitprint_resampled_from_200_hz(default_spec: ir.Spec) -> None:
    t = load_trace(default_spec, DATA / "gaitprint_healthy_young.csv")
    rows = (DATA / "gaitprint_healthy_young.csv").read_text().splitlines()
    header = rows[0].split(",")
    col = header.index("hip_vel_l_dps")
    assert t.ticks == len(rows) // 2
    # tick k at k / 100 s takes the sample at row 2k (200 Hz), age 0
    for k in (0, 1, 777):
        assert t.values["hip_vel_l"][k] == np.float32(rows[1 + 2 * k].split(",")[col])
    assert set(t.ages_ms["hip_vel_l"]) == {0}


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_native_schema_missing_cells_age_and_nan_is_a_value(tmp_path: Path, default_spec: ir.Spec) -> None:
    csv = _write(tmp_path / "t.csv", "time_s,emg,enable\n0.000,0.5,1\n0.004,,1\n0.010,,1\n0.020,nan,1\n0.030,,1\n")
    t = load_trace(default_spec, csv)
    assert t.ticks == 4
    assert list(t.ages_ms["emg"]) == [0, 10, 0, 10]
    assert t.values["emg"][1] == 0.5 and np.isnan(t.values["emg"][2])


def test_written_trace_replays_exactly(tmp_path: Path, default_spec: ir.Spec) -> None:
    t = load_trace(default_spec, DATA / "gaitpdb_GaCo03_01.csv").slice(0, 300)
    t.values["fsr_r"][7, 2] = np.nan
    t.ages_ms["emg"][9] = 250
    write_trace(default_spec, t, tmp_path / "x.csv")
    back = load_trace(default_spec, tmp_path / "x.csv")
    for name in t.values:
        assert np.array_equal(back.values[name], t.values[name], equal_nan=True)
        assert np.array_equal(back.ages_ms[name], t.ages_ms[name])


def test_simulate_cli_reports_bad_data_with_status_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = _write(tmp_path / "t.csv", "time_s,emg\n0,x\n")
    assert main(["simulate", str(ROOT / "spec" / "carry_assist.yaml"), "--trace", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.splitlines()[0] == f"{bad}:2:3: error: column 'emg': 'x' is not a number"


def test_bad_binding_file_is_located(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    b = _write(tmp_path / "b.yaml", "binding: 1\ninputs:\n  emg: {colum: x}\n")
    csv = _write(tmp_path / "t.csv", "time_s,x\n0,0.5\n")
    assert main(["simulate", str(ROOT / "spec" / "carry_assist.yaml"), "--trace", str(csv), "--binding", str(b)]) == 2
    assert capsys.readouterr().err.splitlines()[0] == (
        f"{b}:3:9: error: input 'emg': unknown key 'colum' (expected column, columns, constant, scale)")


def _gaitpdb_with_clock_artefact(tmp_path: Path, step_back: bool = False) -> Path:
    """The bundled gaitpdb excerpt with the full record's clock artefact: a rounded 0.01 s clock
    that repeats a stamp and then steps 20 ms (or, with `step_back`, runs a row behind)."""
    lines = (DATA / "gaitpdb_GaCo01_01.csv").read_text().splitlines()
    out = [lines[0]]
    for i, line in enumerate(lines[1:]):
        t = i / 100
        if 1000 < i <= 1020:
            t -= 0.01  # a repeated stamp at row 1001, 20 ms later a 20 ms step back in line
        if step_back and i == 3000:
            t -= 0.03
        out.append(f"{t:.2f}," + line.split(",", 1)[1])
    path = tmp_path / "gaitpdb_full.csv"
    path.write_text("\n".join(out) + "\n")
    return path


def test_declared_rate_times_rows_by_index(tmp_path: Path, default_spec: ir.Spec,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    t = load_trace(default_spec, _gaitpdb_with_clock_artefact(tmp_path))
    assert t.ticks == len((DATA / "gaitpdb_GaCo01_01.csv").read_text().splitlines()) - 1 and t.time_s[1001] == pytest.approx(10.01)
    rows = (DATA / "gaitpdb_GaCo01_01.csv").read_text().splitlines()
    # tick k takes data row k (line k + 2), the repeated stamp notwithstanding
    for k in (1000, 1001, 1002, 1020, 1021):
        assert t.values["fsr_l"][k][0] == float(rows[k + 1].split(",")[1])
    assert set(t.ages_ms["fsr_l"]) == {0}
    assert capsys.readouterr().err == ""


def test_declared_rate_refuses_a_clock_more_than_one_sample_off(tmp_path: Path, default_spec: ir.Spec) -> None:
    path = _gaitpdb_with_clock_artefact(tmp_path, step_back=True)
    with pytest.raises(SpecError) as exc:
        load_trace(default_spec, path)
    assert str(exc.value) == (f"{path}:3002:1: column 'time_s' reads 29.97 s, but data row 3001 of a 100 Hz "
                              "recording is at 30 s: more than one sample apart "
                              "(binding physionet_gaitpdb declares rate_hz: 100)")


def test_equal_time_stamps_later_row_wins_with_a_warning(tmp_path: Path, default_spec: ir.Spec,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    csv = _write(tmp_path / "t.csv", "time_s,emg\n0.00,0.1\n0.01,0.2\n0.01,0.3\n0.02,0.4\n0.02,0.5\n0.03,0.6\n")
    t = load_trace(default_spec, csv)
    assert list(t.values["emg"]) == [np.float32(x) for x in (0.1, 0.3, 0.5, 0.6)]
    assert capsys.readouterr().err == (
        f"{csv}:4:1: warning: 2 rows repeat the time stamp of the row before (the later row wins); declare "
        "the recording's rate in a binding (time: {column: time_s, rate_hz: RATE}) to time rows by index\n")


@pytest.mark.parametrize(("time", "message"), [
    ("{column: time_s, rate_hz: fast}", "2:33: time: rate_hz must be a positive number of samples per second, not 'fast'"),
    ("{column: time_s, rate_hz: -100}", "2:33: time: rate_hz must be a positive number of samples per second, not -100"),
    ("{column: time_s, rate: 100}", "2:24: unknown key 'rate' in time (expected column, rate_hz)"),
    ("[time_s]", "2:7: 'time' must be a column name or {column: NAME, rate_hz: RATE}"),
])
def test_bad_time_in_binding_is_located(tmp_path: Path, default_spec: ir.Spec, time: str, message: str) -> None:
    b = _write(tmp_path / "b.yaml", f"binding: 1\ntime: {time}\ninputs:\n  emg: {{column: x}}\n")
    csv = _write(tmp_path / "t.csv", "time_s,x\n0,0.5\n")
    with pytest.raises(SpecError) as exc:
        load_trace(default_spec, csv, b)
    assert str(exc.value) == f"{b}:{message}"


def test_plain_time_column_in_binding_still_accepted(tmp_path: Path, default_spec: ir.Spec) -> None:
    b = _write(tmp_path / "b.yaml", "binding: 1\ntime: clock\ninputs:\n  emg: {column: x}\n")
    csv = _write(tmp_path / "t.csv", "clock,x\n0,0.5\n0.01,0.25\n")
    assert list(load_trace(default_spec, csv, b).values["emg"]) == [0.5, 0.25]  # exact in float32


_PEAK_OF_LOAD = """
import resource, sys
from gaitspec.frontend import load_spec
from gaitspec.sim.traces.tracefile import load_trace
trace = load_trace(load_spec(sys.argv[1]), sys.argv[2])
print(trace.ticks, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def test_reading_memory_grows_by_the_columns_kept_not_by_the_text(tmp_path: Path) -> None:
    """Peak RSS per extra row of a 21-column insole log: the kept columns in float32 with the
    ticks' times and ages (measured about 280 bytes a row), not the text (1600 bytes a row when
    the reader held every cell as a string)."""
    import subprocess
    import sys

    lines = (DATA / "gaitpdb_GaCo01_01.csv").read_text().splitlines()
    body = [line.split(",", 1)[1] for line in lines[1:]]
    peaks = []
    for rows in (100_000, 400_000):
        path = tmp_path / f"log{rows}.csv"
        path.write_text(lines[0] + "\n" + "".join(f"{i / 100:.2f},{body[i % len(body)]}\n" for i in range(rows)))
        out = subprocess.run([sys.executable, "-c", _PEAK_OF_LOAD, str(ROOT / "spec" / "carry_assist.yaml"),
                              str(path)], check=True, capture_output=True, text=True).stdout.split()
        assert int(out[0]) == rows
        peaks.append(int(out[1]) * 1024)
    per_row = (peaks[1] - peaks[0]) / 300_000
    assert per_row < 500, f"{per_row:.0f} bytes of peak memory per row"
