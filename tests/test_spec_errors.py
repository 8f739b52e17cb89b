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


# (id, spec text, text the error must point at, message fragment)
CASES = [
    ("yaml_syntax", edit("states: [a, b]", "states: [a, b"), "transitions", "YAML syntax error"),
    ("missing_version", BASE.replace("gaitspec: 1\n", ""), "name: t", "missing version key"),
    ("wrong_version", edit("gaitspec: 1", "gaitspec: 7"), "7", "unsupported spec format 7"),
    ("unknown_top_key", BASE + "extras: 1\n", "extras", "unknown key 'extras'"),
    ("unknown_name", edit('when: "s1"}', 'when: "s1 and zz"}'), "zz", "unknown name 'zz'"),
    ("guard_not_bool", edit('when: "s1"}', 'when: "x + th"}'), "x + th", "expected a condition"),
    ("slice_bounds", edit('s1: "x > th"', 's1: "sum(f[0:9]) > th"'), "f[0:9]", "slice [0:9] is out of bounds"),
    ("array_as_scalar", edit('s1: "x > th"', 's1: "f > th"'), "f > th", "'f' is an array of 8"),
    ("index_bounds", edit('s1: "x > th"', 's1: "f[8] > th"'), "f[8]", "index 8 is out of bounds"),
    ("unit_compare", edit('s1: "x > th"', 's1: "x > v"'), "> v", "unit mismatch in comparison '>': N vs deg/s"),
    ("unit_sum", edit('s1: "x > th"', 's1: "x + v > th"'), "+ v", "unit mismatch in '+': N vs deg/s"),
    ("default_out_of_range", edit("default: 50", "default: 500"), "default: 500|500", "default 500 is outside the range [0, 100]"),
    ("duplicate_state", edit("states: [a, b]", "states: [a, b, a]"), "a]", "duplicate state 'a'"),
    ("missing_initial", edit("    initial: a\n", ""), "m:\n", "has no 'initial' state"),
    ("initial_not_state", edit("initial: a", "initial: c"), "c\n", "initial state 'c' is not one of the states"),
    ("causality_cycle",
     edit("outputs:", "  n:\n    initial: p\n    states: [p, q]\n    transitions:\n"
          "      - {from: p, to: q, when: \"m.b\"}\noutputs:").replace('when: "s1"}', 'when: "s1 and n.q"}'),
     "m:\n", "causality cycle between machines: m -> n -> m"),
    ("unknown_target_state", edit("to: b,", "to: zzz,"), "zzz", "unknown state 'zzz'"),
    ("duplicate_key", edit("  th: {unit", "  x: {unit: N, range: [0, 1], fresh_ms: 5}\n  th: {unit").replace(
        "params:\n  x:", "params:\n  x:"), "x: {unit: N, range: [0, 1]", "'x' is already defined as a input"),
    ("yaml_duplicate_mapping_key", edit("  s1: \"x > th\"", "  s1: \"x > th\"\n  s1: \"x < th\""), "s1: \"x < th\"", "duplicate key 's1'"),
    ("enum_unknown_member", edit('s1: "x > th"', 's1: "mode == three"'), "three", "compare enum parameter 'mode' with one of its members"),
    ("stateful_in_guard", edit('when: "s1"}', 'when: "prev(s1)"}'), "prev(s1)", "prev() keeps state between ticks"),
    ("signal_used_before_defined", edit('s1: "x > th"', 's0: "s1"\n  s1: "x > th"'), "s1\"\n", "signal 's1' is defined later"),
    ("output_in_guard", edit('when: "s1"}', 'when: "y > 0"}'), "y > 0", "output 'y' is computed after the machines step"),
    ("unknown_function", edit('s1: "x > th"', 's1: "sqrt(x) > th"'), "sqrt", "unknown function 'sqrt'"),
    ("wrong_arity", edit('s1: "x > th"', 's1: "clamp(x, 0) > th"'), "clamp", "clamp() takes 3 arguments, got 2"),
    ("bad_unit", edit("unit: deg/s", "unit: deg//s"), "deg//s", "bad unit 'deg//s'"),
    ("range_inverted", edit("range: [0, 100], default", "range: [100, 0], default"), "[100, 0]", "lower bound 100 is above the upper bound 0"),
    ("reserved_name", edit("  s1: \"x > th\"", "  s1: \"x > th\"\n  switch: \"x > th\""), "switch", "'switch' is a reserved word"),
    ("expression_syntax", edit('s1: "x > th"', 's1: "x > > th"'), "> th\"", "syntax error in expression: expected a value but found '>'"),
    ("missing_fresh_ms", edit("x: {unit: N, range: [0, 100], fresh_ms: 20}", "x: {unit: N, range: [0, 100]}"), "x: {", "needs 'fresh_ms'"),
    ("not_of_number", edit('when: "not s1"}', 'when: "not x"}'), "x\"}", "'not' needs a condition, but got real"),
    ("ramp_shape_unknown", edit("range: [0, 1]}", "range: [0, 1], ramp: {shape: wobbly, on_ms: 10, off_ms: 10}}"), "wobbly", "unknown ramp shape 'wobbly'"),
    ("duration_wrong_unit", edit("states: [a, b]", "states: {a: {min_ms: th}, b: {}}"), "th}", "used as a duration must be real with unit ms"),
    ("output_unit_mismatch", edit('y: {expr: "if m.b then 1 else 0", range: [0, 1]}', 'y: {expr: "x", unit: Nm, range: [0, 1]}'), "x\", unit", "declared in Nm but its expression is in N"),
    ("chained_comparison", edit('s1: "x > th"', 's1: "0 < x < th"'), "< th", "comparisons do not chain"),
    ("settled_not_ramped", BASE + "invariants:\n  - \"settled(y)\"\n", "y)", "has no ramp"),
    ("enum_in_arithmetic", edit('s1: "x > th"', 's1: "mode + 1 > 0"'), "s1: |mode", "can only be compared with one of its members"),
    ("own_output_key_in_guard",
     edit("    initial: a\n", "    initial: a\n    out: {g: 1}\n").replace('when: "s1"}', 'when: "m.g > 0"}'),
     "m.g > 0", "its own guards and state outputs cannot read it"),
    ("age_suffix_name", edit("  x: {unit: N", "  x_age_ms: {unit: \"1\", range: [0, 1], fresh_ms: 5}\n  x: {unit: N"),
     "x_age_ms", "ends in '_age_ms'"),
    ("if_branch_types", edit('s1: "x > th"', 's1: "if x > th then 1 else x > 0"'), "if x", "the two branches of 'if' differ in type"),
]


def _expected_loc(text: str, at: str) -> tuple[int, int]:
    context, _, sub = at.rpartition("|")
    i = text.index(context) if context else 0
    i = text.index(sub, i)
    line = text.count("\n", 0, i) + 1
    col = i - (text.rfind("\n", 0, i) + 1) + 1
    return line, col


@pytest.mark.parametrize(("case", "text", "at", "fragment"), CASES, ids=[c[0] for c in CASES])
def test_bad_spec_is_located(tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str, text: str, at: str, fragment: str) -> None:
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    status = main(["validate", str(path)])
    err = capsys.readouterr().err
    assert status == 2
    first = err.splitlines()[0]
    line, col = _expected_loc(text, at)
    if case in ("missing_version",):
        line, col = 1, 1  # the whole document
    if case == "yaml_syntax":
        assert first.startswith(f"{path}:{line}:"), first
    else:
        assert first.startswith(f"{path}:{line}:{col}: "), (first, line, col)
    assert fragment in first, first
    assert "Traceback" not in err


def test_enough_distinct_cases() -> None:
    assert len({c[3] for c in CASES}) >= 25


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
    assert "cannot read the spec" in capsys.readouterr().err
    good = tmp_path / "good.yaml"
    good.write_text(BASE)
    assert main(["validate", str(good), "--set", "th=1000"]) == 2
    assert "--set th=1000: outside the range [0, 100]" in capsys.readouterr().err
    assert main(["validate", str(good), "--set", "mode=three"]) == 2
    assert "expected one of one, two" in capsys.readouterr().err
    assert main(["validate", str(good), "--set", "nope=1"]) == 2
    assert "no such parameter" in capsys.readouterr().err


def test_expressions_never_reach_eval(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # Python that eval() would run is just a syntax error to the expression grammar.
    text = edit('s1: "x > th"', 's1: "__import__(\'os\').system(\'true\') > 0"')
    path = tmp_path / "evil.yaml"
    path.write_text(text)
    assert main(["validate", str(path)]) == 2
    assert "syntax error in expression" in capsys.readouterr().err
