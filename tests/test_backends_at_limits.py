"""Both backends compile, and agree, on every spec the frontend accepts, up to its limits.

Expressions at the frontend's limits (gaitspec.frontend.LIMITS: operands in one chain, array
size for sum(), `if` nested in `if`, prefix operators, nested parentheses) once made CPython
refuse the generated model ("too many nested parentheses", at 200) and could reach clang's
bracket depth (256). The backends print chains flat, so neither is approached: each spec here
is compiled by gcc and clang with warnings as errors, its Python model is compiled, and the two
run the same trace to identical states and output bits. Spec names that would shadow a header
or module are refused with a located error, and a spec path with `*/` stays inside its comment.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from gaitspec import ir
from gaitspec.backends.c_model import generate_c, write_c
from gaitspec.backends.python_model import generate_python
from gaitspec.cli import main
from gaitspec.errors import SpecError
from gaitspec.frontend import LIMITS
from gaitspec.sim.native.cbridge import first_difference, run_c
from gaitspec.sim.traces.runner import run_python

from .conftest import make_trace, spec_from

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion", "-Wdouble-promotion", "-Wshadow",
          "-ffp-contract=off", "-O1"]
COMPILERS = [c for c in ("gcc", "clang") if shutil.which(c)]
N = LIMITS.array

_BASE = """gaitspec: 1
name: deep
rate_hz: 100
inputs:
  x: {{range: [-1, 1], fresh_ms: 10}}
  a: {{shape: [{n}], range: [0, 1], fresh_ms: 10}}
signals:
  s: "{expr}"
machines:
  m:
    initial: lo
    states: [lo, hi]
    transitions:
      - {{from: lo, to: hi, when: "{guard}"}}
      - {{from: hi, to: lo, when: "x < 0"}}
outputs:
  y: {{expr: "s", range: [-1000000, 1000000]}}
"""


def _nested_parens(depth: int) -> str:
    """((((x + 0.5) * 0.5 + 0.5) * 0.5 ...)): each level needs its parentheses in C and Python."""
    e = "x"
    for _ in range(depth - 1):
        e = f"({e} + 0.5) * 0.5"
    return e


CASES = {
    "sum over the largest array": (f"sum(a[0:{N}])", "x > 0"),
    "longest chain of terms": (" + ".join(["x"] * LIMITS.terms), "x > 0"),
    "longest chain of and": ("x", " and ".join(["x > 0"] * (LIMITS.terms // 2))),  # two operands each
    "ifs nested in then": ("if x > 0 then " * LIMITS.ifs + "x" + " else 1" * LIMITS.ifs, "x > 0"),
    "ifs nested in else": ("if x > 0.5 then 1 else " * LIMITS.ifs + "x", "x > 0"),
    "prefix minus": ("- " * LIMITS.prefix + "x", "x > 0"),
    "prefix not": ("x", "not " * LIMITS.prefix + "(x > 0)"),
    "nested parentheses": (_nested_parens(LIMITS.nesting - 1), "x > 0"),
}


def _spec(case: str) -> ir.Spec:
    expr, guard = CASES[case]
    return spec_from(_BASE.format(n=N, expr=expr, guard=guard), "deep.yaml")


@pytest.mark.parametrize("case", sorted(CASES))
def test_specs_at_the_limits_compile_in_c(tmp_path: Path, case: str) -> None:
    write_c(_spec(case), tmp_path, "deep.yaml")
    source = (tmp_path / "deep.c").read_text()
    assert max(len(line) for line in source.splitlines()) <= 120
    for cc in COMPILERS:
        res = subprocess.run([cc, *STRICT, "-c", str(tmp_path / "deep.c"), "-o", str(tmp_path / "deep.o")],
                             capture_output=True, text=True)
        assert res.returncode == 0 and not res.stderr, f"{cc}: {res.stderr[:2000]}"


@pytest.mark.parametrize("case", sorted(CASES))
def test_specs_at_the_limits_compile_in_python_and_agree_with_c(case: str) -> None:
    spec = _spec(case)
    compile(generate_python(spec, "deep.yaml"), "deep.py", "exec")
    rng = np.random.default_rng(7)
    ticks = 120
    x = np.concatenate([rng.uniform(-1.2, 1.2, ticks - 4), [np.nan, np.inf, -0.0, 0.0]])
    trace = make_trace(spec, {"x": x, "a": rng.uniform(0, 1, (ticks, N))})
    py, c = run_python(spec, trace), run_c(spec, trace)
    assert first_difference(spec, py, c) is None
    assert np.array_equal(py.outputs["y"].view(np.int64), c.outputs["y"].view(np.int64))


def test_prefix_pairs_cancel_in_both_backends() -> None:
    spec = _spec("prefix minus")
    source = generate_c(spec, "deep.yaml")["deep.c"]
    assert "const float sig__s = in->x;" in source  # an even number of minus signs: the value itself
    assert "sig_s = in_x  #" in generate_python(spec, "deep.yaml")


# ---------------------------------------------------------------- names


_NAMED = """gaitspec: 1
name: {name}
rate_hz: 100
inputs:
  x: {{range: [0, 1], fresh_ms: 10}}
machines:
  m: {{initial: a, states: [a]}}
outputs:
  y: {{expr: "x", range: [0, 1]}}
"""


@pytest.mark.parametrize("name, shadowed", [("stdint", "C header <stdint.h>"), ("stdbool", "C header <stdbool.h>"),
                                            ("numpy", "Python module 'numpy'"),
                                            ("typing", "Python module 'typing'")])
def test_spec_names_that_shadow_a_header_or_module_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                               name: str, shadowed: str) -> None:
    path = tmp_path / f"{name}.yaml"
    path.write_text(_NAMED.format(name=name))
    with pytest.raises(SpecError, match="shadows"):
        generate_c(spec_from(_NAMED.format(name=name), str(path)), f"{name}.yaml")
    for command in (["validate", str(path)], ["generate", str(path), "--c-dir", str(tmp_path / "c")]):
        assert main(command) == 2
        err = capsys.readouterr().err
        assert f"{path}:2:7:" in err and shadowed in err and "Traceback" not in err, err
    assert not (tmp_path / "c").exists()


def test_a_spec_path_with_a_comment_end_stays_in_its_comment(tmp_path: Path) -> None:
    spec = spec_from(_NAMED.format(name="odd"), "x.yaml")
    weird = 'specs/*/o"dd\\ */x.yaml'
    files = generate_c(spec, weird)
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    res = subprocess.run(["gcc", *STRICT, "-c", str(tmp_path / "odd.c"), "-o", str(tmp_path / "odd.o")],
                         capture_output=True, text=True)
    assert res.returncode == 0 and not res.stderr, res.stderr
    compile(generate_python(spec, weird), "odd.py", "exec")


def test_a_bool_input_compared_with_a_bool_is_normalised_first() -> None:
    """`enable == b` on a byte of 2 must read 2 as true, as the Python model's bool(2) does."""
    text = _NAMED.format(name="cmp").replace("x: {range: [0, 1], fresh_ms: 10}",
                                             "x: {range: [0, 1], fresh_ms: 10}\n  e: {type: bool, fresh_ms: 10}")
    text = text.replace("m: {initial: a, states: [a]}", """m:
    initial: a
    states: [a, b]
    transitions:
      - {from: a, to: b, when: "e == (x > 0.5)"}""")
    source = generate_c(spec_from(text, "cmp.yaml"), "cmp.yaml")["cmp.c"]
    assert "in->e != 0u == " in source or "(in->e != 0u) == " in source, source


_MODEL_NAMES = """gaitspec: 1
name: shadow
rate_hz: 100
inputs:
  x: {range: [0, 1], fresh_ms: 10}
params:
  thr: {range: [0, 1], default: 0.5}
machines:
  started:
    initial: a
    states: [a, b]
    transitions:
      - {from: a, to: b, when: "x > thr"}
      - {from: b, to: a, when: "x < thr"}
  lp: {initial: a, states: [a]}
outputs:
  y: {expr: "if started.b then x else 0", range: [0, 1]}
"""


def test_machines_named_like_the_models_own_state_run_in_both_backends() -> None:
    """The reference model keeps its first-tick flag, slots and ramps under `_` names, which no
    spec name can take: machines named `started` or `lp` once overwrote them."""
    spec = spec_from(_MODEL_NAMES, "shadow.yaml")
    trace = make_trace(spec, {"x": np.linspace(0.0, 1.0, 60)})
    py, c = run_python(spec, trace), run_c(spec, trace)
    assert first_difference(spec, py, c) is None
    assert set(py.states["started"]) == {0, 1}


def test_a_parameter_that_would_hide_the_models_setter_is_refused(tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "shadow.yaml"
    path.write_text(_MODEL_NAMES.replace("thr", "set"))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:7:3:" in err and "Params.set()" in err and "Traceback" not in err, err
