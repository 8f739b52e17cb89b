"""libFuzzer driver for the C targets in tests/fuzz/targets/.

A target is one C file `tests/fuzz/targets/<name>.c` defining `LLVMFuzzerTestOneInput` (and
optionally `LLVMFuzzerInitialize`). Its first line names what it links, relative to the folder
`gaitspec build` writes for the default spec and CAN binding (generated/*.c, runtime/core/*.c,
runtime/linux/*.c):

    /* fuzz-sources: generated/carry_assist.c runtime/core/gs_core.c ... */

Optional header lines right after it, each a comment of its own:

    /* fuzz-coverage: generated/carry_assist.c */   files whose coverage is the target's figure
                                                    (default: every fuzz-sources file)
    /* fuzz-options: -max_len=4096 */               extra libFuzzer options
    /* fuzz-cflags: -DGS_PARAM_FLOAT32 */           extra compiler flags for every file

Anywhere in the target, a line holding `/* fuzz-reach: NAME */` is a reach marker: the coverage
run reports how often that line ran on the final corpus (e.g. that the fuzzer got into a state).

Each target is compiled with clang, ASan, UBSan and libFuzzer (no sanitizer recovers), run from
a temporary copy of its seed corpus tests/fuzz/corpus/<name>/ for a given time, two at a time;
then compiled again with clang's source coverage and run once over the final corpus, giving
llvm-cov's line and branch coverage per file. A finding is a crash, a sanitizer report, a
timeout or an out-of-memory: its reproducer is kept and reported.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import shutil
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TARGETS_DIR = ROOT / "tests" / "fuzz" / "targets"
CORPUS_DIR = ROOT / "tests" / "fuzz" / "corpus"
SPEC = ROOT / "spec" / "carry_assist.yaml"
BINDING = ROOT / "spec" / "bindings" / "can_carry_assist.yaml"

INCLUDE_DIRS = ("generated", "runtime", "runtime/core", "runtime/linux")
# The step's numerics (docs/semantics.md) and the Linux port's feature macros, for every file.
BASE_FLAGS = ("-std=c99", "-ffp-contract=off", "-D_DEFAULT_SOURCE", "-D_XOPEN_SOURCE=700")
FUZZ_FLAGS = ("-g", "-O1", "-fsanitize=fuzzer,address,undefined", "-fno-sanitize-recover=all")
COVERAGE_FLAGS = ("-g", "-O0", "-fsanitize=fuzzer", "-fprofile-instr-generate", "-fcoverage-mapping")
# Per input: a hang of seconds is a finding (libFuzzer's default is 20 minutes).
RUN_OPTIONS = ("-timeout=10", "-rss_limit_mb=1024", "-print_final_stats=1")
ARTIFACT_PREFIXES = ("crash-", "leak-", "timeout-", "oom-")
SANITIZER_MARKERS = ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:", "ERROR: libFuzzer",
                     "SUMMARY: libFuzzer", "SUMMARY: AddressSanitizer", "SUMMARY: UndefinedBehaviorSanitizer")

_HEADER = re.compile(r"/\*\s*fuzz-([a-z]+):\s*(.*?)\s*\*/")
_REACH = re.compile(r"/\*\s*fuzz-reach:\s*([A-Za-z0-9_]+)\s*\*/")
_STAT = re.compile(r"^stat::(\w+):\s*(\d+)", re.M)


class FuzzSetupError(RuntimeError):
    """The tools are missing or a target is malformed: says what to install or fix."""


class CoverageRunError(RuntimeError):
    """The coverage build failed on an input the fuzzer build passed (a finding too)."""


@dataclass(frozen=True)
class Tools:
    clang: str
    profdata: str
    cov: str


@dataclass(frozen=True)
class Target:
    name: str
    source: Path
    sources: tuple[str, ...]  # relative to the build folder
    coverage_sources: tuple[str, ...]
    options: tuple[str, ...]
    cflags: tuple[str, ...]
    reach: dict[str, int]  # marker name -> line in `source`

    @property
    def corpus(self) -> Path:
        return CORPUS_DIR / self.name


@dataclass(frozen=True)
class Finding:
    kind: str  # crash, leak, timeout, oom, or "exit N" when libFuzzer left no reproducer
    reproducer: Path | None
    data: bytes
    report: str  # the sanitizer's or libFuzzer's report, trimmed

    def describe(self) -> str:
        head = f"{self.kind}: reproducer {self.reproducer} ({len(self.data)} bytes: {self.data[:64].hex()}"
        head += "..." if len(self.data) > 64 else ""
        return f"{head})\n{self.report}"


@dataclass(frozen=True)
class FileCoverage:
    lines: int
    lines_covered: int
    branches: int
    branches_covered: int

    @property
    def line_pct(self) -> float:
        return 100.0 * self.lines_covered / self.lines if self.lines else 100.0

    @property
    def branch_pct(self) -> float:
        return 100.0 * self.branches_covered / self.branches if self.branches else 100.0


@dataclass(frozen=True)
class RunStats:
    seconds: float  # wall time of the libFuzzer run
    execs: int
    execs_per_s: int
    corpus_files: int
    findings: tuple[Finding, ...]
    log: str  # the run's output, trimmed to its tail


@dataclass
class TargetResult:
    target: Target
    run: RunStats
    files: dict[str, FileCoverage] = field(default_factory=dict)  # per source, relative path
    reached: dict[str, int] = field(default_factory=dict)  # reach marker -> executions

    @property
    def coverage(self) -> FileCoverage:
        """The target's figure: the sum over its coverage sources."""
        parts = [self.files[s] for s in self.target.coverage_sources if s in self.files]
        return FileCoverage(sum(p.lines for p in parts), sum(p.lines_covered for p in parts),
                            sum(p.branches for p in parts), sum(p.branches_covered for p in parts))


def _first_tool(*names: str) -> str | None:
    for n in names:
        if shutil.which(n):
            return n
    return None


def find_tools() -> Tools:
    """clang with the libFuzzer and sanitizer runtimes, llvm-profdata and llvm-cov; a
    FuzzSetupError naming the Debian packages when one is missing."""
    clang = os.environ.get("GAITSPEC_FUZZ_CC") or _first_tool("clang-14", "clang")
    profdata = _first_tool("llvm-profdata-14", "llvm-profdata")
    cov = _first_tool("llvm-cov-14", "llvm-cov")
    missing = [what for what, tool in (("clang (Debian package clang)", clang),
                                       ("llvm-profdata (Debian package llvm)", profdata),
                                       ("llvm-cov (Debian package llvm)", cov)) if tool is None]
    if missing:
        raise FuzzSetupError("libFuzzer targets need " + ", ".join(missing) + ": run ./setup.sh")
    assert clang is not None and profdata is not None and cov is not None
    with tempfile.TemporaryDirectory(prefix="gs-fuzz-probe-") as tmp:
        src = Path(tmp) / "probe.c"
        src.write_text("#include <stddef.h>\n#include <stdint.h>\n"
                       "int LLVMFuzzerTestOneInput(const uint8_t *d, size_t n) { (void)d; (void)n; return 0; }\n")
        res = subprocess.run([clang, *FUZZ_FLAGS, str(src), "-o", str(Path(tmp) / "probe")],
                             capture_output=True, text=True)
        if res.returncode != 0:
            raise FuzzSetupError(f"{clang} cannot link a libFuzzer target with ASan and UBSan (the runtimes are in "
                                 f"the Debian package libclang-rt-14-dev: run ./setup.sh):\n{res.stderr.strip()}")
    return Tools(clang, profdata, cov)


def parse_target(path: Path) -> Target:
    """A target file's header and reach markers; FuzzSetupError FILE:LINE when malformed."""
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines()
    header: dict[str, str] = {}
    for i, line in enumerate(lines):
        m = _HEADER.fullmatch(line.strip())
        if m is None:
            if i == 0:
                raise FuzzSetupError(f"{path}:1: the first line must be /* fuzz-sources: FILE ... */")
            break
        if i == 0 and m.group(1) != "sources":
            raise FuzzSetupError(f"{path}:1: the first line must be /* fuzz-sources: FILE ... */, not fuzz-{m.group(1)}")
        if m.group(1) not in ("sources", "coverage", "options", "cflags"):
            raise FuzzSetupError(f"{path}:{i + 1}: unknown header fuzz-{m.group(1)}")
        header[m.group(1)] = m.group(2)
    sources = tuple(header["sources"].split())
    if not sources:
        raise FuzzSetupError(f"{path}:1: fuzz-sources names no file")
    coverage = tuple(header.get("coverage", "").split()) or sources
    stray = [c for c in coverage if c not in sources]
    if stray:
        raise FuzzSetupError(f"{path}: fuzz-coverage names {', '.join(stray)}, not among its fuzz-sources")
    reach = {m.group(1): i + 1 for i, line in enumerate(lines) for m in [_REACH.search(line)] if m}
    return Target(path.stem, path, sources, coverage, tuple(header.get("options", "").split()),
                  tuple(header.get("cflags", "").split()), reach)


def discover(names: Sequence[str] = (), targets_dir: Path = TARGETS_DIR) -> list[Target]:
    """Every target in targets_dir (or the named ones, in that order)."""
    found = {p.stem: p for p in sorted(targets_dir.glob("*.c"))}
    unknown = [n for n in names if n not in found]
    if unknown:
        raise FuzzSetupError(f"no target {', '.join(unknown)} in {targets_dir} (there are: {', '.join(found)})")
    return [parse_target(found[n]) for n in (names or list(found))]


def build_tree(out: Path) -> Path:
    """Write what `gaitspec build` of the default spec and CAN binding writes (the generated C and
    the runtime sources, not compiled) into out; returns out."""
    from gaitspec.backends.runtime_build import runtime_generated, write_runtime
    from gaitspec.can import load_can_binding
    from gaitspec.frontend import load_spec

    spec = load_spec(SPEC)
    binding = load_can_binding(spec, BINDING)
    generated = runtime_generated(spec, binding, "spec/carry_assist.yaml", "spec/bindings/can_carry_assist.yaml")
    write_runtime(generated, out)
    return out


_OBJECT_LOCKS: dict[Path, threading.Lock] = {}
_OBJECT_LOCKS_GUARD = threading.Lock()


def _object(tools: Tools, src: Path, flags: Sequence[str], obj_dir: Path) -> Path:
    """src compiled with flags into obj_dir, once per (source, flags) for every target that links it."""
    key = hashlib.sha256("\0".join([str(src.resolve()), *flags]).encode()).hexdigest()[:16]
    obj = obj_dir / f"{src.stem}-{key}.o"
    with _OBJECT_LOCKS_GUARD:
        lock = _OBJECT_LOCKS.setdefault(obj, threading.Lock())
    with lock:
        if not obj.exists():
            obj_dir.mkdir(parents=True, exist_ok=True)
            cmd = [tools.clang, *flags, "-c", str(src), "-o", str(obj)]
            res = subprocess.run(cmd, capture_output=True, text=True)
            if res.returncode != 0:
                raise FuzzSetupError(f"{src} does not compile:\n{' '.join(cmd)}\n{res.stderr.strip()}")
    return obj


def compile_target(tools: Tools, target: Target, tree: Path, out: Path, coverage: bool = False) -> Path:
    """The target's fuzzer binary (or its coverage build) at out. The sources' objects are kept
    in tree/obj-fuzz/ and shared by the targets that link them."""
    missing = [s for s in target.sources if not (tree / s).is_file()]
    if missing:
        raise FuzzSetupError(f"{target.source}:1: fuzz-sources names {', '.join(missing)}, not in the build folder")
    flags = [*BASE_FLAGS, *(COVERAGE_FLAGS if coverage else FUZZ_FLAGS), *target.cflags,
             *(f"-I{tree / d}" for d in INCLUDE_DIRS)]
    objects = [str(_object(tools, tree / s, flags, tree / "obj-fuzz")) for s in target.sources]
    cmd = [tools.clang, *flags, *objects, str(target.source), "-o", str(out), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise FuzzSetupError(f"fuzz target {target.name} does not compile:\n{' '.join(cmd)}\n{res.stderr.strip()}")
    return out


def _report(log: str) -> str:
    """The sanitizer's or libFuzzer's report in a run's output: from its first marker, 60 lines."""
    lines = log.splitlines()
    for i, line in enumerate(lines):
        if any(m in line for m in SANITIZER_MARKERS) or "deadly signal" in line:
            return "\n".join(lines[max(0, i - 2):i + 60])
    return "\n".join(lines[-40:])


def _env() -> dict[str, str]:
    env = dict(os.environ)
    symbolizer = _first_tool("llvm-symbolizer-14", "llvm-symbolizer")
    if symbolizer:
        env["ASAN_SYMBOLIZER_PATH"] = shutil.which(symbolizer) or symbolizer
    env.setdefault("ASAN_OPTIONS", "abort_on_error=0:detect_leaks=1")
    env.setdefault("UBSAN_OPTIONS", "print_stacktrace=1")
    return env


def run_fuzzer(binary: Path, target: Target, seed: Path, work: Path, seconds: int,
               extra: Sequence[str] = ()) -> RunStats:
    """Run binary for `seconds` from a copy of the seed corpus in work/corpus; artifacts go to
    work/. The copy holds the final corpus afterwards."""
    corpus = work / "corpus"
    if corpus.exists():
        shutil.rmtree(corpus)
    if seed.is_dir():
        shutil.copytree(seed, corpus)
    else:
        corpus.mkdir(parents=True)
    for p in work.iterdir():
        if p.name.startswith(ARTIFACT_PREFIXES):
            p.unlink()
    log_path = work / "fuzz.log"
    cmd = [str(binary), f"-max_total_time={seconds}", *RUN_OPTIONS, f"-artifact_prefix={work}/",
           *target.options, *extra, str(corpus)]
    start = time.monotonic()
    with log_path.open("w", encoding="utf-8", errors="replace") as log:
        res = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, env=_env(), cwd=work,
                             timeout=seconds * 3 + 120)
    wall = time.monotonic() - start
    text = log_path.read_text(encoding="utf-8", errors="replace")
    stats = {k: int(v) for k, v in _STAT.findall(text)}
    findings: list[Finding] = []
    for p in sorted(work.iterdir()):
        if p.name.startswith(ARTIFACT_PREFIXES):
            findings.append(Finding(p.name.split("-")[0], p, p.read_bytes(), _report(text)))
    if res.returncode != 0 and not findings:
        findings.append(Finding(f"exit {res.returncode}", None, b"", _report(text)))
    elif res.returncode == 0 and any(m in text for m in SANITIZER_MARKERS[:3]):
        findings.append(Finding("sanitizer report", None, b"", _report(text)))
    execs = stats.get("number_of_executed_units", 0)
    rate = stats.get("average_exec_per_sec", int(execs / wall) if wall > 0 else 0)
    tail = "\n".join(text.splitlines()[-30:])
    return RunStats(wall, execs, rate, sum(1 for _ in corpus.iterdir()), tuple(findings), tail)


def measure_coverage(tools: Tools, binary: Path, target: Target, tree: Path, corpus: Path, work: Path
                     ) -> tuple[dict[str, FileCoverage], dict[str, int]]:
    """Run the coverage build once over the corpus: llvm-cov's figures per source (relative to
    the build folder) and the executions of each reach marker."""
    raw = work / "cov.profraw"
    data = work / "cov.profdata"
    env = dict(_env(), LLVM_PROFILE_FILE=str(raw))
    # -runs=0: every corpus input run once, no fuzzing.
    res = subprocess.run([str(binary), "-runs=0", str(corpus)], capture_output=True, text=True, env=env, cwd=work,
                         timeout=300)
    if res.returncode != 0:
        raise CoverageRunError(f"the coverage build of {target.name} failed on its final corpus:\n{_report(res.stderr)}")
    subprocess.run([tools.profdata, "merge", "-sparse", str(raw), "-o", str(data)], check=True,
                   capture_output=True)
    res = subprocess.run([tools.cov, "export", "-summary-only", f"-instr-profile={data}", str(binary)],
                         capture_output=True, text=True, check=True)
    files: dict[str, FileCoverage] = {}
    by_path = {str((tree / s).resolve()): s for s in target.sources}
    for entry in json.loads(res.stdout)["data"][0]["files"]:
        rel = by_path.get(str(Path(entry["filename"]).resolve()))
        if rel is None:
            continue
        s = entry["summary"]
        files[rel] = FileCoverage(s["lines"]["count"], s["lines"]["covered"], s["branches"]["count"],
                                  s["branches"]["covered"])
    reached: dict[str, int] = {}
    if target.reach:
        res = subprocess.run([tools.cov, "show", f"-instr-profile={data}", str(binary), str(target.source)],
                             capture_output=True, text=True, check=True)
        counts = _line_counts(res.stdout)
        reached = {name: counts.get(line, 0) for name, line in target.reach.items()}
    return files, reached


_SHOW_LINE = re.compile(r"^\s*(\d+)\|\s*([0-9.]+[kMG]?)?\|")


def _line_counts(show: str) -> dict[int, int]:
    """Line -> execution count from `llvm-cov show` text (counts like 1.2k are scaled)."""
    scale = {"k": 1e3, "M": 1e6, "G": 1e9}
    out: dict[int, int] = {}
    for line in show.splitlines():
        m = _SHOW_LINE.match(line)
        if m and m.group(2):
            v = m.group(2)
            out[int(m.group(1))] = int(float(v[:-1]) * scale[v[-1]]) if v[-1] in scale else int(v)
    return out


def fuzz_target(tools: Tools, target: Target, tree: Path, work: Path, seconds: int,
                keep_corpus: Path | None = None) -> TargetResult:
    """Build, fuzz and measure one target in work/ (a folder of its own)."""
    work.mkdir(parents=True, exist_ok=True)
    binary = compile_target(tools, target, tree, work / f"{target.name}.fuzz")
    run = run_fuzzer(binary, target, target.corpus, work, seconds)
    result = TargetResult(target, run)
    if not run.findings:
        cov_bin = compile_target(tools, target, tree, work / f"{target.name}.cov", coverage=True)
        try:
            result.files, result.reached = measure_coverage(tools, cov_bin, target, tree, work / "corpus", work)
        except CoverageRunError as exc:
            crashes = sorted(p for p in work.iterdir() if p.name.startswith(ARTIFACT_PREFIXES))
            data = crashes[0].read_bytes() if crashes else b""
            found = Finding("crash in the coverage build", crashes[0] if crashes else None, data, str(exc))
            result.run = dataclasses.replace(run, findings=(*run.findings, found))
    if keep_corpus is not None:
        dest = keep_corpus / target.name
        dest.mkdir(parents=True, exist_ok=True)
        for p in (work / "corpus").iterdir():
            shutil.copy2(p, dest / p.name)
    return result


def campaign(targets: Iterable[Target], seconds: int, work: Path, jobs: int = 2,
             keep_corpus: Path | None = None, tools: Tools | None = None,
             extra: Sequence[Callable[[Tools, Path], object]] = ()) -> tuple[list[TargetResult], list[object]]:
    """Fuzz every target for `seconds`, `jobs` at a time, on one build folder in work/tree.
    `extra` jobs (given the tools and the tree) share the same pool, after the targets."""
    tools = tools or find_tools()
    tree = build_tree(work / "tree")
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(fuzz_target, tools, t, tree, work / t.name, seconds, keep_corpus) for t in targets]
        others = [pool.submit(job, tools, tree) for job in extra]
        return [f.result() for f in futures], [f.result() for f in others]


def format_table(results: Sequence[TargetResult]) -> str:
    """The campaign's table: one row per target."""
    head = ("target", "seconds", "execs", "execs/s", "corpus", "line %", "branch %", "findings")
    rows = [head]
    for r in results:
        c = r.coverage
        cov = (f"{c.line_pct:.1f}", f"{c.branch_pct:.1f}") if r.files else ("-", "-")
        rows.append((r.target.name, f"{r.run.seconds:.0f}", str(r.run.execs), str(r.run.execs_per_s),
                     str(r.run.corpus_files), *cov, str(len(r.run.findings))))
    widths = [max(len(row[i]) for row in rows) for i in range(len(head))]
    return "\n".join("  ".join(cell.ljust(w) if i == 0 else cell.rjust(w)
                               for i, (cell, w) in enumerate(zip(row, widths, strict=True)))
                     for row in rows)


def format_files(results: Sequence[TargetResult]) -> str:
    """Coverage per source file of each target, and its reach markers."""
    out: list[str] = []
    for r in results:
        for src, c in r.files.items():
            mark = "*" if src in r.target.coverage_sources else " "
            out.append(f"{r.target.name:12} {mark} {src:34} lines {c.lines_covered:5}/{c.lines:<5} {c.line_pct:5.1f} %"
                       f"  branches {c.branches_covered:5}/{c.branches:<5} {c.branch_pct:5.1f} %")
        if r.reached:
            out.append(f"{r.target.name:12}   reached: " + ", ".join(f"{k} {v}" for k, v in r.reached.items()))
    return "\n".join(out)
