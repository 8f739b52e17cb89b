"""Fuzzing what the command line reads besides the spec: trace CSVs, trace bindings, CAN
bindings and `--set NAME=VALUE` values (strategies in tests/fuzz_inputs.py).

The oracle, through `gaitspec.cli.main` in this process: an input is either used (the trace
loads and `simulate` runs it to the end; the binding loads; the `--set` value takes effect)
or refused with status 2 and messages that are all located (`FILE:LINE:COL: error: ...` in the
file at fault, or `error: --set NAME...` naming the parameter), never a traceback, an internal
error, a Python warning or a line that says neither where nor what.

Case counts per CI run (environment variables, the defaults in brackets): GAITSPEC_FUZZ_TRACES
[1000], GAITSPEC_FUZZ_TRACE_BINDINGS [500], GAITSPEC_FUZZ_CAN_BINDINGS [500], GAITSPEC_FUZZ_SETS
[500]; GAITSPEC_FUZZ_SCALE multiplies all four (a long campaign: GAITSPEC_FUZZ_SCALE=50).
"""

from __future__ import annotations

import math
import os
import re
import warnings
import zlib
from collections.abc import Callable
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from gaitspec import cli, cli_common, ir
from gaitspec.can import binding as can_binding
from gaitspec.can import load_can_binding
from gaitspec.cli import main
from gaitspec.errors import SpecError, SpecErrors
from gaitspec.frontend import load_spec
from gaitspec.sim.traces.tracefile import load_trace

from . import fuzz_inputs as fz
from .conftest import DEFAULT_SPEC, ROOT

SPEC = str(DEFAULT_SPEC)
SCALE = float(os.environ.get("GAITSPEC_FUZZ_SCALE", "1"))


def cases(var: str, default: int) -> int:
    return max(1, round(int(os.environ.get(var, str(default))) * SCALE))


def fuzz_settings(var: str, default: int) -> settings:
    return settings(max_examples=cases(var, default), deadline=None, print_blob=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                           HealthCheck.data_too_large, HealthCheck.filter_too_much])


# ---------------------------------------------------------------- the oracle

HEAD = re.compile(r"(?P<file>.+?):(?P<line>\d+):(?P<col>\d+): (?P<sev>error|warning): \S")


def _lines_of(path: Path) -> int:
    data = path.read_bytes() if path.exists() else b""
    return data.count(b"\n") + data.count(b"\r") + 2


def check_diagnostics(err: str, status: int, files: list[Path]) -> None:
    """Every message is one line located in one of `files`; status 2 has an error, status 0 and
    1 only warnings."""
    assert "Traceback" not in err and "internal error" not in err, err
    known = {str(f): _lines_of(f) for f in files}
    # a message's source line and caret follow it, indented by two spaces
    heads = [h for h in err.split("\n") if h and not h.startswith("  ")]
    errors = 0
    for h in heads:
        m = HEAD.match(h)
        assert m is not None, f"unlocated message: {h!r}\n{err}"
        assert m["file"] in known, f"message about another file: {h!r}"
        assert 1 <= int(m["line"]) <= known[m["file"]] and int(m["col"]) >= 1, h
        errors += m["sev"] == "error"
    if status == 2:
        assert errors, f"status 2 without an error message: {err!r}"
    else:
        assert errors == 0, err


def run_cli(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str, str]:
    """`gaitspec ARGV` in this process: status, stdout, stderr; no Python warning may escape."""
    capsys.readouterr()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        status = main(argv)
    out, err = capsys.readouterr()
    ours = [w for w in caught if issubclass(w.category, RuntimeWarning) or "gaitspec" in w.filename
            or "/python_sim/" in w.filename or "/codegen/" in w.filename]
    assert not ours, [f"{w.filename}:{w.lineno}: {w.message}" for w in ours]
    assert status in (0, 1, 2), (status, err)
    return status, out, err


@pytest.fixture
def parser_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """One argument parser for every example (building it costs more than a short run)."""
    monkeypatch.setattr(cli, "build_parser", cache(cli.build_parser))


@pytest.fixture
def spec_once(monkeypatch: pytest.MonkeyPatch, parser_once: None) -> None:
    """The command line reads the same spec and DBC every example: parse each once (the rest of
    the command, from the trace or binding on, runs as it is)."""
    loaded: dict[tuple[str, tuple[tuple[str, str], ...]], ir.Spec] = {}
    real_load = cli_common.load_spec

    def cached(path: str | Path, overrides: dict[str, str] | None = None) -> ir.Spec:
        key = (str(path), tuple(sorted((overrides or {}).items())))
        if key not in loaded:
            loaded[key] = real_load(path, overrides)
        return loaded[key]

    real_dbc = can_binding.load_dbc
    dbc = cache(real_dbc)
    monkeypatch.setattr(cli_common, "load_spec", cached)
    monkeypatch.setattr(can_binding, "load_dbc", lambda path: dbc(path) if Path(path) == fz.DBC else real_dbc(path))


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz_inputs")


def simulate_ok(status: int, out: str) -> None:
    """A trace that loaded ran to the end (1: an invariant was violated, which is a result)."""
    if status in (0, 1):
        assert " ticks at " in out, out


# ---------------------------------------------------------------- trace CSVs


@fuzz_settings("GAITSPEC_FUZZ_TRACES", 1000)
@given(data=fz.traces(), max_gap=st.sampled_from([None, None, None, "100", "1e12"]))
@example(data=b"time_s,emg\r0,0.5\r0.01,0.6\r", max_gap=None)  # bare CR line ends: were an internal error
@example(data=b"time_s,emg\n0,0.5\r0.01,0.6\n", max_gap=None)
@example(data=b'time_s,emg\n0,"' + b"1" * 200_000 + b'"\n', max_gap=None)  # beyond the csv module's field limit
@example(data=b"time_s,emg\n0,1e39\n0.01,0.5\n", max_gap=None)  # beyond float32: printed a RuntimeWarning
@example(data=b"time_s,emg\n\n", max_gap=None)  # empty lines only: numpy's warning reached stderr
def test_fuzzed_trace_loads_or_is_refused_located(capsys: pytest.CaptureFixture[str], spec_once: None, work: Path,
                                                  data: bytes, max_gap: str | None) -> None:
    path = work / "trace.csv"
    path.write_bytes(data)
    argv = ["simulate", SPEC, "--trace", str(path)] + (["--max-gap", max_gap] if max_gap else [])
    status, out, err = run_cli(capsys, argv)
    check_diagnostics(err, status, [path, *fz.BINDINGS.glob("*.yaml")])
    simulate_ok(status, out)


# ---------------------------------------------------------------- trace bindings


@fuzz_settings("GAITSPEC_FUZZ_TRACE_BINDINGS", 500)
@given(case=fz.trace_bindings())
@example(case=("binding: 1\ninputs:\n  emg: {constant: " + "9" * 400 + "}\n", "gaitprint_healthy_middle.csv"))
@example(case=("binding: 1\ninputs:\n  emg: {constant: 0x" + "f" * 5000 + "}\n", "gaitprint_healthy_middle.csv"))
@example(case=("binding: 1\ntime: {column: time_s, rate_hz: " + "9" * 400 + "}\ninputs:\n  emg: {column: emg}\n",
               "gaitprint_healthy_middle.csv"))
@example(case=("binding: 1\ninputs:\n  hip_vel_l: {column: hip_vel_l_dps, scale: 1.0e+308}\n",
               "gaitprint_healthy_middle.csv"))
@example(case=("binding: 1\ndoc: h\udce9ld\ninputs:\n  emg: {constant: 1}\n", "gaitprint_healthy_middle.csv"))
@example(case=("binding: 1\ninputs:\n  emg: {constant: 1.0e+308}\n", "gaitprint_healthy_middle.csv"))  # float32
@example(case=("binding: 1\ninputs:\n  emg: {constant: 1}\n? 'a\n\n  b'\n: null\n", "gaitprint_healthy_middle.csv"))
def test_fuzzed_trace_binding_loads_or_is_refused_located(capsys: pytest.CaptureFixture[str], spec_once: None,
                                                          work: Path, case: tuple[str, str]) -> None:
    text, recording = case
    binding = work / "binding.yaml"
    binding.write_text(text, encoding="utf-8", errors="surrogateescape")
    trace = excerpt(work, recording)
    status, out, err = run_cli(capsys, ["simulate", SPEC, "--trace", str(trace), "--binding", str(binding)])
    check_diagnostics(err, status, [binding, trace])
    simulate_ok(status, out)


def excerpt(work: Path, recording: str, rows: int = 12) -> Path:
    """The first rows of a bundled recording, written once."""
    path = work / f"head_{recording}"
    if not path.exists():
        path.write_text("\n".join(fz.recording_lines(recording)[:rows + 1]) + "\n", encoding="utf-8")
    return path


# ---------------------------------------------------------------- CAN bindings


@cache
def _spec() -> ir.Spec:
    return load_spec(DEFAULT_SPEC)


@fuzz_settings("GAITSPEC_FUZZ_CAN_BINDINGS", 500)
@given(text=fz.can_bindings())
@example(text=f"can: 1\ndbc: {fz.DBC}\nbitrate: {'9' * 400}\n")
@example(text="can: 1\ndoc: h\udce9ld\n")
def test_fuzzed_can_binding_loads_or_is_refused_located(capsys: pytest.CaptureFixture[str], spec_once: None,
                                                        work: Path, text: str) -> None:
    binding = work / "can_binding.yaml"
    binding.write_text(text, encoding="utf-8", errors="surrogateescape")
    files = [binding, fz.DBC]
    try:
        load_can_binding(_spec(), binding)
    except (SpecError, SpecErrors) as exc:
        errors = exc.errors if isinstance(exc, SpecErrors) else [exc]
        for e in errors:
            assert e.loc is not None and e.message, str(e)
            assert e.loc.file in {str(f) for f in files} and e.loc.line >= 1 and e.loc.col >= 1, str(e)
    # one binding in 25 (by its text) also through `gaitspec validate --can`: status and messages
    if zlib.crc32(text.encode("utf-8", errors="surrogateescape")) % 25 == 0:
        status, _, err = run_cli(capsys, ["validate", SPEC, "--can", str(binding)])
        check_diagnostics(err, status, files)


# ---------------------------------------------------------------- --set NAME=VALUE

SET_SPEC_EXTRA = """  hold:    {type: bool, default: false}
  mode:    {enum: [slow, fast, very_fast], default: slow}
  offset:  {range: [-5, 5], default: 0}
  tiny:    {range: [0.001, 0.002], default: 0.0015}
"""


@pytest.fixture(scope="module")
def set_specs(work: Path) -> dict[str, tuple[Path, Path]]:
    """Specs to set parameters of (the default one, and a small one with a bool, an enum, a
    negative and a narrow range), each with a trace to simulate."""
    small = (ROOT / "tests" / "specs" / "small_base.yaml").read_text(encoding="utf-8")
    small = small.replace("params:\n", "params:\n" + SET_SPEC_EXTRA, 1)
    spec = work / "set_spec.yaml"
    spec.write_text(small, encoding="utf-8")
    small_trace = work / "set_small.csv"
    small_trace.write_text("time_s,force,enable\n0,100,1\n0.01,20,1\n0.02,80,1\n", encoding="utf-8")
    default_trace = work / "set_default.csv"
    default_trace.write_text("time_s,emg,enable\n0,0.5,1\n0.01,0.6,1\n0.02,0.4,1\n", encoding="utf-8")
    return {"default": (DEFAULT_SPEC, default_trace), "small": (spec, small_trace)}


def param_infos(spec: ir.Spec) -> tuple[fz.ParamInfo, ...]:
    kinds = {ir.Ty.REAL: "real", ir.Ty.BOOL: "bool", ir.Ty.ENUM: "enum"}
    return tuple(fz.ParamInfo(p.name, kinds[p.kind], p.lo, p.hi, tuple(p.members)) for p in spec.params)


def valid_value(p: fz.ParamInfo, value: str) -> float | None:
    """The parameter's value for a `--set` text, None when it must be refused: a member of an
    enum, true/false/1/0 for a bool, a finite ASCII number within the range for a real."""
    if p.kind == "enum":
        return float(p.members.index(value)) if value in p.members else None
    if p.kind == "bool":
        return {"true": 1.0, "1": 1.0, "false": 0.0, "0": 0.0}.get(value.lower())
    if not value.isascii() or "_" in value:
        return None
    try:
        v = float(value)
    except ValueError:
        return None
    return v if math.isfinite(v) and p.lo <= v <= p.hi else None


def escaped(text: str) -> str:
    """Text as a message quotes it: control characters (a newline) escaped, so a message is one line."""
    return "".join(c if c.isprintable() or c == "\t" else repr(c)[1:-1] for c in text)


def expected_outcome(pairs: list[str], params: tuple[fz.ParamInfo, ...]) -> tuple[dict[str, float], list[str]]:
    """(the values that take effect, or the message openings one of which a refusal must start with)."""
    by_name = {p.name: p for p in params}
    seen: dict[str, str] = {}
    for pair in pairs:
        if "=" not in pair:
            return {}, [f"error: --set {pair}: expected NAME=VALUE"]
        name, value = (x.strip() for x in pair.split("=", 1))
        if not name:
            return {}, [f"error: --set {pair}: expected NAME=VALUE"]
        if name in seen:
            return {}, [f"error: --set {name}: given twice"]
        seen[name] = value
    refusals = [f"error: --set {name}" for name, value in seen.items()
                if name not in by_name or valid_value(by_name[name], value) is None]
    if refusals:
        return {}, refusals
    return {name: valid_value(by_name[name], value) or 0.0 for name, value in seen.items()}, []


COMMANDS: dict[str, Callable[[Path, Path, Path], list[str]]] = {
    "simulate": lambda spec, trace, out: ["simulate", str(spec), "--trace", str(trace)],
    "evaluate": lambda spec, trace, out: ["evaluate", str(spec), "--trace", str(trace)],
    "compare-variants": lambda spec, trace, out: ["compare-variants", str(spec), "--trace", str(trace), "-o", str(out)],
    "verify": lambda spec, trace, out: ["verify", str(spec), "-o", str(out)],
}


@st.composite
def set_cases(draw: st.DrawFn) -> tuple[str, list[str], str]:
    which = draw(st.sampled_from(["small", "small", "small", "default"]))  # the default spec parses 5x slower
    pairs = draw(fz.set_pairs(_params(which)))
    return which, pairs, draw(st.sampled_from(sorted(COMMANDS)))


@cache
def _params(which: str) -> tuple[fz.ParamInfo, ...]:
    if which == "default":
        return param_infos(_spec())
    small = (ROOT / "tests" / "specs" / "small_base.yaml").read_text(encoding="utf-8")
    from gaitspec.frontend import parse_spec

    return param_infos(parse_spec(small.replace("params:\n", "params:\n" + SET_SPEC_EXTRA, 1), "set_spec.yaml"))


@fuzz_settings("GAITSPEC_FUZZ_SETS", 500)
@given(case=set_cases())
@example(case=("default", ["k_myo=1", "k_myo=2"], "simulate"))  # the later one used to win silently
@example(case=("default", ["k_myo=1_0"], "simulate"))  # float() reads '1_0' as 10
@example(case=("default", ["k_myo=\u0661"], "simulate"))  # and an Arabic-Indic one as 1
@example(case=("default", ["=1"], "verify"))
@example(case=("small", ["hold=TRUE", "mode=fast", "offset=-5", "tiny=2e-3"], "simulate"))
def test_fuzzed_set_accepted_exactly_when_valid(capsys: pytest.CaptureFixture[str], parser_once: None,
                                                set_specs: dict[str, tuple[Path, Path]], work: Path,
                                                case: tuple[str, list[str], str]) -> None:
    which, pairs, command = case
    spec_path, trace = set_specs[which]
    params = _params(which)
    values, refusals = expected_outcome(pairs, params)
    if not refusals:
        command = "simulate"  # the other commands run for minutes once the spec is accepted
    argv = COMMANDS[command](spec_path, trace, work / "out") + [f"--set={pair}" for pair in pairs]
    status, out, err = run_cli(capsys, argv)
    if refusals:
        assert status == 2, (pairs, out)
        assert err.startswith(tuple(escaped(r) for r in refusals)) and err.count("\n") == 1, (err, refusals)
        return
    assert status in (0, 1) and err == "", (pairs, err)
    simulate_ok(status, out)
    overrides = {name.strip(): value.strip() for name, value in (pair.split("=", 1) for pair in pairs)}
    spec = load_spec(spec_path, overrides)
    assert {p.name: p.default for p in spec.params if p.name in values} == values


# ---------------------------------------------------------------- the bugs found, one by one


def _csv(work: Path, data: bytes, name: str = "reg.csv") -> Path:
    path = work / name
    path.write_bytes(data)
    return path


@pytest.mark.parametrize(("data", "where", "message"), [
    (b"time_s,emg\r0,0.5\r0.01,0.6\r", "1:11", "a carriage return (CR) without a line feed: a trace's lines end "
                                              "in LF or CR LF (convert the file's line ends)"),
    (b"time_s,emg\n0,0.5\n0.01,0.6\r0.02,0.7\n", "3:9", "a carriage return (CR) without a line feed: a trace's "
                                                          "lines end in LF or CR LF (convert the file's line ends)"),
    (b'time_s,emg\n0,"' + b"1" * 200_000 + b'"\n', "2:1", "not a CSV line: field larger than field limit (131072)"),
])
def test_trace_line_the_csv_module_refuses_is_located(capsys: pytest.CaptureFixture[str], work: Path, data: bytes,
                                                      where: str, message: str) -> None:
    path = _csv(work, data)
    status, _, err = run_cli(capsys, ["simulate", SPEC, "--trace", str(path)])
    assert status == 2 and err.split("\n")[0] == f"{path}:{where}: error: {message}"


def test_value_beyond_float32_is_an_infinite_sample_without_a_warning(work: Path) -> None:
    path = _csv(work, b"time_s,emg,hip_vel_l\n0,1e39,-1e39\n0.01,0.5,1\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        trace = load_trace(_spec(), path, warn=lambda m: None)
    assert trace.values["emg"][0] == np.inf and trace.values["hip_vel_l"][0] == -np.inf
    assert trace.values["emg"][1] == np.float32(0.5)


def test_scale_beyond_float64_is_an_infinite_sample_without_a_warning(work: Path) -> None:
    binding = work / "scale.yaml"
    binding.write_text("binding: 1\ninputs:\n  hip_vel_l: {column: v, scale: 1.0e+308}\n  emg: {column: v, scale: 0}\n",
                       encoding="utf-8")
    path = _csv(work, b"time_s,v\n0,10\n0.01,inf\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        trace = load_trace(_spec(), path, binding, warn=lambda m: None)
    assert list(trace.values["hip_vel_l"]) == [np.inf, np.inf]
    assert trace.values["emg"][0] == 0 and np.isnan(trace.values["emg"][1])  # inf * 0


@pytest.mark.parametrize(("body", "where", "message"), [
    (f"inputs:\n  emg: {{constant: {'9' * 400}}}\n", "3:19", f"input 'emg': constant must be a finite number, not {'9' * 400}"),
    (f"time: {{column: time_s, rate_hz: -{'9' * 400}}}\ninputs:\n  emg: {{constant: 1}}\n", "2:33",
     f"time: rate_hz must be a positive number of samples per second, not -{'9' * 400}"),
    (f"inputs:\n  emg: {{constant: 0x{'f' * 5000}}}\n", "3:19", f"input 'emg': constant must be a finite number, "
                                                               f"not '0x{'f' * 5000}'"),
])
def test_trace_binding_number_out_of_reach_is_located(capsys: pytest.CaptureFixture[str], work: Path, body: str,
                                                      where: str, message: str) -> None:
    binding = work / "huge.yaml"
    binding.write_text("binding: 1\n" + body, encoding="utf-8")
    trace = excerpt(work, "gaitprint_healthy_middle.csv")
    status, _, err = run_cli(capsys, ["simulate", SPEC, "--trace", str(trace), "--binding", str(binding)])
    assert status == 2 and err.split("\n")[0] == f"{binding}:{where}: error: {message}"


def test_binding_not_utf8_is_located_at_the_byte(capsys: pytest.CaptureFixture[str], work: Path) -> None:
    binding = work / "latin1.yaml"
    binding.write_bytes("binding: 1\ndoc: EMG h\u00e9ld\ninputs:\n  emg: {constant: 1}\n".encode("latin-1"))
    trace = excerpt(work, "gaitprint_healthy_middle.csv")
    status, _, err = run_cli(capsys, ["simulate", SPEC, "--trace", str(trace), "--binding", str(binding)])
    assert (status, err.split("\n")[:3]) == (2, [
        f"{binding}:2:11: error: the binding is not UTF-8: byte 0xE9 cannot be decoded (save the file as UTF-8)",
        "  doc: EMG h\ufffdld", "            ^"])


@pytest.mark.parametrize(("body", "where", "message"), [
    (b"can: 1\ndoc: h\xe9ld\n", "2:7", "the CAN binding is not UTF-8: byte 0xE9 cannot be decoded (save the file as UTF-8)"),
    (f"can: 1\ndbc: {fz.DBC}\nbitrate: {'9' * 400}\n".encode(), "3:10", "bitrate is beyond the range of a 64-bit float"),
])
def test_can_binding_defect_is_located(capsys: pytest.CaptureFixture[str], work: Path, body: bytes, where: str,
                                       message: str) -> None:
    binding = work / "can_reg.yaml"
    binding.write_bytes(body)
    status, _, err = run_cli(capsys, ["validate", SPEC, "--can", str(binding)])
    assert status == 2 and f"{binding}:{where}: error: {message}" in err.split("\n")


@pytest.mark.parametrize(("pairs", "message"), [
    (["k_myo=1", "k_myo=2"], "--set k_myo: given twice (k_myo=1 and k_myo=2): give each parameter once"),
    (["=1"], "--set =1: expected NAME=VALUE (no name before '=')"),
    (["k_myo=1_0"], "--set k_myo=1_0: not a number (give one within [0, 40])"),
    (["k_myo=\u0661"], "--set k_myo=\u0661: not a number (give one within [0, 40])"),
    (["k_myo=nan"], "--set k_myo=nan: not a finite number (give one within [0, 40])"),
    (["k_myo=-infinity"], "--set k_myo=-infinity: not a finite number (give one within [0, 40])"),
    (["k_myo=1e400"], "--set k_myo=1e400: beyond the range of a 64-bit float"),
])
def test_set_value_refused_with_its_parameter(capsys: pytest.CaptureFixture[str], pairs: list[str], message: str) -> None:
    argv = ["validate", SPEC] + [f"--set={p}" for p in pairs]
    assert run_cli(capsys, argv)[0::2] == (2, f"error: {message}\n")


def test_set_negative_zero_and_padding_accepted(capsys: pytest.CaptureFixture[str]) -> None:
    status, _, err = run_cli(capsys, ["validate", SPEC, "--set= k_swing = -0 ", "--set=k_myo=4E1"])
    assert (status, err) == (0, "")
    spec = load_spec(DEFAULT_SPEC, {"k_swing": "-0", "k_myo": "4E1"})
    assert {p.name: p.default for p in spec.params if p.name in ("k_swing", "k_myo")} == {"k_swing": 0.0, "k_myo": 40.0}


def test_binding_constant_beyond_the_spec_real_type_is_located(capsys: pytest.CaptureFixture[str], work: Path) -> None:
    binding = work / "const32.yaml"
    binding.write_text("binding: 1\ninputs:\n  emg: {constant: 1.0e+308}\n", encoding="utf-8")
    trace = excerpt(work, "gaitprint_healthy_middle.csv")
    status, _, err = run_cli(capsys, ["simulate", SPEC, "--trace", str(trace), "--binding", str(binding)])
    assert status == 2 and err.split("\n")[0] == (f"{binding}:3:3: error: input 'emg': constant 1e+308 is beyond the "
                                                  "float32 range of carry_assist (largest magnitude 3.402823e+38)")


def test_a_newline_quoted_in_a_message_is_escaped(capsys: pytest.CaptureFixture[str], work: Path) -> None:
    binding = work / "newline_key.yaml"
    binding.write_text("binding: 1\ninputs:\n  emg: {constant: 1}\n? 'a\n\n  b'\n: null\n", encoding="utf-8")
    trace = excerpt(work, "gaitprint_healthy_middle.csv")
    status, _, err = run_cli(capsys, ["simulate", SPEC, "--trace", str(trace), "--binding", str(binding)])
    assert status == 2 and err.split("\n")[0] == (f"{binding}:4:3: error: unknown key 'a\\nb' in binding "
                                                  "(expected one of: binding, doc, inputs, match, reference, time)")
    assert run_cli(capsys, ["validate", SPEC, "--set=k_myo=1\n2"])[0::2] == (
        2, "error: --set k_myo=1\\n2: not a number (give one within [0, 40])\n")
