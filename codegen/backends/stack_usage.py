"""Worst-case stack of a function from gcc's call-graph files (`-fcallgraph-info=su`).

gcc writes one `.ci` file per translation unit in VCG syntax: a node per function it compiled,
labelled with its frame (`N bytes (static)`, `(dynamic)` or `(dynamic,bounded)`), a node without
a frame for each function it only calls, and an edge per call (labelled with the call site). A
static function's node is named `file:function`. An indirect call goes to the placeholder node
`__indirect_call`.

The worst case from a root is the largest sum of frames along any call path. It is refused
(StackError, naming the path from the root) when it cannot be bounded from these files:
recursion, an indirect call, a dynamic frame (alloca, a VLA; a `dynamic,bounded` frame is taken
at gcc's bound), or a called function with no frame anywhere.

One exception to the last rule: the libgcc helpers gcc calls for arithmetic the FPU does not do
(double precision on a single-precision Cortex-M4F, 64-bit division). They are written in
assembly, so no `.ci` file describes them, yet refusing them would refuse any firmware whose
setter or CAN codecs use double. Their frames, including the helpers they call, are in
LIBGCC_FRAMES: read from the disassembly of the thumb/v7e-m+fp/hard multilib of libgcc 12.2
(each `push`, `str ..., [sp, #-n]!` and `sub sp` on the way, summed along its calls and
fall-throughs; tests/test_stack_usage.py re-derives them from the installed libgcc). A helper
not in the table is refused like any other function without data.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

INDIRECT = "__indirect_call"

# Worst-case stack in bytes of the libgcc helpers, their callees included (see the docstring).
LIBGCC_FRAMES: Mapping[str, int] = {
    # double add, subtract and integer / float to double: push {r4, r5, lr}
    "__aeabi_dadd": 12, "__aeabi_dsub": 12, "__aeabi_drsub": 12, "__adddf3": 12, "__subdf3": 12,
    "__aeabi_ui2d": 12, "__aeabi_i2d": 12, "__aeabi_f2d": 12, "__aeabi_ul2d": 12, "__aeabi_l2d": 12,
    # double multiply and divide: push {r4, r5, r6, lr}
    "__aeabi_dmul": 16, "__aeabi_ddiv": 16, "__muldf3": 16, "__divdf3": 16,
    # double compares: str lr, [sp, #-8]! then push {r0, lr} then __cmpdf2's push {ip}
    "__aeabi_dcmpeq": 20, "__aeabi_dcmplt": 20, "__aeabi_dcmple": 20, "__aeabi_dcmpge": 20,
    "__aeabi_dcmpgt": 20, "__aeabi_cdcmpeq": 12, "__aeabi_cdcmple": 12, "__aeabi_cdrcmple": 12,
    "__cmpdf2": 4,
    # no stack: unordered compare, conversions from double, negation, the division-by-zero hooks
    "__aeabi_dcmpun": 0, "__aeabi_d2iz": 0, "__aeabi_d2uiz": 0, "__aeabi_d2f": 0, "__aeabi_dneg": 0,
    "__aeabi_idiv0": 0, "__aeabi_ldiv0": 0,
    # 64-bit division: a 16-byte frame, then __udivmoddi4's stmdb of eight registers
    "__aeabi_uldivmod": 48, "__aeabi_ldivmod": 48, "__udivmoddi4": 32,
    # double / float to 64-bit integers (cantools' encoders): C code over dmul, dsub and d2uiz
    "__aeabi_d2ulz": 32, "__aeabi_d2lz": 48, "__aeabi_f2ulz": 32, "__aeabi_f2lz": 40,
    # no stack: 64-bit multiply, shifts and compares, integers to float
    "__aeabi_lmul": 0, "__aeabi_llsl": 0, "__aeabi_llsr": 0, "__aeabi_lasr": 0, "__aeabi_lcmp": 0,
    "__aeabi_ulcmp": 0, "__aeabi_ul2f": 0, "__aeabi_l2f": 0, "__aeabi_ui2f": 0, "__aeabi_i2f": 0,
}

_NODE = re.compile(r'^node:\s*\{\s*title:\s*"([^"]*)"\s*label:\s*"([^"]*)"')
_EDGE = re.compile(r'^edge:\s*\{\s*sourcename:\s*"([^"]*)"\s*targetname:\s*"([^"]*)"(?:\s*label:\s*"([^"]*)")?')
_FRAME = re.compile(r"(\d+) bytes \((static|dynamic|dynamic,bounded)\)")


class StackError(Exception):
    """The worst-case stack cannot be bounded from the call-graph files."""


@dataclass(frozen=True)
class StackReport:
    root: str
    bytes: int
    path: tuple[str, ...]  # the deepest call chain, root first


@dataclass(frozen=True)
class _Frame:
    bytes: int
    kind: str  # static, dynamic or dynamic,bounded
    where: str  # file:line:col of the definition


@dataclass
class _Graph:
    frames: dict[str, _Frame]
    calls: dict[str, list[tuple[str, str]]]  # caller -> [(callee, call site)]


def _parse(ci_files: Sequence[Path]) -> _Graph:
    g = _Graph({}, {})
    for path in ci_files:
        for n, line in enumerate(Path(path).read_text(encoding="utf-8").splitlines(), 1):
            line = line.strip()
            if (m := _NODE.match(line)) is not None:
                title, label = m.group(1), m.group(2)
                f = _FRAME.search(label)
                if f is None:
                    continue  # a function this unit only calls (or the indirect-call placeholder)
                parts = label.split("\\n")
                frame = _Frame(int(f.group(1)), f.group(2), parts[1] if len(parts) > 2 else str(path))
                old = g.frames.get(title)
                if old is not None and old != frame:
                    raise StackError(f"{path}:{n}: {title} is defined twice ({old.where} and {frame.where})")
                g.frames[title] = frame
            elif (m := _EDGE.match(line)) is not None:
                g.calls.setdefault(m.group(1), []).append((m.group(2), m.group(3) or f"{path}:{n}"))
    return g


def function_stacks(ci_files: Sequence[Path]) -> dict[str, int]:
    """Each compiled function's own frame in bytes (static functions named `file:function`)."""
    return {name: f.bytes for name, f in _parse(ci_files).frames.items()}


def _resolve(g: _Graph, root: str) -> str:
    if root in g.frames:
        return root
    local = [t for t in g.frames if t.rsplit(":", 1)[-1] == root and ":" in t]
    if len(local) == 1:
        return local[0]
    if local:
        raise StackError(f"{root} is ambiguous: {', '.join(sorted(local))}")
    raise StackError(f"no call-graph data for {root}: compile it with -fcallgraph-info=su")


def worst_stack(ci_files: Sequence[Path], root: str) -> StackReport:
    """The largest stack any call chain from `root` can use, with that chain."""
    g = _parse(ci_files)
    start = _resolve(g, root)
    done: dict[str, tuple[int, tuple[str, ...]]] = {}

    def chain(path: list[str]) -> str:
        return " -> ".join(path)

    def visit(fn: str, path: list[str], site: str) -> tuple[int, tuple[str, ...]]:
        if fn in done:
            return done[fn]
        if fn in path:
            raise StackError(f"recursion: {chain([*path[path.index(fn):], fn])} (call at {site}); "
                             f"reached by {chain([*path, fn])}")
        if fn == INDIRECT:
            raise StackError(f"indirect call at {site}: {chain([*path, '(function pointer)'])}")
        frame = g.frames.get(fn)
        if frame is None:
            if fn in LIBGCC_FRAMES and fn not in g.calls:
                done[fn] = (LIBGCC_FRAMES[fn], (fn,))
                return done[fn]
            raise StackError(f"no stack data for {fn} (called at {site}): {chain([*path, fn])}; "
                             "compile it with -fcallgraph-info=su")
        if frame.kind == "dynamic":
            raise StackError(f"dynamic stack in {fn} ({frame.where}, alloca or a variable-length array): "
                             f"{chain([*path, fn])}")
        best: tuple[int, tuple[str, ...]] = (0, ())
        for callee, where in g.calls.get(fn, []):
            sub = visit(callee, [*path, fn], where)
            if sub[0] > best[0] or not best[1]:
                best = sub
        done[fn] = (frame.bytes + best[0], (fn, *best[1]))
        return done[fn]

    total, path = visit(start, [], start)
    return StackReport(root, total, path)
