"""Every malformed spec gets `FILE:LINE:COL: message`, exit status 2 and no traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from gaitspec.cli import main

BASE = """\
gaitspec: 1
name: t
rate_hz: 100
inputs:
  x: {unit: N, range: [0, 100], fresh_ms: 20}
  v: {unit: deg/s, range: [-500, 500], fresh_ms: 20}
  f: {shape: [8], unit: N, range: [0, 3000], fresh_ms: 20}
params:
  th: {unit: N, range: [0, 100], default: 50}
  mode: {enum: [one, two], default: one}
  wait: {unit: ms, range: [0, 100], default: 20}
signals:
  s1: "x > th"
machines:
  m:
    initial: a
    states: [a, b]
    transitions:
      - {from: a, to: b, when: "s1"}
      - {from: b, to: a, when: "not s1"}
outputs:
  y: {expr: "if m.b then 1 else 0", range: [0, 1]}
"""


def edit(old: str, new: str) -> str:
    assert old in BASE, old
    return BASE.replace(old, new, 1)


# (id, spec text, text the error must point at, the whole message: the only one)
CASES = [
    ("yaml_syntax", edit("states: [a, b]", "states: [a, b"), "transitions|:", "YAML syntax error: did not find expected ',' or ']'"),
    ("missing_version", BASE.replace("gaitspec: 1\n", ""), "", "missing version key 'gaitspec: 1' at the top"),
    ("wrong_version", edit("gaitspec: 1", "gaitspec: 7"), "7", "unsupported spec format 7 (this gaitspec reads 1)"),
    ("unknown_top_key", BASE + "extras: 1\n", "extras", "unknown key 'extras' in the spec (expected one of: doc, gaitspec, inputs, invariants, machines, name, outputs, params, rate_hz, real, safety, signals)"),
    ("unknown_name", edit('when: "s1"}', 'when: "s1 and zz"}'), "zz", "unknown name 'zz'"),
    ("guard_not_bool", edit('when: "s1"}', 'when: "x + th"}'), "x + th", "expected a condition (bool) here, but the expression is real"),
    ("slice_bounds", edit('s1: "x > th"', 's1: "sum(f[0:9]) > th"'), "f[0:9]", "slice [0:9] is out of bounds or empty for 'f' of shape [8]"),
    ("array_as_scalar", edit('s1: "x > th"', 's1: "f > th"'), "f > th", "'f' is an array of 8: index it (f[0]) or sum a slice (sum(f[0:8]))"),
    ("index_bounds", edit('s1: "x > th"', 's1: "f[8] > th"'), "f[8]", "index 8 is out of bounds for 'f' of shape [8]"),
    ("unit_compare", edit('s1: "x > th"', 's1: "x > v"'), "> v", "unit mismatch in comparison '>': N vs deg/s"),
    ("unit_sum", edit('s1: "x > th"', 's1: "x + v > th"'), "+ v", "unit mismatch in '+': N vs deg/s"),
    ("default_out_of_range", edit("default: 50", "default: 500"), "default: 500|500", "default 500 is outside the range [0, 100]"),
    ("duplicate_state", edit("states: [a, b]", "states: [a, b, a]"), "a]", "duplicate state 'a' (first at column 14)"),
    ("missing_initial", edit("    initial: a\n", ""), "m:\n", "machine 'm' has no 'initial' state"),
    ("initial_not_state", edit("initial: a", "initial: c"), "c\n", "initial state 'c' is not one of the states of 'm': ['a', 'b']"),
    ("causality_cycle",
     edit("outputs:", "  n:\n    initial: p\n    states: [p, q]\n    transitions:\n"
          "      - {from: p, to: q, when: \"m.b\"}\noutputs:").replace('when: "s1"}', 'when: "s1 and n.q"}'),
     "m:\n", "causality cycle between machines: m -> n -> m"),
    ("unknown_target_state", edit("to: b,", "to: zzz,"), "zzz", "unknown state 'zzz' in machine 'm' (states: a, b)"),
    ("duplicate_key", edit("  th: {unit", "  x: {unit: N, range: [0, 1], fresh_ms: 5}\n  th: {unit").replace(
        "params:\n  x:", "params:\n  x:"), "x: {unit: N, range: [0, 1]", "'x' is already defined as an input at line 5"),
    ("yaml_duplicate_mapping_key", edit("  s1: \"x > th\"", "  s1: \"x > th\"\n  s1: \"x < th\""), "s1: \"x < th\"", "duplicate key 's1' (first defined at line 13)"),
    ("enum_unknown_member", edit('s1: "x > th"', 's1: "mode == three"'), "three", "compare enum parameter 'mode' with one of its members: one, two"),
    ("stateful_in_guard", edit('when: "s1"}', 'when: "prev(s1)"}'), "prev(s1)", "prev() keeps state between ticks and is only allowed in signals: define a signal for it"),
    ("signal_used_before_defined", edit('s1: "x > th"', 's0: "s1"\n  s1: "x > th"'), "s1\"\n", "signal 's1' is defined later: a signal may only use those above it"),
    ("signal_uses_itself", edit('s1: "x > th"', 's1: "s1 or x > th"'), "s1 or", "signal 's1' refers to itself: a signal may only use those above it"),
    ("output_uses_itself", edit('"if m.b then 1 else 0"', '"if m.b then y else 0"'), "y else", "output 'y' refers to itself: an output may only use those above it"),
    ("output_in_guard", edit('when: "s1"}', 'when: "y > 0"}'), "y > 0", "output 'y' is computed after the machines step: only outputs and invariants may read it"),
    ("unknown_function", edit('s1: "x > th"', 's1: "sqrt(x) > th"'), "sqrt", "unknown function 'sqrt' (have: abs, clamp, crosses_down, crosses_up, falling, held, lowpass, max, min, peak, prev, rising, settled, sum, valid)"),
    ("wrong_arity", edit('s1: "x > th"', 's1: "clamp(x, 0) > th"'), "clamp", "clamp() takes 3 arguments, got 2"),
    ("bad_unit", edit("unit: deg/s", "unit: deg//s"), "deg//s", "bad unit 'deg//s': expected a unit symbol at '/s'"),
    ("range_inverted", edit("range: [0, 100], default", "range: [100, 0], default"), "[100, 0]", "range lower bound 100 is above the upper bound 0"),
    ("reserved_name", edit("  s1: \"x > th\"", "  s1: \"x > th\"\n  switch: \"x > th\""), "switch", "signal 'switch' is a reserved word"),
    ("expression_syntax", edit('s1: "x > th"', 's1: "x > > th"'), "> th\"", "syntax error in expression: expected a value but found '>'"),
    ("missing_fresh_ms", edit("x: {unit: N, range: [0, 100], fresh_ms: 20}", "x: {unit: N, range: [0, 100]}"), "x: {", "input 'x' needs 'fresh_ms' (its freshness deadline)"),
    ("not_of_number", edit('when: "not s1"}', 'when: "not x"}'), "x\"}", "'not' needs a condition, but got real"),
    ("ramp_shape_unknown", edit("range: [0, 1]}", "range: [0, 1], ramp: {shape: wobbly, on_ms: 10, off_ms: 10}}"), "wobbly", "unknown ramp shape 'wobbly' (expected none, linear, smoothstep, minjerk, cosine or an enum parameter)"),
    ("duration_wrong_unit", edit("states: [a, b]", "states: {a: {min_ms: th}, b: {}}"), "th}", "parameter 'th' used as a duration must be real with unit ms"),
    ("output_unit_mismatch", edit('y: {expr: "if m.b then 1 else 0", range: [0, 1]}', 'y: {expr: "x", unit: Nm, range: [0, 1]}'), "x\", unit", "output 'y' is declared in Nm but its expression is in N"),
    ("chained_comparison", edit('s1: "x > th"', 's1: "0 < x < th"'), "< th", "syntax error in expression: comparisons do not chain: use 'and'"),
    ("settled_not_ramped", BASE + "invariants:\n  - \"settled(y)\"\n", "y)", "output 'y' has no ramp, so settled() does not apply"),
    ("enum_in_arithmetic", edit('s1: "x > th"', 's1: "mode + 1 > 0"'), "s1: |mode", "enum parameter 'mode' can only be compared with one of its members (one, two)"),
    ("own_output_key_in_guard",
     edit("    initial: a\n", "    initial: a\n    out: {g: 1}\n").replace('when: "s1"}', 'when: "m.g > 0"}'),
     "m.g > 0", "'m.g' is the value in the state after this machine's transition: its own guards and state outputs cannot read it"),
    ("age_suffix_name", edit("  x: {unit: N", "  x_age_ms: {unit: \"1\", range: [0, 1], fresh_ms: 5}\n  x: {unit: N"),
     "x_age_ms", "input name 'x_age_ms' ends in '_age_ms', which names the age of an input in traces and C"),
    ("if_branch_types", edit('s1: "x > th"', 's1: "if x > th then 1 else x > 0"'), "if x", "the two branches of 'if' differ in type (real and bool)"),
    ("source_unknown_input", BASE + "safety:\n  sources:\n    g: [x, [v, q]]\n", "q]", "source group 'g' names unknown input 'q'"),
    ("source_input_twice", BASE + "safety:\n  sources:\n    g: [x, [v, x]]\n", "v, |x", "input 'x' is twice in source group 'g' (first at column 9)"),
    ("source_one_alternative", BASE + "safety:\n  sources:\n    g: [[x, v]]\n", "g: |[[", "source group 'g' has one alternative: a group needs at least two"),
    ("source_empty_alternative", BASE + "safety:\n  sources:\n    g: [x, []]\n", "x, |[]", "an alternative of source group 'g' is an empty list: give an input or a list of inputs"),
    ("rate_when_reads_signal", BASE + "safety:\n  max_rate:\n    y: {limit: 5, when: \"mode == two or s1\"}\n", "or |s1",
     "a max_rate 'when' reads only enum and bool parameters (it selects the configurations the bound holds in), "
     "not signal 's1' (write the parameter comparison itself)"),
    ("rate_when_reads_real_param", BASE + "safety:\n  max_rate:\n    y: {limit: 5, when: \"th > 3\"}\n", "limit: 5, when: \"|th",
     "a max_rate 'when' reads only enum and bool parameters (it selects the configurations the bound holds in), "
     "not the real parameter 'th'"),
    ("rate_entry_unknown_key", BASE + "safety:\n  max_rate:\n    y: {limit: 5, if: \"mode == two\"}\n", "if:",
     "unknown key 'if' in max_rate of 'y' (expected one of: limit, when)"),
]


def _expected_loc(text: str, at: str) -> tuple[int, int]:
    context, _, sub = at.rpartition("|")
    i = text.index(context) if context else 0
    i = text.index(sub, i)
    line = text.count("\n", 0, i) + 1
    col = i - (text.rfind("\n", 0, i) + 1) + 1
    return line, col


def headers(err: str) -> list[str]:
    """The `FILE:LINE:COL: severity: message` lines of the CLI's standard error (each is
    followed by the source line and a caret line)."""
    return [line for line in err.splitlines() if not line.startswith("  ")]


@pytest.mark.parametrize(("case", "text", "at", "message"), CASES, ids=[c[0] for c in CASES])
def test_bad_spec_is_located(tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str, text: str, at: str, message: str) -> None:
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    status = main(["validate", str(path)])
    err = capsys.readouterr().err
    assert status == 2
    line, col = _expected_loc(text, at)
    assert headers(err) == [f"{path}:{line}:{col}: error: {message}"]
    assert "Traceback" not in err


# One root error, one message: each of these breaks a declaration that others use, and only
# the broken declaration is reported (its uses are silent, as rustc and clang do).
POISON_CASES = [
    ("bad_input_poisons_uses", edit("x: {unit: N, range: [0, 100], fresh_ms: 20}", "x: {unit: N, range: [0, 100], fresh: 20}"),
     [("fresh", "unknown key 'fresh' in input 'x' (expected one of: doc, fresh_ms, range, shape, type, unit)")]),
    ("bad_param_poisons_uses", edit("default: 50", "default: fifty"),
     [("fifty", "default must be a number, not 'fifty'")]),
    ("bad_signal_poisons_guards", edit('s1: "x > th"', 's1: "x > nope"'), [("nope", "unknown name 'nope'")]),
    ("bad_machine_poisons_outputs", edit("initial: a", "initial: z"),
     [("z\n", "initial state 'z' is not one of the states of 'm': ['a', 'b']")]),
    ("bad_output_poisons_invariants", BASE.replace('"if m.b then 1 else 0"', '"if m.b then 1 else q"') + "invariants:\n  - \"y >= 0\"\n",
     [("q\"", "unknown name 'q'")]),
    ("two_independent_errors", edit('s1: "x > th"', 's1: "x > nope"').replace("to: b,", "to: zzz,"),
     [("nope", "unknown name 'nope'"), ("zzz", "unknown state 'zzz' in machine 'm' (states: a, b)")]),
    ("later_signal_named_by_declaration_order", edit('s1: "x > th"', 's0: "x > nope"\n  s2: "s3"\n  s3: "s0"\n  s1: "x > th"'),
     [("nope", "unknown name 'nope'"), ("s2: |s3", "signal 's3' is defined later: a signal may only use those above it")]),
]


@pytest.mark.parametrize(("case", "text", "expected"), POISON_CASES, ids=[c[0] for c in POISON_CASES])
def test_one_root_error_one_message(tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str, text: str,
                                    expected: list[tuple[str, str]]) -> None:
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    assert main(["validate", str(path)]) == 2
    want = [f"{path}:{line}:{col}: error: {m}" for at, m in expected for line, col in [_expected_loc(text, at)]]
    assert headers(capsys.readouterr().err) == want


def test_enough_distinct_cases() -> None:
    assert len({c[3] for c in CASES}) == len(CASES) >= 40


@pytest.mark.parametrize("case", ["unknown_name", "yaml_syntax", "causality_cycle"])
def test_cli_process_exits_2_without_traceback(tmp_path: Path, case: str) -> None:
    text = next(c[1] for c in CASES if c[0] == case)
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    proc = subprocess.run([sys.executable, "-m", "gaitspec.cli", "validate", str(path)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert str(path) in proc.stderr
    assert "Traceback" not in proc.stderr


def test_missing_file_and_bad_override(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(tmp_path / "nope.yaml")]) == 2
    assert capsys.readouterr().err == f"error: {tmp_path / 'nope.yaml'}: cannot read the spec: No such file or directory\n"
    good = tmp_path / "good.yaml"
    good.write_text(BASE)
    assert main(["validate", str(good), "--set", "th=1000"]) == 2
    assert capsys.readouterr().err == "error: --set th=1000: outside the range [0, 100]\n"
    assert main(["validate", str(good), "--set", "mode=three"]) == 2
    assert capsys.readouterr().err == "error: --set mode=three: expected one of one, two\n"
    assert main(["validate", str(good), "--set", "nope=1"]) == 2
    assert capsys.readouterr().err == "error: --set nope: no such parameter (have: th, mode, wait)\n"


def test_expressions_never_reach_eval(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # Python that eval() would run is just a syntax error to the expression grammar.
    text = edit('s1: "x > th"', 's1: "__import__(\'os\').system(\'true\') > 0"')
    path = tmp_path / "evil.yaml"
    path.write_text(text)
    assert main(["validate", str(path)]) == 2
    assert headers(capsys.readouterr().err) == [f"{path}:13:19: error: syntax error in expression: unexpected character '''"]
