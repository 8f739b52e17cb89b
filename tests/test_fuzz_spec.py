"""Fuzzing the spec frontend and both backends with hostile spec files (tests/fuzz_specs.py).

The oracles, for every case: no exception but a located rejection. A rejection is a SpecErrors
(or, from the file reader and the backends' name checks, a SpecError) whose every message names
the spec file, a line of it and a column; `gaitspec validate` on the same file (in-process, one
case in CLI_EVERY) exits with 2 and prints no traceback. A spec the frontend accepts and both
backends generate is accepted: its C must compile with gcc -std=c99 -Wall -Wextra -Wpedantic
-Wconversion -Werror and agree with its Python model bit for bit on a random trace.

Compiling is the cost, so the accepted specs of a test are kept (one per distinct generated C:
comments, line citations and the spec hash do not count) with a trace and parameters drawn for
them, and compiled after the campaign, 16 specs to one cffi extension (their sources in parallel).

GAITSPEC_SPEC_FUZZ_CASES (default 3000) is the number of cases of the three tests together; a
long campaign is `GAITSPEC_SPEC_FUZZ_CASES=100000 python3 -m pytest -q -s tests/test_fuzz_spec.py`.
Each test prints its counts (cases, accepted, distinct C compiled, rejected) with `-s`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, note, settings
from hypothesis import strategies as st

from gaitspec import ir
from gaitspec.backends.c_model import generate_c
from gaitspec.backends.python_model import generate_python
from gaitspec.cli import main
from gaitspec.errors import SpecError, SpecErrors
from gaitspec.frontend import load_spec
from gaitspec.sim.native.cbridge import build_many, first_difference, run_c
from gaitspec.sim.traces.runner import run_python
from gaitspec.sim.traces.trace import Trace

from .c_diff_strategies import _AGES as AGES
from .c_diff_strategies import _fill as fill
from .c_diff_strategies import _special as special
from .c_diff_strategies import trace_csv
from .fuzz_specs import Case, expression_specs, mutated_specs, random_yaml

CASES = int(os.environ.get("GAITSPEC_SPEC_FUZZ_CASES", "3000"))
CLI_EVERY = 20  # one case in this many also goes through `gaitspec validate`
BATCH = 16  # accepted specs per compiled extension
STRICT = ["-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Werror"]  # with the bridge's -std=c99 -O2
TRACE_TICKS = 120
# The examples parse a spec file each (5-40 ms) and draw a trace for an accepted one: slower
# than hypothesis expects of a draw, and that is the work under test.
FUZZ = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
                derandomize=False)


@dataclass
class Accepted:
    spec: ir.Spec
    case: Case
    seed: int  # of its parameters and trace, made when it is compiled

    def params(self) -> dict[str, Any]:
        """Values within range for a random subset of the parameters."""
        rng = np.random.default_rng(self.seed)
        out: dict[str, Any] = {}
        for p in self.spec.params:
            if rng.integers(0, 4) == 0:
                continue  # the default
            if p.kind is ir.Ty.ENUM:
                out[p.name] = int(rng.integers(0, len(p.members)))
            elif p.kind is ir.Ty.BOOL:
                out[p.name] = bool(rng.integers(0, 2))
            else:
                out[p.name] = float(rng.choice([p.lo, p.hi, p.default, p.lo + (p.hi - p.lo) * rng.random()]))
        return out

    def trace(self) -> Trace:
        """Segments of waves, pulses, holds at boundary and non-finite values and noise, with fresh,
        borderline and stale ages, as the differential tests draw them (tests/c_diff_strategies.py)."""
        rng = np.random.default_rng(self.seed + 1)
        spec = self.spec
        values = {i.name: np.zeros((TRACE_TICKS,) if i.size is None else (TRACE_TICKS, i.size)) for i in spec.inputs}
        ages = {i.name: np.zeros(TRACE_TICKS, dtype=np.uint32) for i in spec.inputs}
        t0 = 0
        while t0 < TRACE_TICKS:
            n = min(int(rng.integers(1, TRACE_TICKS // 2)), TRACE_TICKS - t0)
            seg = {"len": n, "seed": int(rng.integers(0, 2**16)), "period": int(rng.integers(4, 150)),
                   "amp": float(rng.choice([0.02, 0.05, 0.3, 0.6, 1.0, 1.2])), "inputs": [
                       {"kind": str(rng.choice(["walk", "pulse", "hold", "noise", "ramp"])),
                        "hold": float(rng.choice(special(i))) if i.kind is ir.Ty.REAL else float(rng.integers(0, 2)),
                        "age": str(rng.choice(AGES))} for i in spec.inputs]}
            fill(spec, seg, t0, n, values, ages)
            t0 += n
        return Trace(spec.rate_hz, np.arange(TRACE_TICKS) / spec.rate_hz, values, ages)


@dataclass
class Campaign:
    """What one test saw: counts, and the accepted specs by generated C."""

    folder: Path
    cases: int = 0
    accepted: int = 0
    rejected: int = 0
    distinct: dict[str, Accepted] = field(default_factory=dict)
    seconds: list[float] = field(default_factory=list)  # the cases, then compiling and running

    def report(self, what: str) -> str:
        return (f"spec fuzz {what}: {self.cases} cases, {self.accepted} accepted ({len(self.distinct)} distinct C "
                f"compiled and run), {self.rejected} rejected with located messages; "
                f"{self.seconds[0]:.0f} s cases, {self.seconds[1]:.0f} s compiling and running")


def _c_key(spec: ir.Spec, files: dict[str, str]) -> str:
    """The generated C without what changes with any edit of the spec text (comments, the hash)."""
    h = hashlib.sha256(spec.real.encode())
    for name in sorted(files):
        body = re.sub(r"/\*.*?\*/", "", files[name], flags=re.S)
        body = "\n".join(line for line in body.split("\n") if "SPEC_HASH" not in line)
        h.update(name.encode() + b"\0" + body.encode())
    return h.hexdigest()


def assert_located(errors: list[SpecError], path: Path, data: bytes) -> None:
    """Every message names the file, a line of it (or the one after its end) and a column."""
    lines = data.count(b"\n") + data.count(b"\r") + 2
    for e in errors:
        assert e.loc is not None, f"unlocated message: {e.message}"
        assert e.loc.file == str(path), f"message located in another file: {e}"
        assert 1 <= e.loc.line <= lines and e.loc.col >= 1, f"message outside the file: {e}"
        assert e.message.strip(), f"empty message at {e.loc}"


def run_cli(path: Path, accepted: bool) -> None:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(["validate", str(path)])
    text = err.getvalue()
    assert "Traceback" not in text and "internal error" not in text, text
    assert status == (0 if accepted else 2), f"status {status}:\n{text}"
    if not accepted:
        heads = [line for line in text.split("\n") if re.match(r"^\S.*(error|warning): ", line)]
        assert heads, text
        for line in heads:
            assert line.startswith(f"{path}:") and re.match(rf"^{re.escape(str(path))}:\d+:\d+: ", line), line


def generate(path: Path) -> tuple[ir.Spec, dict[str, str]] | list[SpecError]:
    """The spec and its C, or the messages of its rejection by the frontend or a backend."""
    try:
        spec = load_spec(path)
        files = generate_c(spec, path.name)
        generate_python(spec, path.name)
    except SpecErrors as exc:
        return exc.errors
    except SpecError as exc:
        return [exc]
    return spec, files


def check_case(camp: Campaign, case: Case, data: st.DataObject) -> None:
    note(case.how)
    path = camp.folder / "fuzz.yaml"
    path.write_bytes(case.data)
    camp.cases += 1
    result = generate(path)
    errors = result if isinstance(result, list) else None
    if errors is not None:
        camp.rejected += 1
        assert_located(errors, path, case.data)
    else:
        assert not isinstance(result, list)
        spec, files = result
        camp.accepted += 1
        # Drawn for every accepted case (what hypothesis draws may not depend on earlier cases).
        seed = data.draw(st.integers(0, 2**32), label="trace seed")
        camp.distinct.setdefault(_c_key(spec, files), Accepted(spec, case, seed))
    if camp.cases % CLI_EVERY == 0:
        run_cli(path, errors is None)


def _batches(items: list[Accepted]) -> list[list[Accepted]]:
    """Groups of BATCH with distinct spec names (a repeated name gets a suffix)."""
    out = []
    for start in range(0, len(items), BATCH):
        group, names = [], set()
        for k, a in enumerate(items[start:start + BATCH]):
            name = a.spec.name
            while name in names:
                name = f"{a.spec.name}x{k}" if name == a.spec.name else name + "x"
            names.add(name)
            group.append(a if name == a.spec.name else dataclasses.replace(a, spec=dataclasses.replace(a.spec, name=name)))
        out.append(group)
    return out


def compile_and_compare(camp: Campaign) -> None:
    for group in _batches(list(camp.distinct.values())):
        try:
            models = build_many([a.spec for a in group], flags=STRICT)
        except RuntimeError as exc:
            shown = "\n\n".join(f"{a.case!r}" for a in group)
            raise AssertionError(f"accepted specs whose C does not compile strictly:\n{exc}\nthe batch:\n{shown}") from None
        for a in group:
            params, trace = a.params(), a.trace()
            with np.errstate(all="ignore"):
                py = run_python(a.spec, trace, params)
                c = run_c(a.spec, trace, params, models[a.spec.name])
            bad = first_difference(a.spec, py, c)
            assert bad is None, (f"C and Python differ ({bad[1]} at tick {bad[0]}) for {a.case!r}\n"
                                 f"params {params!r}\ntrace:\n{trace_csv(a.spec, trace, bad[0] + 1)}")


def campaign(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, what: str, share: float,
             cases: st.SearchStrategy[Case]) -> Campaign:
    monkeypatch.setenv("GAITSPEC_BUILD_DIR", str(tmp_path / "build"))  # no cache: every run compiles afresh
    camp = Campaign(tmp_path)

    @settings(FUZZ, max_examples=max(1, round(CASES * share)))
    @given(case=cases, data=st.data())
    def run(case: Case, data: st.DataObject) -> None:
        check_case(camp, case, data)

    # The three tests share this inner function: their saved failing examples are kept apart.
    inner: Any = run.hypothesis.inner_test  # type: ignore[attr-defined]
    inner._hypothesis_internal_add_digest = what.encode()
    start = time.perf_counter()
    run()
    camp.seconds.append(time.perf_counter() - start)
    compile_and_compare(camp)
    camp.seconds.append(time.perf_counter() - start - camp.seconds[0])
    print(camp.report(what))
    return camp


_SMALL = (Path(__file__).resolve().parent / "specs" / "small_base.yaml").read_text(encoding="utf-8")
# Reproducers of the bugs the campaign found (each crashed or was accepted into C that failed):
# the seed with one edit, which the frontend must now refuse with a located message.
def _edit(old: str, new: str) -> bytes:
    assert old in _SMALL
    return _SMALL.replace(old, new, 1).encode()


def _flow(name: str) -> bytes:
    tree = yaml.safe_load(_SMALL)
    tree["name"] = name
    return yaml.safe_dump(tree, default_flow_style=True, sort_keys=False).encode()


REGRESSIONS = {
    "float_tag_on_text": _edit("rate_hz: 100", "rate_hz: !!float abc"),  # ValueError
    "integer_beyond_float64": _edit("rate_hz: 100", "rate_hz: " + "9" * 400),  # OverflowError
    "range_beyond_float64": _edit("range: [0, 1000]", "range: [0, " + "9" * 400 + "]"),
    "newline_after_name": _edit("name: small_base", 'name: "small_base\\n"'),  # passed the name check
    # ten aliases of ten aliases of ...: 10^10 values once expanded, converted one by one (hung)
    "alias_bomb": _edit("safety:", "b0: &b0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + "".join(
        f"b{k}: &b{k} [{', '.join([f'*b{k - 1}'] * 10)}]\n" for k in range(1, 11)) + "safety:"),
    # a spec name that shadows a module, written in flow style: the message had no location
    "module_name_in_flow_style": _flow("sys"),
    "subnormal_rate": _edit("rate_hz: 100", "rate_hz: 1.0e-320"),  # OverflowError in the C backend
    # the spec name names the generated files: 5000 characters failed to write them (ENAMETOOLONG)
    "long_spec_name": _edit("name: small_base", "name: " + "b" * 5000),
}


@pytest.mark.parametrize("name", sorted(REGRESSIONS))
def test_regression_is_a_located_rejection(tmp_path: Path, name: str) -> None:
    data = REGRESSIONS[name]
    path = tmp_path / "fuzz.yaml"
    path.write_bytes(data)
    errors = generate(path)
    assert isinstance(errors, list), "accepted"
    assert_located(errors, path, data)
    run_cli(path, accepted=False)


# Shares of CASES: a random expression is mostly accepted into C of its own (compiling it is most
# of the cost), a mutated spec or YAML mostly rejected.
def test_mutated_specs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    camp = campaign(tmp_path, monkeypatch, "mutations", 0.5, mutated_specs())
    assert camp.accepted and camp.rejected


def test_random_expressions(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    camp = campaign(tmp_path, monkeypatch, "expressions", 0.1, expression_specs())
    assert camp.accepted and camp.rejected


def test_random_yaml(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    camp = campaign(tmp_path, monkeypatch, "yaml", 0.4, random_yaml())
    assert camp.rejected


SAMPLES = {  # the worst inputs of each kind, through the installed command
    "not_utf8.yaml": b"gaitspec: 1\nname: \xff\xfe\n",
    "bom_twice.yaml": b"\xef\xbb\xbf\xef\xbb\xbfgaitspec: 1\n",
    "alias_bomb.yaml": b"gaitspec: 1\nb0: &b0 [1, 1, 1, 1, 1, 1, 1, 1]\n" + b"".join(
        f"b{k}: &b{k} [{', '.join([f'*b{k - 1}'] * 8)}]\n".encode() for k in range(1, 9)),
    "deep.yaml": b"gaitspec: 1\nx: " + b"[" * 5000 + b"]" * 5000 + b"\n",
    "float_tag.yaml": b"gaitspec: 1\nname: x\nrate_hz: !!float abc\n",
    "control.yaml": b"gaitspec: 1\nname: \x1b[31mred\x07\n",
}


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_validate_command_rejects_with_status_2(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    path.write_bytes(SAMPLES[name])
    res = subprocess.run([sys.executable, "-m", "gaitspec.cli", "validate", str(path)], capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr and "internal error" not in res.stderr, res.stderr
    assert re.match(rf"^{re.escape(str(path))}:\d+:\d+: error: ", res.stderr), res.stderr
