"""Diagnostics that tell the truth: one message per root error, with severity, source line and
caret; the frontend's limits; numbers beyond the arithmetic's range; YAML 1.1 readings; bytes
that are not UTF-8. Each case checks the exact message, its location and exit status 2."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from gaitspec.backends.c_model import generate_c
from gaitspec.backends.python_model import generate_python
from gaitspec.cli import main
from gaitspec.frontend import LIMITS, load_spec, parse_spec

from .limit_specs import DEEPEST, limit_spec

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = (ROOT / "spec" / "carry_assist.yaml").read_text(encoding="utf-8")


def _loc(text: str, needle: str, nth: int = 1) -> tuple[int, int]:
    """Line and column of the `nth` occurrence of `needle` in `text`."""
    i = -1
    for _ in range(nth):
        i = text.index(needle, i + 1)
    return text.count("\n", 0, i) + 1, i - (text.rfind("\n", 0, i) + 1) + 1


def _validate(tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str | bytes) -> tuple[Path, int, str]:
    path = tmp_path / "spec.yaml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    status = main(["validate", str(path)])
    return path, status, capsys.readouterr().err


def _headers(err: str) -> list[str]:
    return [line for line in err.splitlines() if not line.startswith("  ")]


# -------------------------------------------------------------- one root error, one message


def test_unknown_enum_name_in_the_default_spec_gives_one_message(tmp_path: Path) -> None:
    text = DEFAULT.replace('"framework == foot_sensors"', '"no_such == foot_sensors"', 1)
    assert text != DEFAULT
    path = tmp_path / "carry_assist.yaml"
    path.write_text(text, encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "gaitspec.cli", "validate", str(path)],
                          capture_output=True, text=True, check=False)
    line, col = _loc(text, "no_such")
    source = text.splitlines()[line - 1]
    assert proc.returncode == 2
    assert proc.stderr == (f"{path}:{line}:{col}: error: unknown name 'no_such'\n"
                           f"  {source}\n"
                           f"  {' ' * (col - 1)}^\n")


def test_caret_follows_tabs_in_the_source_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = limit_spec("a > 0").replace('s: "a > 0"', 's: "a >\t\tzz"')
    path, status, err = _validate(tmp_path, capsys, text)
    assert status == 2
    assert err == f"{path}:8:12: error: unknown name 'zz'\n  {text.splitlines()[7]}\n  {' ' * 9}\t\t^\n"


# -------------------------------------------------------------- limits


def _parens(k: int) -> str:
    return "(" * k + "a" + ")" * k + " > 0"


BEYOND = [
    ("90_parentheses", limit_spec(_parens(90)), "(", LIMITS.nesting + 1,
     f"syntax error in expression: more than {LIMITS.nesting} nested parentheses and calls (the limit): "
     "define signals for the inner parts"),
    ("100000_parentheses", limit_spec(_parens(100000)), "(", LIMITS.nesting + 1,
     f"syntax error in expression: more than {LIMITS.nesting} nested parentheses and calls (the limit): "
     "define signals for the inner parts"),
    ("3000_term_sum", limit_spec(" + ".join(["a"] * 3000) + " > 0"), "+", LIMITS.terms,
     f"syntax error in expression: more than {LIMITS.terms} operands in one chain of operators (the limit): "
     "define signals for parts of it"),
    ("3000_implications", limit_spec(" -> ".join(["a > 0"] * 3000)), "->", LIMITS.terms - 1,
     f"syntax error in expression: more than {LIMITS.terms} operands in one chain of operators (the limit): "
     "define signals for parts of it"),
    ("200_nested_if", limit_spec("if a > 0 then " * 200 + "a" + " else a" * 200 + " > 0"), "if", LIMITS.ifs + 1,
     f"syntax error in expression: more than {LIMITS.ifs} nested 'if' (the limit): define signals for the inner choices"),
    ("300_unary_minus", limit_spec("-" * 300 + "a > 0"), "-", LIMITS.prefix + 1,
     f"syntax error in expression: more than {LIMITS.prefix} '-' in a row (the limit)"),
    ("300_not", limit_spec("not " * 300 + "a > 0"), "not", LIMITS.prefix + 1,
     f"syntax error in expression: more than {LIMITS.prefix} 'not' in a row (the limit)"),
    ("array_too_long", limit_spec("a > 0", n=LIMITS.array + 1), f"[{LIMITS.array + 1}]|{LIMITS.array + 1}", 1,
     f"array length must be an integer from 1 to {LIMITS.array} (the limit)"),
    ("deep_syntax_tree", limit_spec("(" * 31 + "a" + (" + a" * 50 + ")") * 31 + " > 0"), "a", 2,
     f"this expression nests more than {LIMITS.depth} levels deep (the limit): define signals for parts of it"),
    ("deep_once_lowered", limit_spec("a * (" * 25 + "sum(f)" + ")" * 25 + " > 0", n=LIMITS.array), "*",
     25 - (LIMITS.depth - LIMITS.array),
     f"this expression nests more than {LIMITS.depth} levels deep once sum() and the detectors are expanded "
     "(the limit): define signals for parts of it"),
    ("yaml_nesting", limit_spec("a > 0") + "invariants: " + "[" * 1000 + "]" * 1000 + "\n", "invariants: |[",
     LIMITS.yaml_depth + 1,
     f"the YAML nests collections more than {LIMITS.yaml_depth} deep"),
]


@pytest.mark.parametrize(("text", "needle", "nth", "message"), [c[1:] for c in BEYOND], ids=[c[0] for c in BEYOND])
def test_beyond_a_limit_is_a_located_error(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                           text: str, needle: str, nth: int, message: str) -> None:
    path, status, err = _validate(tmp_path, capsys, text)
    context, _, needle = needle.rpartition("|")
    start = text.index(context) if context else text.index('s: "') + 4
    line, col = _loc(text[:start].replace(needle, "\0" * len(needle)) + text[start:], needle, nth)
    assert status == 2
    assert _headers(err) == [f"{path}:{line}:{col}: error: {message}"]
    assert "Traceback" not in err and "RecursionError" not in err


def test_limits_are_named_and_documented() -> None:
    doc = (ROOT / "docs" / "spec-reference.md").read_text(encoding="utf-8")
    section = doc.split("## Limits", 1)[1].split("\n## ", 1)[0]
    for name, value in vars(LIMITS).items():
        assert re.search(rf"`{name}`\s*\|\s*{value}\s*\|", section), name


@pytest.mark.parametrize("case", sorted(DEEPEST))
def test_deepest_accepted_spec_compiles_in_python(case: str) -> None:
    spec = parse_spec(DEEPEST[case], "lim.yaml")
    compile(generate_python(spec, "lim.yaml"), f"lim_{case}.py", "exec")


@pytest.mark.skipif(shutil.which("clang") is None, reason="clang is installed by setup.sh; not on this PATH")
@pytest.mark.parametrize("case", sorted(DEEPEST))
def test_deepest_accepted_spec_compiles_with_clang(tmp_path: Path, case: str) -> None:
    spec = parse_spec(DEEPEST[case], "lim.yaml")
    for name, text in generate_c(spec, "lim.yaml").items():
        (tmp_path / name).write_text(text, encoding="utf-8")
    proc = subprocess.run(["clang", "-std=c99", "-ffp-contract=off", "-Wall", "-Wextra", "-c", "lim.c", "-o", "lim.o"],
                          cwd=tmp_path, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr


# -------------------------------------------------------------- numbers beyond range

F32 = "(largest magnitude 3.402823e+38; or give 'real: float64')"
RANGE_CASES = [
    ("range_1e39", limit_spec("a > 0").replace("a: {range: [0, 1]", "a: {range: [0, 1.0e+39]"), "1.0e+39",
     f"range upper bound 1.0e+39 is beyond the float32 range of this spec {F32}"),
    ("range_1e39_as_text", limit_spec("a > 0").replace("a: {range: [0, 1]", "a: {range: [-1e39, 1]"), "-1e39",
     f"range lower bound -1e39 is beyond the float32 range of this spec {F32}"),
    ("literal_1e39", limit_spec("a > 1e39"), "1e39", f"the number 1e39 is beyond the range of float32 {F32}"),
    ("literal_1e400", limit_spec("a > 1e400"), "1e400", "the number 1e400 is beyond the range of a 64-bit float"),
    ("default_1e400", limit_spec("a > p").replace("signals:", "params:\n  p: {range: [0, 1], default: 1.0e+400}\nsignals:"),
     "1.0e+400", "default 1.0e+400 is beyond the range of a 64-bit float"),
    ("literal_1e400_float64", limit_spec("a > 1e400").replace("rate_hz: 100", "rate_hz: 100\nreal: float64"), "1e400",
     "the number 1e400 is beyond the range of a 64-bit float"),
    ("safe_1e39", limit_spec("a > 0").replace("range: [0, 1]}\n", "range: [0, 1], safe: 1.0e+39}\n"), "1.0e+39",
     f"safe 1.0e+39 is beyond the float32 range of this spec {F32}"),
]


@pytest.mark.parametrize(("text", "at", "message"), [c[1:] for c in RANGE_CASES], ids=[c[0] for c in RANGE_CASES])
def test_number_beyond_the_arithmetic_is_located(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                 text: str, at: str, message: str) -> None:
    path, status, err = _validate(tmp_path, capsys, text)
    line, col = _loc(text, at)
    assert status == 2
    assert _headers(err) == [f"{path}:{line}:{col}: error: {message}"]


def test_float64_spec_takes_what_float32_refuses() -> None:
    text = limit_spec("a > 1e39").replace("a: {range: [0, 1]", "a: {range: [0, 1.0e+39]")
    spec = parse_spec(text.replace("rate_hz: 100", "rate_hz: 100\nreal: float64"))
    assert spec.inputs[0].hi == 1e39


# -------------------------------------------------------------- YAML 1.1 readings

YAML_CASES = [
    ("exponent_without_dot", limit_spec("a > 0").replace("fresh_ms: 20}\n  f", "fresh_ms: 1e2}\n  f"), "1e2",
     "fresh_ms must be a number: YAML 1.1 reads 1e2 as text, not a number (a YAML float needs a dot and a signed "
     "exponent): write 100 or 1.0e+2"),
    ("exponent_without_sign", limit_spec("a > 0").replace("range: [0, 1]}\n", "range: [0, 2.5e3]}\n"), "2.5e3",
     "range upper bound must be a number: YAML 1.1 reads 2.5e3 as text, not a number (a YAML float needs a dot and "
     "a signed exponent): write 2500 or 2.5e+3"),
    ("duration_exponent", limit_spec("a > 0").replace("states: [x]", "states: {x: {min_ms: 1e2}}"), "1e2",
     "a duration must be a number of ms or a parameter: YAML 1.1 reads 1e2 as text, not a number (a YAML float "
     "needs a dot and a signed exponent): write 100 or 1.0e+2"),
    ("on_as_state_name", limit_spec("a > 0").replace("{initial: x, states: [x]}", "{initial: x, states: [x, on]}"),
     "on]", "state name must be text, but YAML 1.1 reads unquoted on as the boolean true: quote it (\"on\")"),
    ("off_as_enum_member", limit_spec("a > 0").replace("signals:", "params:\n  p: {enum: [high, off], default: high}\nsignals:"),
     "off", "enum member must be text, but YAML 1.1 reads unquoted off as the boolean false: quote it (\"off\")"),
    ("no_as_initial", limit_spec("a > 0").replace("{initial: x, states: [x]}", "{initial: no, states: [x, \"no\"]}"),
     "no,", "initial must be text, but YAML 1.1 reads unquoted no as the boolean false: quote it (\"no\")"),
    ("yes_as_guard", limit_spec("a > 0").replace("{initial: x, states: [x]}",
                                                 "{initial: x, states: [x, z], transitions: [{from: x, to: z, when: yes}]}"),
     "yes", "YAML 1.1 reads unquoted yes as the boolean true: in an expression, write true or false"),
    ("on_as_range_bound", limit_spec("a > 0").replace("a: {range: [0, 1]", "a: {range: [0, on]"), "on]",
     "range upper bound must be a number, but YAML 1.1 reads unquoted on as the boolean true"),
]


@pytest.mark.parametrize(("text", "at", "message"), [c[1:] for c in YAML_CASES], ids=[c[0] for c in YAML_CASES])
def test_yaml_readings_are_explained(tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, at: str,
                                     message: str) -> None:
    path, status, err = _validate(tmp_path, capsys, text)
    line, col = _loc(text, at)
    assert status == 2
    assert _headers(err) == [f"{path}:{line}:{col}: error: {message}"]


def test_keys_are_names_as_written() -> None:
    # `on:` as a key names the state 'on' (YAML 1.1 would read it as the boolean true)
    text = limit_spec("a > 0").replace("{initial: x, states: [x]}", "{initial: \"on\", states: {on: {}}}")
    assert [s.name for s in parse_spec(text).machines[0].states] == ["on"]


# -------------------------------------------------------------- encodings


def test_bytes_that_are_not_utf8_are_located(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = limit_spec("a > 0").replace("signals:", "signals:\n  # caf\u00e9 au lait")
    data = text.encode("latin-1")
    path, status, err = _validate(tmp_path, capsys, data)
    assert status == 2
    assert err == (f"{path}:8:8: error: the spec is not UTF-8: byte 0xE9 cannot be decoded (save the file as UTF-8)\n"
                   f"    # caf\ufffd au lait\n"
                   f"         ^\n")


def test_bad_byte_after_multibyte_characters_counts_characters(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = limit_spec("a > 0").encode() + "# \u00fc\u00fc ".encode() + b"\xff\n"
    path, status, err = _validate(tmp_path, capsys, data)
    assert status == 2
    assert _headers(err) == [f"{path}:13:6: error: the spec is not UTF-8: byte 0xFF cannot be decoded (save the file as UTF-8)"]


def test_byte_order_mark_is_accepted(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = "\ufeff" + limit_spec("a > zz")
    path, status, err = _validate(tmp_path, capsys, text)
    assert status == 2  # the mark is skipped; columns on the first line are unchanged
    assert _headers(err) == [f"{path}:8:11: error: unknown name 'zz'"]
    assert parse_spec("\ufeff" + limit_spec("a > 0")).name == "lim"


def test_crlf_line_ends_read_as_lf(tmp_path: Path) -> None:
    lf, crlf = tmp_path / "lf.yaml", tmp_path / "crlf.yaml"
    lf.write_bytes(limit_spec("a > 0").encode())
    crlf.write_bytes(limit_spec("a > 0").replace("\n", "\r\n").encode())
    assert load_spec(crlf).source_hash == load_spec(lf).source_hash
