"""The single-precision setter `<name>_set_param_f(p, id, float v)` gives the same result code and
leaves byte-identical parameters as the double setter given `(double)v`: through cffi on x86 and
on the Cortex-M4F under QEMU, for every parameter of the default spec and of random specs, at
the declared values (default, bounds, the floats just inside and outside them, NaN, infinities,
enum indices in and out of range), at tick boundaries and at random values within the ranges.
On the M4F the float setter links without any soft-double helper; the runtime core built as the
firmware is (-DGS_PARAM_FLOAT32) acks and applies ParamSet frames as the Linux build does."""

from __future__ import annotations

import math
import struct
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from gaitspec import ir
from gaitspec.backends.c import generate_c
from gaitspec.backends.c.setter_f32 import bound_down, bound_up
from gaitspec.frontend import parse_spec
from gaitspec.ir import Ty
from gaitspec.sim.native import m4f
from gaitspec.sim.native.cbridge import compile_extension

from .c_diff_strategies import spec_texts

FIRMWARE = Path(m4f.__file__).resolve().parents[2] / "hw_runtime" / "cortex_m4f"
DECLS = ["int fs_count(void);",
         "void fs_batch(int id, const float *v, int n, int *rc_d, int *rc_f, uint32_t *h_d, uint32_t *h_f);"]


def _driver(spec: ir.Spec) -> str:
    """C that applies both setters to fresh defaults and hashes the resulting bytes (FNV-1a)."""
    n = spec.name
    return f"""#include <stddef.h>
#include <stdint.h>
#include "{n}.h"

int fs_count(void);
void fs_batch(int id, const float *v, int n, int *rc_d, int *rc_f, uint32_t *h_d, uint32_t *h_f);

static uint32_t fs_hash(const {n}_params *p)
{{
    const unsigned char *b = (const unsigned char *)p;
    uint32_t h = 2166136261u;
    size_t i;
    for (i = 0; i < sizeof *p; i++) {{
        h = (h ^ b[i]) * 16777619u;
    }}
    return h;
}}

static void fs_fresh({n}_params *p)
{{
    unsigned char *b = (unsigned char *)p;
    size_t i;
    for (i = 0; i < sizeof *p; i++) {{
        b[i] = 0u; /* trailing padding too */
    }}
    {n}_params_init(p);
}}

int fs_count(void)
{{
    return {n.upper()}_PARAM_COUNT;
}}

void fs_batch(int id, const float *v, int n, int *rc_d, int *rc_f, uint32_t *h_d, uint32_t *h_f)
{{
    int k;
    for (k = 0; k < n; k++) {{
        {n}_params a, b;
        fs_fresh(&a);
        fs_fresh(&b);
        rc_d[k] = {n}_set_param(&a, ({n}_param_id)id, (double)v[k]);
        rc_f[k] = {n}_set_param_f(&b, ({n}_param_id)id, v[k]);
        h_d[k] = fs_hash(&a);
        h_f[k] = fs_hash(&b);
    }}
}}
"""


def _near(x: float) -> list[float]:
    """x as a float and the floats either side of it."""
    f = np.float32(x)
    return [float(np.nextafter(f, np.float32(-np.inf))), float(f), float(np.nextafter(f, np.float32(np.inf)))]


def _declared(spec: ir.Spec, p: ir.Param) -> list[float]:
    vals = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1e-30, -1e-30, 1e30, 3.4e38]
    if p.kind is Ty.ENUM:
        vals += [float(k) for k in range(-1, len(p.members) + 2)] + [0.5, len(p.members) - 0.5, 255.0, 256.0, 1e9]
        return [*vals, float(p.default)]
    if p.kind is Ty.BOOL:
        return [*vals, 1.0, -1.0, 0.5, float(p.default)]
    lo, hi = float(p.lo), float(p.hi)
    vals += [float(p.default), lo, hi, *_near(lo), *_near(hi), *_near(bound_up(lo)), *_near(bound_down(hi))]
    vals += _near((lo + hi) / 2)
    if any(d.param is p for d in spec.durations()):
        per_tick = 1000.0 / spec.rate_hz
        for k in (1, 2, 3, 7, 10, 33):
            vals += _near(k * per_tick)  # where the tick count steps
    return [v for v in vals if not math.isfinite(v) or abs(v) <= 3.4028234e38]


def _random(p: ir.Param, rng: np.random.Generator, n: int) -> list[float]:
    if p.kind is not Ty.REAL:
        return []
    lo, hi = float(p.lo), float(p.hi)
    uni = rng.uniform(lo, hi, n)
    span = max(abs(lo), abs(hi), 1e-6)
    logu = np.sign(rng.uniform(-1, 1, n)) * span * 10.0 ** rng.uniform(-30, 0, n)
    return [float(x) for x in np.concatenate([uni, logu]).astype(np.float32)]


def _cases(spec: ir.Spec, random_per_param: int, seed: int = 1) -> list[tuple[int, float]]:
    rng = np.random.default_rng(seed)
    cases = [(p.index, v) for p in spec.params for v in _declared(spec, p) + _random(p, rng, random_per_param)]
    return [*cases, (len(spec.params), 1.0)]  # an index the spec does not have


def _x86(spec: ir.Spec, cases: list[tuple[int, float]]) -> list[tuple[int, int, int, int]]:
    files = generate_c(spec, "spec.yaml")
    files["fs_driver.c"] = _driver(spec)
    lib = compile_extension("gsfs_", files, DECLS, []).lib
    from cffi import FFI

    ffi = FFI()
    out: list[tuple[int, int, int, int]] = []
    for pid, v in cases:
        vals = ffi.new("float[1]", [v])
        rc_d, rc_f = ffi.new("int[1]"), ffi.new("int[1]")
        h_d, h_f = ffi.new("uint32_t[1]"), ffi.new("uint32_t[1]")
        lib.fs_batch(pid, vals, 1, rc_d, rc_f, h_d, h_f)
        out.append((rc_d[0], rc_f[0], h_d[0], h_f[0]))
    return out


def _bits(v: float) -> int:
    return int(struct.unpack("<I", struct.pack("<f", v))[0])


def _m4f_main(spec: ir.Spec, cases: list[tuple[int, float]]) -> str:
    rows = ",\n".join(f"    {{{pid}, 0x{_bits(v):08x}u}}" for pid, v in cases)
    return f"""#include <stdint.h>
#include "semihosting.h"

void fs_batch(int id, const float *v, int n, int *rc_d, int *rc_f, uint32_t *h_d, uint32_t *h_f);
int main(void);

typedef union {{ uint32_t u; float f; }} fs_word;
static const struct {{ int id; uint32_t bits; }} CASES[] = {{
{rows}
}};

static void hex(char *s, uint32_t v)
{{
    int i;
    for (i = 7; i >= 0; i--) {{
        s[i] = "0123456789abcdef"[v & 15u];
        v >>= 4;
    }}
}}

int main(void)
{{
    unsigned k;
    char line[40];
    for (k = 0; k < sizeof CASES / sizeof CASES[0]; k++) {{
        fs_word w;
        int rc_d, rc_f;
        uint32_t h_d, h_f;
        w.u = CASES[k].bits;
        fs_batch(CASES[k].id, &w.f, 1, &rc_d, &rc_f, &h_d, &h_f);
        hex(line, (uint32_t)rc_d);
        line[8] = ' ';
        hex(line + 9, (uint32_t)rc_f);
        line[17] = ' ';
        hex(line + 18, h_d);
        line[26] = ' ';
        hex(line + 27, h_f);
        line[35] = '\\n';
        line[36] = '\\0';
        sh_write0(line);
    }}
    return 0;
}}
"""


def _m4f(spec: ir.Spec, cases: list[tuple[int, float]], work: Path) -> list[tuple[int, int, int, int]]:
    m4f.require("arm-none-eabi-gcc", "qemu-system-arm")
    work.mkdir(parents=True, exist_ok=True)
    files = generate_c(spec, "spec.yaml")
    files["fs_driver.c"] = _driver(spec)
    files["fs_main.c"] = _m4f_main(spec, cases)
    for name, text in files.items():
        (work / name).write_text(text, encoding="utf-8")
    sources = [str(work / n) for n in files if n.endswith(".c")]
    sources += [str(FIRMWARE / "startup.c"), str(FIRMWARE / "semihosting.c")]
    elf = work / "fs.elf"
    subprocess.run(["arm-none-eabi-gcc", *m4f.C_FLAGS, "-O2", "-I", str(work), "-I", str(FIRMWARE),
                    "-nostartfiles", "-nostdlib", "-T", str(FIRMWARE / "mps2_an386.ld"), *sources, "-lgcc",
                    "-o", str(elf)], check=True, capture_output=True, text=True)
    stdout, status = m4f.run_qemu(elf)
    assert status == 0, stdout
    rows = [tuple(int(x, 16) for x in line.split()) for line in stdout.splitlines()]
    assert len(rows) == len(cases), stdout[-500:]
    return [(_signed(r[0]), _signed(r[1]), r[2], r[3]) for r in rows]


def _signed(u: int) -> int:
    return u - (1 << 32) if u >= 1 << 31 else u


def _check(spec: ir.Spec, cases: list[tuple[int, float]], got: list[tuple[int, int, int, int]], where: str) -> None:
    ok = {"OK": 0, "ERANGE": -2, "EUNKNOWN": -1}
    for (pid, v), (rc_d, rc_f, h_d, h_f) in zip(cases, got, strict=True):
        name = spec.params[pid].name if pid < len(spec.params) else f"#{pid}"
        assert (rc_d, h_d) == (rc_f, h_f), f"{where}: {name} = {v!r}: double setter {rc_d} {h_d:08x}, float {rc_f} {h_f:08x}"
        assert rc_d == _expected(spec, pid, v, ok), f"{where}: {name} = {v!r}: code {rc_d}"


def _expected(spec: ir.Spec, pid: int, v: float, ok: dict[str, int]) -> int:
    if pid >= len(spec.params):
        return ok["EUNKNOWN"]
    p = spec.params[pid]
    if p.kind is Ty.BOOL:
        return ok["OK"]
    if p.kind is Ty.ENUM:
        return ok["OK"] if 0 <= v < len(p.members) and v == int(v) else ok["ERANGE"]
    return ok["OK"] if float(p.lo) <= v <= float(p.hi) else ok["ERANGE"]


# ---------------------------------------------------------------- the default spec


def test_default_spec_x86(default_spec: ir.Spec) -> None:
    text = generate_c(default_spec, "spec.yaml")[f"{default_spec.name}.c"]
    assert "gs_ms_to_ticks_f(" in text and "gs_alpha_f(" in text  # the exact paths, not the double fallback
    cases = _cases(default_spec, 4000)
    _check(default_spec, cases, _x86(default_spec, cases), "x86")


def test_default_spec_m4f_agrees_with_x86(default_spec: ir.Spec, tmp_path: Path) -> None:
    cases = _cases(default_spec, 40)
    got = _m4f(default_spec, cases, tmp_path)
    _check(default_spec, cases, got, "m4f")
    assert got == _x86(default_spec, cases)  # and the bytes are those of the x86 build


def test_the_float_setter_pulls_no_soft_double_on_the_m4f(default_spec: ir.Spec, tmp_path: Path) -> None:
    m4f.require("arm-none-eabi-gcc", "arm-none-eabi-nm")
    (tmp_path / "s.c").write_text(generate_c(default_spec, "spec.yaml")[f"{default_spec.name}.c"], encoding="utf-8")
    (tmp_path / f"{default_spec.name}.h").write_text(generate_c(default_spec, "spec.yaml")[f"{default_spec.name}.h"],
                                                      encoding="utf-8")
    obj = tmp_path / "s.o"
    subprocess.run(["arm-none-eabi-gcc", *m4f.C_FLAGS, "-O2", "-ffunction-sections", "-c", str(tmp_path / "s.c"),
                    "-o", str(obj)], check=True)
    dis = subprocess.run(["arm-none-eabi-objdump", "-dr", "-j", f".text.{default_spec.name}_set_param_f", str(obj)],
                         check=True, capture_output=True, text=True).stdout
    calls = {line.split()[-1] for line in dis.splitlines() if "R_ARM_THM_CALL" in line or "R_ARM_THM_JUMP24" in line}
    assert calls and not {c for c in calls if c.startswith("__aeabi_d") or c.startswith("__aeabi_f2d")}, calls
    double = subprocess.run(["arm-none-eabi-objdump", "-dr", "-j", f".text.{default_spec.name}_set_param", str(obj)],
                            check=True, capture_output=True, text=True).stdout
    assert "__aeabi_d" in double  # the check above would see them if they were there


# ---------------------------------------------------------------- random specs


def _spec(text: str) -> ir.Spec:
    return parse_spec(text, "rnd.yaml", {})


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(spec_texts(name="rnd", real=None))
def test_random_specs_x86(text: str) -> None:
    spec = _spec(text)
    cases = _cases(spec, 300)
    _check(spec, cases, _x86(spec, cases), "x86")


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(spec_texts(name="rnd", real="float32"))
def test_random_specs_m4f(tmp_path: Path, text: str) -> None:
    spec = _spec(text)
    cases = _cases(spec, 10)
    got = _m4f(spec, cases, tmp_path / spec.source_hash[:12])
    _check(spec, cases, got, "m4f")
    assert got == _x86(spec, cases)


@pytest.mark.parametrize("rate", [50, 200, 400, 1000, 97.5])
def test_other_rates(rate: Any, default_spec: ir.Spec) -> None:
    """The exact integer paths at rates with other tick lengths (400 Hz: 2.5 ms), and the double
    fallback at a rate whose tick length is no short binary fraction (97.5 Hz)."""
    text = (Path(default_spec.file).read_text(encoding="utf-8")
            .replace("rate_hz: 100", f"rate_hz: {rate}", 1))
    spec = parse_spec(text, "carry_assist.yaml", {})
    assert spec.rate_hz == rate
    cases = _cases(spec, 2000, seed=rate if isinstance(rate, int) else 3)
    _check(spec, cases, _x86(spec, cases), f"x86 at {rate} Hz")
    exact = "gs_alpha_f(" in generate_c(spec, "s.yaml")[f"{spec.name}.c"]
    assert exact == (rate != 97.5)


# ---------------------------------------------------------------- the runtime core's float path

_CORE_DRIVER = """#include <string.h>
#include "gs_core.h"

int fsc_apply(uint32_t id, const uint8_t *data, uint8_t len, uint8_t *ack, uint32_t *ack_id, uint8_t *params);
int fsc_params_size(void);

static gs_core fsc;

int fsc_params_size(void)
{
    return (int)sizeof fsc.params;
}

/* Defaults, one received frame, one tick: the tick's first frame (the ack) and the parameters. */
int fsc_apply(uint32_t id, const uint8_t *data, uint8_t len, uint8_t *ack, uint32_t *ack_id, uint8_t *params)
{
    gs_frame f;
    gs_frame out[GS_CORE_MAX_TX];
    size_t n;
    gs_core_init(&fsc);
    memset(&f, 0, sizeof f);
    f.id = id;
    f.len = len;
    memcpy(f.data, data, len);
    (void)gs_core_rx(&fsc, &f, 0u);
    n = gs_core_tick(&fsc, 0u, out, GS_CORE_MAX_TX);
    memcpy(ack, out[0].data, 8);
    *ack_id = out[0].id;
    memcpy(params, &fsc.params, sizeof fsc.params);
    return (int)n;
}
"""
_CORE_DECLS = ["int fsc_apply(uint32_t id, const uint8_t *data, uint8_t len, uint8_t *ack, uint32_t *ack_id, "
               "uint8_t *params);", "int fsc_params_size(void);"]


def test_runtime_core_float_path_acks_and_applies_as_the_double_path(default_spec: ir.Spec) -> None:
    """gs_core built with -DGS_PARAM_FLOAT32 (as the firmware is) queues the request as a float and
    applies it with the float setter: the same ack frame and the same parameters as the Linux
    build (double), for the declared values of every parameter sent as ParamSet frames."""
    from cffi import FFI

    from gaitspec.backends.runtime_build import RUNTIME_SRC, runtime_generated
    from gaitspec.can.binding import load_can_binding

    binding = load_can_binding(default_spec, Path(default_spec.file).parent / "bindings" / "can_carry_assist.yaml")
    files = runtime_generated(default_spec, binding, "carry_assist.yaml", "can_carry_assist.yaml")
    for rel in ("core/gs_core.c", "core/gs_core.h", "core/gs_frame.h", "gaitspec_runtime.h"):
        files[Path(rel).name] = (RUNTIME_SRC / rel).read_text(encoding="utf-8")
    files["fsc_driver.c"] = _CORE_DRIVER
    libs = {mode: compile_extension(f"gsfsc{mode}_", files, _CORE_DECLS, defines).lib
            for mode, defines in (("d", []), ("f", ["-DGS_PARAM_FLOAT32"]))}
    ffi = FFI()
    size = libs["d"].fsc_params_size()
    assert size == libs["f"].fsc_params_size()
    sent = 0
    for p in default_spec.params:
        for v in _declared(default_spec, p):
            try:
                fid, data = binding.encode_param_set(p.index, v)
            except (ValueError, OverflowError):
                continue  # a value the codec cannot put in the frame
            got = {}
            for mode, lib in libs.items():
                ack, ack_id, params = ffi.new("uint8_t[8]"), ffi.new("uint32_t[1]"), ffi.new("uint8_t[]", size)
                n = lib.fsc_apply(fid, data, len(data), ack, ack_id, params)
                got[mode] = (n, ack_id[0], bytes(ack), bytes(params))
            assert got["d"] == got["f"], f"{p.name} = {v!r}"
            sent += 1
    assert sent > 5 * len(default_spec.params)
