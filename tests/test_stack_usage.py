"""Worst-case stack from gcc's call-graph files: small C programs compiled for the Cortex-M4F
(chains, a diamond, and what cannot be bounded: recursion, alloca, a VLA, a function pointer,
a function with no data), the libgcc table checked against the installed libgcc's code, and
the generated step of the default spec."""

from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from gaitspec import ir
from gaitspec.backends.c_model import write_c
from gaitspec.backends.stack_usage import LIBGCC_FRAMES, StackError, function_stacks, worst_stack
from gaitspec.sim.native import m4f


def _ci(tmp: Path, sources: dict[str, str], opt: str = "-O2") -> list[Path]:
    """Compile each source for the M4F with -fcallgraph-info=su; returns the .ci files."""
    m4f.require("arm-none-eabi-gcc")
    out: list[Path] = []
    for name, text in sources.items():
        src = tmp / name
        src.write_text(text, encoding="utf-8")
        obj = src.with_suffix(".o")
        subprocess.run(["arm-none-eabi-gcc", *m4f.C_FLAGS, opt, "-fcallgraph-info=su", "-c", name,
                        "-o", obj.name], check=True, cwd=tmp)
        out.append(src.with_suffix(".ci"))
    return out


NI = "__attribute__((noinline))"

CHAIN = f"""
{NI} int leaf(int x) {{ volatile int b[10]; b[x & 7] = x; return b[3]; }}
{NI} int mid(int x) {{ volatile int b[4]; b[x & 3] = leaf(x); return b[1] + 1; }}
int top(int x) {{ volatile int b[2]; b[x & 1] = mid(x); return b[0]; }}
"""


def test_chain_sums_the_frames_along_the_calls(tmp_path: Path) -> None:
    ci = _ci(tmp_path, {"chain.c": CHAIN})
    own = function_stacks(ci)
    assert own["leaf"] >= 40 and own["mid"] >= 16 and own["top"] >= 8
    r = worst_stack(ci, "top")
    assert r.path == ("top", "mid", "leaf")
    assert r.bytes == own["top"] + own["mid"] + own["leaf"]
    assert worst_stack(ci, "mid").bytes == own["mid"] + own["leaf"]


DIAMOND = f"""
{NI} int small(int x) {{ volatile int b[2]; b[x & 1] = x; return b[0]; }}
{NI} int big(int x) {{ volatile int b[64]; b[x & 63] = x; return b[5]; }}
{NI} int left(int x) {{ return small(x) + 1; }}
{NI} int right(int x) {{ volatile int b[8]; b[x & 7] = big(x); return b[2]; }}
{NI} int joined(int x) {{ volatile int b[16]; b[x & 15] = x; return b[1]; }}
{NI} int l2(int x) {{ return joined(x) * 3; }}
{NI} int r2(int x) {{ return joined(x) - 3; }}
int root(int x) {{ return left(x) + right(x) + l2(x) + r2(x); }}
"""


def test_diamond_takes_the_deepest_branch(tmp_path: Path) -> None:
    ci = _ci(tmp_path, {"diamond.c": DIAMOND})
    own = function_stacks(ci)
    r = worst_stack(ci, "root")
    assert r.path == ("root", "right", "big")
    assert r.bytes == own["root"] + own["right"] + own["big"]
    assert r.bytes > own["root"] + max(own["l2"], own["r2"]) + own["joined"]


def test_calls_across_files_and_static_functions(tmp_path: Path) -> None:
    ci = _ci(tmp_path, {
        "a.c": f"int ext(int);\nstatic {NI} int helper(int x) {{ volatile int b[6]; b[x & 3] = ext(x); return b[0]; }}\n"
               "int entry(int x) { return helper(x) + 1; }\n",
        "b.c": f"static {NI} int helper(int x) {{ volatile int b[30]; b[x & 7] = x; return b[1]; }}\n"
               "int ext(int x) { return helper(x); }\n",
    })
    own = function_stacks(ci)
    assert {"a.c:helper", "b.c:helper"} <= own.keys()
    r = worst_stack(ci, "entry")
    assert r.path == ("entry", "a.c:helper", "ext", "b.c:helper")
    assert r.bytes == sum(own[f] for f in r.path)
    with pytest.raises(StackError, match="ambiguous"):
        worst_stack(ci, "helper")
    with pytest.raises(StackError, match="no stack data for ext"):
        worst_stack(ci[:1], "entry")


def test_recursion_is_refused_naming_the_cycle(tmp_path: Path) -> None:
    ci = _ci(tmp_path, {"rec.c": f"""
{NI} int odd(int x);
{NI} int even(int x) {{ return x > 0 ? odd(x - 1) * 3 : 1; }}
{NI} int odd(int x) {{ return x > 0 ? even(x - 1) * 5 : 0; }}
int start(int x) {{ return even(x) + 1; }}
"""})
    with pytest.raises(StackError, match=r"recursion: (even -> odd -> even|odd -> even -> odd).*start -> even"):
        worst_stack(ci, "start")


@pytest.mark.parametrize("body", [
    "volatile char b[n]; b[0] = 1; return b[0];",  # a VLA
    "volatile char *b = __builtin_alloca((unsigned)n); b[0] = 1; return b[0];",
])
def test_dynamic_stack_is_refused(tmp_path: Path, body: str) -> None:
    ci = _ci(tmp_path, {"dyn.c": f"{NI} int dyn(int n) {{ {body} }}\nint caller(int n) {{ return dyn(n) + 1; }}\n"})
    with pytest.raises(StackError, match=r"dynamic stack in dyn .*caller -> dyn"):
        worst_stack(ci, "caller")


def test_an_indirect_call_is_refused_naming_the_call_site(tmp_path: Path) -> None:
    ci = _ci(tmp_path, {"ind.c": f"""
int (*hook)(int);
{NI} int via(int x) {{ return hook(x) + 1; }}
int outer(int x) {{ return via(x) * 2; }}
"""})
    with pytest.raises(StackError, match=r"indirect call at ind\.c:3:\d+: outer -> via -> \(function pointer\)"):
        worst_stack(ci, "outer")


def test_libgcc_helpers_come_from_the_table(tmp_path: Path) -> None:
    ci = _ci(tmp_path, {"dbl.c": "double mul(double a, double b) { return a * b; }\n"
                                 "int cmp(double a) { return a >= 3.0; }\n"
                                 "unsigned long long q(unsigned long long a, unsigned long long b) { return a / b; }\n"
                                 "double unknown(double a, int n) { return __builtin_powi(a, n); }\n"})
    own = function_stacks(ci)
    r = worst_stack(ci, "mul")
    assert r.path == ("mul", "__aeabi_dmul") and r.bytes == own["mul"] + LIBGCC_FRAMES["__aeabi_dmul"]
    assert worst_stack(ci, "cmp").bytes == own["cmp"] + LIBGCC_FRAMES["__aeabi_dcmpge"]
    assert worst_stack(ci, "q").bytes == own["q"] + LIBGCC_FRAMES["__aeabi_uldivmod"]
    with pytest.raises(StackError, match="no stack data for __powidf2"):
        worst_stack(ci, "unknown")


_BRANCH = re.compile(r"\tb(l|\.n|\.w)?\t[0-9a-f]+ <([^>+]+)(\+0x([0-9a-f]+))?>")
_ENDS = re.compile(r"\t(bx\tlr|pop\t\{[^}]*pc\}|ldr(\.w)?\tpc|ldmia(\.w)?\tsp!, \{[^}]*pc\}|b(\.n|\.w)?\t)")


@dataclass
class _Label:
    ins: list[tuple[int, str]] = field(default_factory=list)  # (offset from the label, text)
    falls_into: str | None = None


def _disassembly() -> dict[str, _Label]:
    """Each label of the target's libgcc (first definition only) with its instructions."""
    m4f.require("arm-none-eabi-gcc")
    lib = subprocess.run(["arm-none-eabi-gcc", *m4f.TARGET_FLAGS, "-print-libgcc-file-name"], check=True,
                         capture_output=True, text=True).stdout.strip()
    text = subprocess.run(["arm-none-eabi-objdump", "-d", lib], check=True, capture_output=True, text=True).stdout
    labels: dict[str, _Label] = {}
    cur: _Label | None = None
    base = 0
    for line in text.splitlines():
        if "file format" in line:
            cur = None
        elif (m := re.match(r"^([0-9a-f]+) <([^>]+)>:$", line)) is not None:
            nxt = _Label() if m.group(2) not in labels else None  # a second copy: skipped
            if cur is not None and nxt is not None:
                code = [t for _, t in cur.ins if "\tnop" not in t]
                if code and not _ENDS.search(code[-1]):
                    cur.falls_into = m.group(2)
            if nxt is not None:
                labels[m.group(2)] = nxt
            cur, base = nxt, int(m.group(1), 16)
        elif cur is not None and (m := re.match(r"^\s+([0-9a-f]+):\t", line)) is not None:
            cur.ins.append((int(m.group(1), 16) - base, line))
    return labels


def _pushed(ins: str) -> int:
    if (m := re.search(r"\t(push|stmdb)(\.w)?\t(sp!, )?\{([^}]*)\}", ins)) is not None:
        return 4 * len(m.group(4).split(","))
    if (m := re.search(r"\tvpush\t\{([^}]*)\}", ins)) is not None:
        return 8 * len(m.group(1).split(","))
    if (m := re.search(r"\tsub(\.w)?\tsp, (sp, )?#(\d+)", ins)) is not None:
        return int(m.group(3))
    if (m := re.search(r"\[sp, #-(\d+)\]!", ins)) is not None:
        return int(m.group(1))
    return 0


def _bound(labels: dict[str, _Label], name: str, start: int, busy: set[tuple[str, int]]) -> int:
    """An upper bound of the stack from `name`+start: every push from there on, plus the deepest
    of the labels it calls, branches to or falls into."""
    if (name, start) in busy:
        return 0  # a loop back into code already counted
    busy = busy | {(name, start)}
    lab = labels[name]
    ins = [t for off, t in lab.ins if off >= start]
    onward = [(m.group(2), int(m.group(4) or "0", 16)) for t in ins if (m := _BRANCH.search(t))]
    onward = [(n, o) for n, o in onward if not (n == name and o >= start)]
    if lab.falls_into is not None:
        onward.append((lab.falls_into, 0))
    missing = [n for n, _ in onward if n not in labels and n not in LIBGCC_FRAMES]
    assert not missing, f"{name} reaches {missing}, neither in libgcc's code nor in the table"
    # a label objdump does not print is an alias at another's address: its table entry is checked there
    deeper = [_bound(labels, n, o, busy) if n in labels else LIBGCC_FRAMES[n] for n, o in onward]
    return sum(_pushed(t) for t in ins) + max(deeper, default=0)


def test_the_libgcc_table_covers_the_installed_libgcc() -> None:
    """Every table entry is at least what the installed libgcc's code can push (this
    toolchain's hard-float Cortex-M4 multilib), its callees and fall-throughs included."""
    labels = _disassembly()
    checked = 0
    for name, claimed in LIBGCC_FRAMES.items():
        if name not in labels:
            continue  # an alias at the address of another label (e.g. __aeabi_cdcmple)
        need = _bound(labels, name, 0, set())
        assert claimed >= need, f"{name}: the table says {claimed} B, its code can use {need} B"
        checked += 1
    assert checked >= 25


def test_the_generated_step_of_the_default_spec(tmp_path: Path, default_spec: ir.Spec) -> None:
    write_c(default_spec, tmp_path)
    m4f.require("arm-none-eabi-gcc")
    for opt in ("-O2", "-Os"):
        subprocess.run(["arm-none-eabi-gcc", *m4f.C_FLAGS, opt, "-fcallgraph-info=su", "-c",
                        f"{default_spec.name}.c", "-o", f"step{opt}.o"], check=True, cwd=tmp_path)
        ci = [tmp_path / f"step{opt}.ci"]
        own = function_stacks(ci)
        r = worst_stack(ci, f"{default_spec.name}_step")
        assert r.path[0] == f"{default_spec.name}_step"
        assert r.bytes == sum(own.get(f, LIBGCC_FRAMES.get(f, -10**6)) for f in r.path)
        assert 0 < r.bytes <= 512, f"{opt}: {r}"  # issue budget for the tick; the step is part of it
