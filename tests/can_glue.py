"""Test helper: the generated CAN glue and cantools codec of a binding, with the spec's step
header, compiled into a cffi extension (API mode) in a temporary folder."""

from __future__ import annotations

import contextlib
import importlib.util
import io
import sys
from pathlib import Path
from typing import Any

import cffi

from gaitspec import ir
from gaitspec.backends.c_can import generate_can_outputs
from gaitspec.backends.c_model import generate_c
from gaitspec.can import CanBinding

from .conftest import ROOT

CORE = ROOT / "hw_runtime" / "core"
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Werror", "-ffp-contract=off"]


def write_sources(b: CanBinding, out: Path) -> list[Path]:
    """The step's C, the glue and the cantools codec of `b`, written to `out`; the .c files."""
    files = {**generate_c(b.spec, "spec.yaml"), **generate_can_outputs(b, "spec.yaml", "binding.yaml")}
    for name, text in files.items():
        (out / name).write_text(text, encoding="utf-8")
    return [out / n for n in sorted(files) if n.endswith(".c")]


def _cdef(b: CanBinding) -> str:
    s = b.spec
    n, p = s.name, f"{s.name}_can"
    real = "float" if s.real == "float32" else "double"
    fields = []
    for i in s.inputs:
        ty = "bool" if i.kind == ir.Ty.BOOL else real
        fields.append(f"{ty} {i.name}{f'[{i.size}]' if i.size else ''}; uint32_t {i.name}_age_ms;")
    outs = " ".join(f"{real} {o.name};" for o in s.outputs)
    reported = " ".join(f"{real} out_{name};" for name in b.status.outputs)  # the status's outputs
    return f"""
typedef struct {{ uint32_t id; uint8_t len; uint8_t flags; uint8_t data[64]; }} gs_frame;
typedef struct {{ uint32_t id; uint16_t param_index; double param_value; }} {p}_event;
typedef struct {{ uint8_t gait_state; uint32_t fault_bits; uint32_t tick; {reported} }} {p}_status;
typedef struct {{ uint32_t n_unknown; uint32_t n_bad; uint32_t n_own; ...; }} {p}_rx;
typedef struct {{ {' '.join(fields)} ...; }} {n}_inputs;
typedef struct {{ {outs} ...; }} {n}_outputs;
void {p}_rx_init({p}_rx *rx);
int {p}_rx_frame({p}_rx *rx, const gs_frame *f, uint32_t now_us, {p}_event *ev);
void {p}_inputs(const {p}_rx *rx, uint32_t now_us, {n}_inputs *in);
void {p}_status_outputs(const {n}_outputs *out, {p}_status *st);
size_t {p}_tx(const {n}_outputs *out, const {p}_status *st, gs_frame *frames, size_t cap);
size_t {p}_tx_safe(const {p}_status *st, gs_frame *frames, size_t cap);
int {p}_param_ack(uint16_t index, int result, double value, gs_frame *f);
size_t {p}_drive_start(gs_frame *frames, size_t cap);
size_t {p}_drive_stop(gs_frame *frames, size_t cap);
"""


def build_glue(b: CanBinding, out: Path, modname: str) -> Any:
    """Compile and import; returns the extension module (with .ffi and .lib)."""
    out.mkdir(parents=True, exist_ok=True)
    sources = write_sources(b, out)
    glue = [str(f) for f in sources if f.name.endswith(("_can.c", "_dbc.c"))]
    ffi = cffi.FFI()
    ffi.cdef(_cdef(b))
    ffi.set_source(modname, f'#include "{b.spec.name}_can.h"\n', sources=glue,
                   include_dirs=[str(out), str(CORE)], extra_compile_args=["-std=c99", "-ffp-contract=off"])
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        so = ffi.compile(tmpdir=str(out))
    spec = importlib.util.spec_from_file_location(modname, so)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod
    spec.loader.exec_module(mod)
    return mod


class Glue:
    """Calls into one compiled glue, with Python-shaped arguments and results."""

    def __init__(self, b: CanBinding, mod: Any) -> None:
        self.b, self.ffi, self.lib = b, mod.ffi, mod.lib
        self.p = f"{b.spec.name}_can"
        self.rx = self.ffi.new(f"{self.p}_rx *")
        self.fn("rx_init")(self.rx)

    def fn(self, name: str) -> Any:
        return getattr(self.lib, f"{self.p}_{name}")

    def frame(self, fid: int, data: bytes, flags: int = 0) -> Any:
        f = self.ffi.new("gs_frame *")
        f.id, f.len, f.flags = fid, len(data), flags
        f.data[0:len(data)] = list(data)
        return f

    def receive(self, fid: int, data: bytes, now_us: int, flags: int = 0) -> tuple[int, Any]:
        ev = self.ffi.new(f"{self.p}_event *")
        code = self.fn("rx_frame")(self.rx, self.frame(fid, data, flags), now_us, ev)
        return int(code), ev

    def inputs(self, now_us: int) -> Any:
        inp = self.ffi.new(f"{self.b.spec.name}_inputs *")
        self.fn("inputs")(self.rx, now_us, inp)
        return inp

    def frames(self, arr: Any, n: int) -> list[tuple[int, bytes]]:
        return [(int(arr[k].id), bytes(self.ffi.buffer(arr[k].data, arr[k].len))) for k in range(n)]

    def outputs(self, outputs: dict[str, float]) -> Any:
        out = self.ffi.new(f"{self.b.spec.name}_outputs *")
        for k, v in outputs.items():
            setattr(out, k, v)
        return out

    def status(self, gait: int, faults: int, tick: int, reported: dict[str, float] | None = None) -> Any:
        """The status struct; the outputs it reports copied by the glue from `reported`."""
        st = self.ffi.new(f"{self.p}_status *")
        st.gait_state, st.fault_bits, st.tick = gait, faults, tick
        self.fn("status_outputs")(self.outputs(reported or {}), st)
        return st

    def tx(self, outputs: dict[str, float], gait: int, faults: int, tick: int) -> list[tuple[int, bytes]]:
        arr = self.ffi.new("gs_frame[8]")
        n = self.fn("tx")(self.outputs(outputs), self.status(gait, faults, tick, outputs), arr, 8)
        return self.frames(arr, n)

    def tx_safe(self, gait: int, faults: int, tick: int, reported: dict[str, float] | None = None) -> list[tuple[int, bytes]]:
        arr = self.ffi.new("gs_frame[8]")
        return self.frames(arr, self.fn("tx_safe")(self.status(gait, faults, tick, reported), arr, 8))

    def drive(self, which: str) -> list[tuple[int, bytes]]:
        arr = self.ffi.new("gs_frame[8]")
        return self.frames(arr, self.fn(f"drive_{which}")(arr, 8))

    def param_ack(self, index: int, result: int, value: float) -> tuple[int, bytes]:
        f = self.ffi.new("gs_frame *")
        assert self.fn("param_ack")(index, result, value, f) == 0
        return self.frames(f, 1)[0]
