"""Bad traces and bindings: each gets its exact message and location (status 2 through the CLI),
or works with a warning that names what it did."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitspec import ir
from gaitspec.cli import main
from gaitspec.errors import SpecError, UsageError
from gaitspec.sim.traces import csvcolumns
from gaitspec.sim.traces.trace import NEVER_MS, Trace
from gaitspec.sim.traces.tracefile import MAX_GAP_S, load_trace

from .conftest import ROOT

SPEC = str(ROOT / "spec" / "carry_assist.yaml")


def _csv(tmp_path: Path, text: str | bytes, name: str = "t.csv") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def _load(spec: ir.Spec, path: Path, binding: Path | None = None, **kw: float) -> tuple[Trace, list[str]]:
    said: list[str] = []
    trace = load_trace(spec, path, binding, warn=said.append, **kw)
    assert trace.warnings == said
    return trace, said


def _error(spec: ir.Spec, path: Path, binding: Path | None = None, **kw: float) -> str:
    with pytest.raises((UsageError, SpecError)) as exc:
        load_trace(spec, path, binding, warn=lambda m: None, **kw)
    return str(exc.value)


def _cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    status = main(list(args))
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return status, err


# ---------------------------------------------------------------- located errors

BAD_TRACES = [
    ("time_s,emg\n0,0.5\n0.01,abc\n", "3:6: column 'emg': 'abc' is not a number"),
    ("time_s,emg\n0,0.5\n0.01\n", "3:1: 1 cells, but the header has 2"),
    ("time_s,emg\n0.01,0.5\n0.0,0.5\n", "3:1: time goes back from 0.01 s to 0 s"),
    ("time_s,emg\n0.00,0.1\n0.01,0.2\n0.01,0.3\n0.005,0.4\n", "5:1: time goes back from 0.01 s to 0.005 s"),
    ("emg\n0.5\n", "1:1: no time column 'time_s' (binding: native)"),
    ("tme_s,emg\n0,0.5\n", "1:1: no time column 'time_s' (the header has 'tme_s') (binding: native)"),
    ("", "1:1: the trace is empty (the first line must be the header)"),
    ("time_s,emg\n", "2:1: the trace has no rows"),
    # the right row and column for a bad time cell
    ("time_s,emg\n0,0.5\n0.01,0.5\nx,0.5\n", "4:1: column 'time_s': 'x' is not a number"),
    ("emg,time_s\n0.5,0\n0.5,0.01\n0.5,nan\n", "4:5: column 'time_s': time must be a finite number, not nan"),
    ("emg,time_s\n0.5,0\n0.5,\n0.5,0.02\n", "3:5: column 'time_s' is empty here: every row needs a time"),
    # separators, blank lines, encoding, header
    ("time_s;emg\n0;0.5\n", "1:7: the header is separated by semicolons (';'): a trace is comma-separated, with a "
                            "decimal point (export it with ',' as the separator)"),
    ("time_s\temg\n0\t0.5\n", "1:7: the header is separated by tabs: a trace is comma-separated, with a decimal "
                              "point (export it with ',' as the separator)"),
    ("time_s,emg\n0,0.5\n0.01;0.5\n", "3:1: 1 cells, but the header has 2 (the rows look separated by semicolons)"),
    ("time_s,emg\n0,0.5\n\n0.02,0.5\n", "3:1: an empty line among the rows (empty lines are accepted at the end of "
                                        "the file only)"),
    (b"time_s,emg\n0,0.5\n0.01,\xff\n", "3:6: byte 0xff is not UTF-8 text (save the trace as UTF-8)"),
    ("time_s,emg,emg\n0,0.5,0.5\n", "1:12: column 'emg' appears twice in the header (columns 2 and 3)"),
    ("time_s,,emg\n0,1,0.5\n", "1:8: column 2 has no name"),
    # ages: never negative
    ("time_s,emg,emg_age_ms\n0,0.5,2\n0.01,0.5,-1\n", "3:12: column 'emg_age_ms': an age cannot be negative (-1 ms)"),
    # gaps beyond the limit are refused unless asked
    ("time_s,emg\n0,0.5\n1e9,0.5\n", "3:1: 1e+09 s since the row before (from 0 s to 1e+09 s), more than the 60 s a "
                                     "trace may skip: pass a larger max_gap_s (--max-gap SECONDS) to simulate the gap"),
    ("time_s,emg\n0,0.5\n0.01,0.5\n100000.01,0.5\n",
     "4:1: 100000 s since the row before (from 0.01 s to 100000 s), more than the 60 s a trace may skip: pass a "
     "larger max_gap_s (--max-gap SECONDS) to simulate the gap"),
]


@pytest.mark.parametrize(("text", "message"), BAD_TRACES)
def test_bad_trace_exact_message(tmp_path: Path, default_spec: ir.Spec, text: str | bytes, message: str,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    path = _csv(tmp_path, text)
    assert _error(default_spec, path) == f"{path}:{message}"
    line, col, what = message.split(":", 2)
    for command in ("simulate", "evaluate"):
        status, err = _cli(capsys, command, SPEC, "--trace", str(path))
        assert status == 2 and err.splitlines()[0] == f"{path}:{line}:{col}: error:{what}", command


def test_cli_shows_the_bad_cell_under_a_caret(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _csv(tmp_path, "time_s,emg\n0,0.5\n0.01,abc\n")
    assert _cli(capsys, "simulate", SPEC, "--trace", str(path)) == (
        2, f"{path}:3:6: error: column 'emg': 'abc' is not a number\n  0.01,abc\n       ^\n")


def test_gap_allowed_when_asked(tmp_path: Path, default_spec: ir.Spec) -> None:
    path = _csv(tmp_path, "time_s,emg\n0,0.5\n100,0.25\n")
    assert MAX_GAP_S == 60.0
    trace, said = _load(default_spec, path, max_gap_s=100)
    assert trace.ticks == 10001 and said == []
    assert trace.values["emg"][10000] == np.float32(0.25) and trace.ages_ms["emg"][9999] == 99990


def test_gap_allowed_through_the_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _csv(tmp_path, "time_s,emg,enable\n0,0.5,1\n100,0.25,1\n")
    assert _cli(capsys, "simulate", SPEC, "--trace", str(path), "--max-gap", "100") == (0, "")
    assert _cli(capsys, "evaluate", SPEC, "--trace", str(path), "--max-gap", "99")[0] == 2
    status, err = _cli(capsys, "simulate", SPEC, "--trace", str(path), "--max-gap", "0")
    assert (status, err) == (2, "the longest gap between rows (max_gap_s, --max-gap) must be a positive number of "
                                "seconds, not 0\n")


def test_huge_gap_asked_for_is_refused_before_any_allocation(tmp_path: Path, default_spec: ir.Spec) -> None:
    path = _csv(tmp_path, "time_s,emg\n0,0.5\n1e9,0.5\n")
    assert _error(default_spec, path, max_gap_s=float("inf")) == (
        f"{path}:3:1: the trace spans 1e+09 s: 100000000001 ticks at 100 Hz, more than the 100000000 a run holds")


BAD_BINDINGS = [
    ("inputs:\n  fsr_l: {columns: [a, b, c]}\n", "3:3: input 'fsr_l' is an array of 8: give 8 columns, not 3"),
    ("inputs:\n  emg: {columns: [a, b]}\n", "3:3: input 'emg' is a scalar: give one column, not 2"),
    ("inputs:\n  emg: {constant: abc}\n", "3:19: input 'emg': constant must be a finite number, not 'abc'"),
    ("inputs:\n  emg: {column: a, scale: [2]}\n", "3:27: input 'emg': scale must be a finite number, not a list"),
    ("inputs:\n  emg: {column: 7}\n", "3:17: input 'emg': column: a column name is text, not 7"),
    ("inputs:\n  emg: {colum: a}\n", "3:9: input 'emg': unknown key 'colum' (expected column, columns, constant, scale)"),
    ("inputs:\n  emg: a\n", "3:8: input 'emg': give {column: NAME}, {columns: [...]} or {constant: VALUE}, not 'a'"),
    ("inputs:\n  emg: {column: a, constant: 1}\n", "3:3: input 'emg': give columns or a constant, not both"),
    ("inputs:\n  emgg: {column: a}\n", "3:3: binding names 'emgg', which is not an input of carry_assist (inputs: "
                                      "fsr_l, fsr_r, hip_vel_l, hip_vel_r, emg, enable)"),
    ("match: a\ninputs:\n  emg: {column: a}\n", "2:8: 'match' must be a list of column names, not 'a'"),
    ("reference: [a]\ninputs:\n  emg: {column: a}\n",
     "2:12: 'reference' must map a reference name to a column, as {contact_l: COLUMN}"),
]


@pytest.mark.parametrize(("body", "message"), BAD_BINDINGS)
def test_bad_binding_exact_message(tmp_path: Path, default_spec: ir.Spec, body: str, message: str,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    binding = _csv(tmp_path, "binding: 1\n" + body, "b.yaml")
    path = _csv(tmp_path, "time_s,a,b,c\n0,0.5,0.5,0.5\n")
    assert _error(default_spec, path, binding) == f"{binding}:{message}"
    status, err = _cli(capsys, "simulate", SPEC, "--trace", str(path), "--binding", str(binding))
    line, col, what = message.split(":", 2)
    assert status == 2 and err.splitlines()[0] == f"{binding}:{line}:{col}: error:{what}"


@pytest.mark.parametrize(("body", "message", "reading"), [
    ("inputs:\n  emg: {constant: 6e-1}\n", "3:19: input 'emg': constant must be a finite number, not '6e-1' (",
     "YAML 1.1 reads 6e-1 as text"),
    ("time: {column: time_s, rate_hz: 1e2}\ninputs:\n  emg: {column: a}\n",
     "2:33: time: rate_hz must be a positive number of samples per second, not '1e2' (", "YAML 1.1 reads 1e2 as text"),
    ("inputs:\n  emg: {column: on}\n", "3:17: input 'emg': column: a column name is text, not true (",
     "YAML 1.1 reads unquoted on as the boolean true"),
])
def test_binding_value_explains_the_yaml_reading(tmp_path: Path, default_spec: ir.Spec, body: str, message: str,
                                                 reading: str) -> None:
    binding = _csv(tmp_path, "binding: 1\n" + body, "b.yaml")
    error = _error(default_spec, _csv(tmp_path, "time_s,a\n0,0.5\n"), binding)
    assert error.startswith(f"{binding}:{message}{reading}") and error.endswith(")")


def test_binding_column_missing_from_the_csv(tmp_path: Path, default_spec: ir.Spec) -> None:
    binding = _csv(tmp_path, "binding: 1\ninputs:\n  emg: {column: emg_v}\n", "b.yaml")
    path = _csv(tmp_path, "time_s,emg_V\n0,0.5\n")
    assert _error(default_spec, path, binding) == (
        f"{path}:1:1: binding b needs column 'emg_v' for input 'emg' (the header has 'emg_V')")


# ---------------------------------------------------------------- accepted, with a warning


def test_all_empty_column_is_an_input_never_fresh(tmp_path: Path, default_spec: ir.Spec,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    path = _csv(tmp_path, "time_s,emg,enable\n0,,1\n0.01,,1\n0.02,,1\n")
    trace, said = _load(default_spec, path)
    assert said == [f"{path}:1:8: warning: no row has a value for input 'emg' (column emg): it is never fresh"]
    assert set(trace.ages_ms["emg"]) == {NEVER_MS} and np.isnan(trace.values["emg"]).all()
    status, err = _cli(capsys, "simulate", SPEC, "--trace", str(path))
    assert status == 0 and err == said[0] + "\n"


def test_misspelt_column_warns_with_the_input_it_leaves_absent(tmp_path: Path, default_spec: ir.Spec) -> None:
    path = _csv(tmp_path, "time_s,emgg,enable\n0,0.5,1\n")
    trace, said = _load(default_spec, path)
    assert said == [f"{path}:1:8: warning: input 'emg' is absent (never fresh): no column 'emg'; the header has 'emgg'"]
    assert set(trace.ages_ms["emg"]) == {NEVER_MS}


def test_array_with_a_missing_column_warns(tmp_path: Path, default_spec: ir.Spec) -> None:
    cols = ",".join(f"fsr_l_{k}" for k in range(7))
    path = _csv(tmp_path, f"time_s,{cols},emg\n0,{','.join(['1'] * 7)},0.5\n")
    trace, said = _load(default_spec, path)
    assert said == [f"{path}:1:1: warning: input 'fsr_l' is absent (never fresh): the header has 7 of its 8 columns, "
                    "not fsr_l_7"]
    assert set(trace.ages_ms["fsr_l"]) == {NEVER_MS}


def test_inputs_a_trace_does_not_mention_are_absent_without_a_warning(tmp_path: Path, default_spec: ir.Spec) -> None:
    trace, said = _load(default_spec, _csv(tmp_path, "time_s,emg,enable\n0,0.5,1\n"))
    assert said == [] and set(trace.ages_ms["hip_vel_l"]) == {NEVER_MS}


def test_utf8_bom_is_named_and_skipped(tmp_path: Path, default_spec: ir.Spec) -> None:
    path = _csv(tmp_path, "\ufefftime_s,emg\n0,0.5\n0.01,0.25\n")
    trace, said = _load(default_spec, path)
    assert said == [f"{path}:1:1: warning: the file starts with a UTF-8 byte order mark (BOM); it is skipped"]
    assert list(trace.values["emg"]) == [np.float32(0.5), np.float32(0.25)]


@pytest.mark.parametrize("ending", ["\n", "\n\n", "\r\n\r\n", "\n   \n", ""])
def test_trailing_blank_lines_accepted(tmp_path: Path, default_spec: ir.Spec, ending: str) -> None:
    trace, said = _load(default_spec, _csv(tmp_path, "time_s,emg\n0,0.5\n0.01,0.25" + ending))
    assert trace.ticks == 2 and said == []


# ---------------------------------------------------------------- ages


def test_fractional_ages_round_to_the_nearest_ms(tmp_path: Path, default_spec: ir.Spec) -> None:
    # tick 1 holds row 0: 10 ms since it plus its 2.4 ms; 2.5 and 3.5 round to the even ms
    path = _csv(tmp_path, "time_s,emg,emg_age_ms\n0,0.5,2.4\n0.01,,\n0.02,0.5,2.5\n0.03,0.5,3.5\n0.04,0.5,\n"
                          "0.05,0.5,nan\n0.06,0.5,4.6\n")
    trace, _ = _load(default_spec, path)
    assert list(trace.ages_ms["emg"]) == [2, 12, 2, 4, 0, NEVER_MS, 5]


def test_age_beyond_the_counter_is_never_fresh(tmp_path: Path, default_spec: ir.Spec) -> None:
    trace, _ = _load(default_spec, _csv(tmp_path, "time_s,emg,emg_age_ms\n0,0.5,1e12\n0.01,0.5,inf\n"))
    assert list(trace.ages_ms["emg"]) == [NEVER_MS, NEVER_MS]


# ---------------------------------------------------------------- reading in chunks


def test_chunks_parse_as_one_file(tmp_path: Path, default_spec: ir.Spec, monkeypatch: pytest.MonkeyPatch) -> None:
    """Fast (numpy) and row-by-row chunks give the same values; an empty cell in a later chunk ages."""
    rng = np.random.default_rng(1)
    x = rng.normal(size=(40, 2)) * 1e3
    rows = [f"{k / 100!r},{float(x[k, 0])!r},{float(x[k, 1])!r},1" for k in range(40)]
    rows[29] = f"{29 / 100!r},,{float(x[29, 1])!r},1"
    text = "time_s,emg,hip_vel_l,enable\n" + "\n".join(rows) + "\n"
    monkeypatch.setattr(csvcolumns, "CHUNK_ROWS", 8)
    trace, _ = _load(default_spec, _csv(tmp_path, text))
    expect = x[:, 0].astype(np.float32)
    expect[29] = expect[28]
    assert np.array_equal(trace.values["emg"], expect)
    assert np.array_equal(trace.values["hip_vel_l"], x[:, 1].astype(np.float32))
    assert trace.ages_ms["emg"][29] == 10 and set(np.delete(trace.ages_ms["emg"], 29)) == {0}
    assert trace.values["emg"].dtype == np.float32  # the spec's real type, not float64

