"""libFuzzer with ASan and UBSan on every target in tests/fuzz/targets/ (the generated step, the
runtime's frame decoding and glue, its parameter handling, the protocol parsers), each for
GAITSPEC_FUZZ_SECONDS (default 60) from its committed seed corpus, two at a time; then the
mutation check: the step with its fault zeroing removed must be caught by the step target.

One module fixture runs them all (tests/fuzz/libfuzzer.py); the tests check its results: no
finding (a failure prints the reproducer and the sanitizer's report), a floor of executions,
llvm-cov line and branch coverage measured for the files each target is about, and the states
each target marks as to be reached (`fuzz-reach`) reached on the final corpus. clang with the
libFuzzer runtime and llvm-cov are installed by setup.sh: without them these tests fail.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from .fuzz.libfuzzer import (
    CORPUS_DIR,
    FuzzSetupError,
    TargetResult,
    Tools,
    campaign,
    discover,
    find_tools,
    format_files,
    format_table,
    parse_target,
)
from .fuzz.mutation import MutationResult, check_mutation, mutate_step

SECONDS = int(os.environ.get("GAITSPEC_FUZZ_SECONDS", "60"))
MUTATION_BUDGET_S = 30
EXECS_PER_S_FLOOR = 50  # every target runs hundreds of inputs a second even on a loaded machine
TARGETS = [t.name for t in discover()]
# Line coverage floors of the files each of these targets is about (its fuzz-coverage), in %.
LINE_FLOOR = {"step": 80.0, "glue": 80.0, "params": 60.0, "socketcand": 85.0, "slcan": 90.0, "framing": 25.0}


@dataclass(frozen=True)
class Fuzzed:
    results: dict[str, TargetResult]
    mutation: MutationResult


@pytest.fixture(scope="module")
def fuzzed() -> Iterator[Fuzzed]:
    try:
        tools = find_tools()
    except FuzzSetupError as exc:
        pytest.fail(str(exc))
    step = discover(["step"])[0]

    def mutation(tools: Tools, tree: Path) -> MutationResult:
        return check_mutation(tools, step, tree, work / "mutation", MUTATION_BUDGET_S)

    with tempfile.TemporaryDirectory(prefix="gs-fuzz-") as tmp:
        work = Path(tmp)
        results, others = campaign(discover(), SECONDS, work, jobs=2, tools=tools, extra=[mutation])
        m = others[0]
        assert isinstance(m, MutationResult)
        yield Fuzzed({r.target.name: r for r in results}, m)


def test_targets_found() -> None:
    assert {"step", "glue", "params"} <= set(TARGETS)
    for name in TARGETS:
        assert (CORPUS_DIR / name).is_dir() and any((CORPUS_DIR / name).iterdir()), f"{name}: no seed corpus"


@pytest.mark.parametrize("name", TARGETS)
def test_no_findings(fuzzed: Fuzzed, name: str) -> None:
    run = fuzzed.results[name].run
    assert not run.findings, "\n\n".join(f.describe() for f in run.findings)


@pytest.mark.parametrize("name", TARGETS)
def test_executions(fuzzed: Fuzzed, name: str) -> None:
    run = fuzzed.results[name].run
    assert run.execs >= EXECS_PER_S_FLOOR * SECONDS, f"{name}: {run.execs} executions in {run.seconds:.0f} s\n{run.log}"
    assert run.corpus_files > len(list((CORPUS_DIR / name).iterdir())), f"{name}: the fuzzer added no input"


@pytest.mark.parametrize("name", TARGETS)
def test_coverage(fuzzed: Fuzzed, name: str) -> None:
    r = fuzzed.results[name]
    if r.run.findings:
        pytest.fail(f"{name}: no coverage measured (it has findings)")
    assert set(r.target.coverage_sources) <= set(r.files), f"{name}: llvm-cov reported {sorted(r.files)}"
    c = r.coverage
    assert c.lines > 0 and c.lines_covered > 0 and c.branches_covered > 0
    assert c.line_pct >= LINE_FLOOR.get(name, 0.0), f"{name}: {c.line_pct:.1f} % of lines"


@pytest.mark.parametrize("name", TARGETS)
def test_states_reached(fuzzed: Fuzzed, name: str) -> None:
    r = fuzzed.results[name]
    missed = [k for k, v in r.reached.items() if v == 0]
    assert not missed, f"{name}: the final corpus never reaches {', '.join(missed)}"
    if name == "step":
        assert {"fault_while_ramping", "disabled_ramping_off", "fault_recovered"} <= set(r.reached)


def test_mutation_caught(fuzzed: Fuzzed) -> None:
    """The step without its fault zeroing is caught: the fault-state torque check traps, on an
    input the fuzzer made (not a seed), and the same input runs clean on the real step."""
    m = fuzzed.mutation
    step = fuzzed.results["step"].target
    detail = m.finding.describe() if m.finding else f"nothing found in {m.seconds:.1f} s, {m.execs} executions"
    assert m.caught, detail
    assert m.trap_line == step.reach["fault_zero"], detail
    assert m.execs > len(list(step.corpus.iterdir())), "a seed alone trips the mutant: the check would prove nothing"
    assert m.passes_unmutated, detail


def test_report(fuzzed: Fuzzed, capsys: pytest.CaptureFixture[str]) -> None:
    results = list(fuzzed.results.values())
    m = fuzzed.mutation
    with capsys.disabled():
        print(f"\nlibFuzzer, {SECONDS} s per target, two at a time:\n{format_table(results)}\n{format_files(results)}")
        print(f"mutation check (fault zeroing removed): caught={m.caught} in {m.seconds:.2f} s, {m.execs} executions")
    assert all(r.run.execs_per_s > 0 for r in results)


def test_mutation_applies_once() -> None:
    """The mutation finds the one fault guard of the torque outputs in the committed step."""
    text = (Path(__file__).resolve().parent.parent / "generated_c" / "carry_assist.c").read_text(encoding="utf-8")
    mutated = mutate_step(text)
    assert mutated != text and "mutation: fault zeroing removed" in mutated


def test_missing_tools_fail_clearly(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("GAITSPEC_FUZZ_CC", raising=False)
    with pytest.raises(FuzzSetupError, match=r"clang \(Debian package clang\).*setup\.sh"):
        find_tools()


def test_malformed_target_located(tmp_path: Path) -> None:
    bad = tmp_path / "bad.c"
    bad.write_text("#include <stdint.h>\n")
    with pytest.raises(FuzzSetupError, match=r"bad\.c:1: the first line must be"):
        parse_target(bad)
    bad.write_text("/* fuzz-sources: a.c */\n/* fuzz-coverage: b.c */\n")
    with pytest.raises(FuzzSetupError, match=r"fuzz-coverage names b\.c"):
        parse_target(bad)
