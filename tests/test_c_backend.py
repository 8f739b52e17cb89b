"""The C backend: committed output is current, strict compiles, the format lock, the C API."""

from __future__ import annotations

import dataclasses
import itertools
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gaitspec import GENERATOR_FORMAT, ir
from gaitspec.backends.c_model import generate_c, write_c
from gaitspec.cli import main
from gaitspec.errors import SpecError
from gaitspec.frontend import load_spec
from gaitspec.sim.native.cbridge import first_difference, run_c
from gaitspec.sim.traces.runner import run_python
from gaitspec.sim.traces.tracefile import load_trace

from .conftest import DEFAULT_SPEC, ROOT, spec_from

GENERATED = ROOT / "generated_c"
RUNTIME = ROOT / "hw_runtime"
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion", "-Wdouble-promotion",
          "-Wshadow", "-ffp-contract=off"]
COMPILERS = [c for c in ("gcc", "clang") if shutil.which(c)]


def _spec(real: str = "float32") -> ir.Spec:
    spec = load_spec(DEFAULT_SPEC)
    return spec if spec.real == real else dataclasses.replace(spec, real=real)


def _cc(args: list[str], cc: str = "gcc") -> subprocess.CompletedProcess[str]:
    return subprocess.run([cc, *args], capture_output=True, text=True)


def test_committed_c_is_current() -> None:
    files = generate_c(load_spec(DEFAULT_SPEC), "spec/carry_assist.yaml")
    for name, text in files.items():
        assert (GENERATED / name).read_text() == text, (
            f"generated_c/{name} is stale: run `gaitspec generate spec/carry_assist.yaml --c-dir generated_c`")


def test_write_c_cites_a_relative_spec_path(tmp_path: Path) -> None:
    paths = write_c(load_spec(DEFAULT_SPEC), tmp_path)
    assert sorted(p.name for p in paths) == ["carry_assist.c", "carry_assist.h"]
    text = (tmp_path / "carry_assist.c").read_text()
    assert re.search(r"/\* spec carry_assist\.yaml:\d+ \*/|carry_assist\.yaml:\d+", text)
    assert str(ROOT) not in text and str(tmp_path) not in text


@pytest.mark.parametrize("real", ["float32", "float64"])
@pytest.mark.parametrize("opt", ["-O0", "-O2"])
@pytest.mark.parametrize("cc", COMPILERS)
def test_compiles_without_warnings(tmp_path: Path, cc: str, opt: str, real: str) -> None:
    write_c(_spec(real), tmp_path, "spec/carry_assist.yaml")
    for monitor in ("0", "1"):
        res = _cc([*STRICT, opt, f"-DCARRY_ASSIST_CHECK_INVARIANTS={monitor}", "-c", str(tmp_path / "carry_assist.c"),
                   "-o", str(tmp_path / "x.o")], cc)
        assert res.returncode == 0 and not res.stderr, res.stderr


def test_step_needs_no_library_and_has_no_globals(tmp_path: Path) -> None:
    """No libm, no malloc, no data or bss: the object file references nothing and defines only code."""
    write_c(_spec(), tmp_path, "spec/carry_assist.yaml")
    obj = tmp_path / "x.o"
    assert _cc([*STRICT, "-O2", "-c", str(tmp_path / "carry_assist.c"), "-o", str(obj)]).returncode == 0
    nm = subprocess.run(["nm", str(obj)], capture_output=True, text=True, check=True).stdout
    kinds = {line.split()[-2]: line.split()[-1] for line in nm.splitlines() if line.strip()}
    assert not [s for k, s in kinds.items() if k == "U"], nm
    assert not [line for line in nm.splitlines() if re.search(r"\s[BbDdCc]\s", line)], nm
    text = (tmp_path / "carry_assist.c").read_text() + (tmp_path / "carry_assist.h").read_text()
    assert "#include <math.h>" not in text and "malloc" not in text


def _format_check(tmp_path: Path, generated_format: int, runtime_first: bool) -> subprocess.CompletedProcess[str]:
    files = generate_c(_spec(), "spec/carry_assist.yaml")
    header = files["carry_assist.h"]
    if generated_format != GENERATOR_FORMAT:
        header = header.replace(f"_GENERATOR_FORMAT {GENERATOR_FORMAT}", f"_GENERATOR_FORMAT {generated_format}")
        header = header.replace(f"GAITSPEC_GENERATED_FORMAT {GENERATOR_FORMAT}", f"GAITSPEC_GENERATED_FORMAT {generated_format}")
    (tmp_path / "carry_assist.h").write_text(header)
    includes = ['#include "gaitspec_runtime.h"', '#include "carry_assist.h"']
    if not runtime_first:
        includes.reverse()
    (tmp_path / "main.c").write_text("\n".join([*includes, "int main(void) { return 0; }", ""]))
    return _cc([*STRICT, "-I", str(tmp_path), "-I", str(RUNTIME), "-c", str(tmp_path / "main.c"), "-o", str(tmp_path / "m.o")])


@pytest.mark.parametrize("runtime_first", [True, False])
def test_runtime_refuses_another_generator_format(tmp_path: Path, runtime_first: bool) -> None:
    assert _format_check(tmp_path, GENERATOR_FORMAT, runtime_first).returncode == 0
    res = _format_check(tmp_path, GENERATOR_FORMAT + 1, runtime_first)
    assert res.returncode != 0
    assert "#error" in res.stderr and "regenerate" in res.stderr


def test_header_carries_hash_and_format() -> None:
    spec = load_spec(DEFAULT_SPEC)
    header = generate_c(spec, "spec/carry_assist.yaml")["carry_assist.h"]
    assert f'#define CARRY_ASSIST_SPEC_HASH "{spec.source_hash}"' in header
    assert f"#define CARRY_ASSIST_SPEC_HASH32 UINT32_C(0x{spec.source_hash[:8]})" in header
    assert f"#define CARRY_ASSIST_GENERATOR_FORMAT {GENERATOR_FORMAT}" in header


def test_every_guard_and_output_cites_the_spec() -> None:
    spec = load_spec(DEFAULT_SPEC)
    source = generate_c(spec, "spec/carry_assist.yaml")["carry_assist.c"]
    for m in spec.machines:
        for t in m.transitions:
            assert f"spec/carry_assist.yaml:{t.loc.line}: {t.text} */" in source
    for o in spec.outputs:
        assert f"/* output {o.name}, spec/carry_assist.yaml:{o.loc.line} */" in source
    assert source.count("default: /* defensive") == len(spec.machines)


_API_TEST = r"""
#include <stdio.h>
#include <string.h>
#include "carry_assist.h"

static int fails = 0;
#define CHECK(c) do { if (!(c)) { printf("FAIL line %d: %s\n", __LINE__, #c); fails++; } } while (0)

int main(void)
{
    carry_assist_params p;
    carry_assist_state s;
    carry_assist_inputs in = {0};
    carry_assist_outputs o;
    double nan = 0.0;
    nan = nan / nan;
    carry_assist_params_init(&p);
    CHECK(carry_assist_set_param(&p, CARRY_ASSIST_PARAM_DEBOUNCE_MS, 80.0) == CARRY_ASSIST_OK
          && p.debounce_ms__ticks == 8u);
    CHECK(carry_assist_set_param(&p, CARRY_ASSIST_PARAM_K_MYO, 41.0) == CARRY_ASSIST_ERANGE);
    CHECK(carry_assist_set_param(&p, CARRY_ASSIST_PARAM_K_MYO, nan) == CARRY_ASSIST_ERANGE);
    CHECK(p.k_myo == 10.0f);
    CHECK(carry_assist_set_param(&p, CARRY_ASSIST_PARAM_K_MYO, 40.0) == CARRY_ASSIST_OK && p.k_myo == 40.0f);
    CHECK(carry_assist_set_param(&p, CARRY_ASSIST_PARAM_FRAMEWORK, 1.5) == CARRY_ASSIST_ERANGE);
    CHECK(carry_assist_set_param(&p, CARRY_ASSIST_PARAM_FRAMEWORK, 4.0) == CARRY_ASSIST_ERANGE);
    CHECK(carry_assist_set_param(&p, CARRY_ASSIST_PARAM_FRAMEWORK, -1.0) == CARRY_ASSIST_ERANGE);
    CHECK(carry_assist_set_param(&p, CARRY_ASSIST_PARAM_FRAMEWORK, 2.0) == CARRY_ASSIST_OK
          && p.framework == CARRY_ASSIST_FRAMEWORK_ACTUATORS_VELOCITY);
    CHECK(carry_assist_set_param(&p, (carry_assist_param_id)99, 0.0) == CARRY_ASSIST_EUNKNOWN);
    CHECK(carry_assist_set_param(&p, CARRY_ASSIST_PARAM_DEBOUNCE_MS, 95.0) == CARRY_ASSIST_OK
          && p.debounce_ms__ticks == 10u);
    carry_assist_params_init(&p);
    CHECK(carry_assist_set_param(&p, CARRY_ASSIST_PARAM_K_MYO, 10.0) == CARRY_ASSIST_OK);
    CHECK(carry_assist_set_param(&p, CARRY_ASSIST_PARAM_K_DOUBLE, 0.5) == CARRY_ASSIST_OK);
    carry_assist_init(&s);
    in.emg = 0.5f; in.enable = 1u;
    carry_assist_step(&s, &p, &in, &o);
    CHECK(s.gait == CARRY_ASSIST_GAIT_DOUBLE_STANCE && o.tau_l == 2.5f);
    /* a corrupted state value enters fault (gait) or the initial state (legs, which have no fault) */
    s.gait = 77u; s.leg_l = 9u;
    carry_assist_step(&s, &p, &in, &o);
    CHECK(s.gait == CARRY_ASSIST_GAIT_FAULT && o.tau_l == 0.0f && o.tau_r == 0.0f);
    CHECK(s.leg_l == CARRY_ASSIST_LEG_L_STANCE && s.leg_l__ticks == 0u);
    CHECK(strcmp(carry_assist_gait_state_name(CARRY_ASSIST_GAIT_SINGLE_STANCE_L), "single_stance_l") == 0);
    CHECK(strcmp(carry_assist_leg_r_state_name(CARRY_ASSIST_LEG_R_SWING), "swing") == 0);
    CHECK(strcmp(carry_assist_gait_state_name(77u), "?") == 0);
    return fails;
}
"""


def test_c_api_setter_and_defensive_default(tmp_path: Path) -> None:
    write_c(_spec(), tmp_path, "spec/carry_assist.yaml")
    (tmp_path / "api.c").write_text(_API_TEST)
    exe = tmp_path / "api"
    res = _cc(["-std=c99", "-O2", "-ffp-contract=off", "-I", str(tmp_path), str(tmp_path / "api.c"),
               str(tmp_path / "carry_assist.c"), "-o", str(exe)])
    assert res.returncode == 0, res.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout


def test_run_c_checks_parameters_like_the_model() -> None:
    spec = load_spec(DEFAULT_SPEC)
    trace = load_trace(spec, ROOT / "python_sim" / "data" / "gaitpdb_GaCo01_01.csv").slice(0, 10)
    for bad in ({"k_myo": 41}, {"nope": 1}, {"framework": "walking"}, {"framework": 4}, {"framework": 1.0},
                {"emg_max": float("nan")}):
        with pytest.raises(ValueError) as c_err:
            run_c(spec, trace, bad)
        with pytest.raises(ValueError) as py_err:
            run_python(spec, trace, bad)
        assert str(c_err.value) == str(py_err.value)


@pytest.mark.parametrize("recording, framework", [
    ("gaitpdb_GaCo01_01.csv", "foot_sensors"), ("gaitpdb_GaCo03_01.csv", "foot_sensors_2"),
    ("gaitprint_healthy_young.csv", "actuators_velocity"),
])
def test_c_agrees_with_python_on_the_recordings(recording: str, framework: str) -> None:
    spec = load_spec(DEFAULT_SPEC)
    trace = load_trace(spec, ROOT / "python_sim" / "data" / recording)
    params = {"framework": framework, "ramp": "minjerk", "ramp_on_ms": 120, "ramp_off_ms": 60}
    py, c = run_python(spec, trace, params), run_c(spec, trace, params)
    assert first_difference(spec, py, c) is None
    for o in py.outputs:
        assert np.array_equal(py.outputs[o].view(np.int64), c.outputs[o].view(np.int64))
    assert py.violated == c.violated
    assert len(set(py.states["gait"])) >= 3  # the recording exercises the machine


def test_names_that_collide_in_c_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = """
gaitspec: 1
name: clash
rate_hz: 100
inputs:
  x: {range: [0, 1], fresh_ms: 10}
machines:
  a: {initial: b_c, states: [b_c]}
  a_b: {initial: c, states: [c]}
outputs:
  y: {expr: "x", range: [0, 1]}
"""
    with pytest.raises(SpecError, match="CLASH_A_B_C"):
        generate_c(spec_from(text), "t.yaml")
    path = tmp_path / "clash.yaml"
    path.write_text(text)
    assert main(["generate", str(path), "-o", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    # located at the second of the two states (the text starts with a blank line)
    assert err.startswith(f"{path}:9:30:") and "state a_b.c and state a.b_c both become the C name CLASH_A_B_C" in err
    assert "Traceback" not in err
    assert main(["validate", str(path)]) == 2  # validate refuses what generate would
    assert "CLASH_A_B_C" in capsys.readouterr().err


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_generated_step_gives_the_hand_written_outputs() -> None:
    from gaitspec.bench import step_cost

    rows = step_cost.run(ticks=1500, builds=[("gcc", "-O2")])
    for r in rows:
        assert r.same, f"{r.case.label}: the hand-written and the generated step disagree"
        assert r.ratio <= 1.2, r  # a guard against a generator regression; the bench's target is 1.0
        if r.case.fault:  # a faulted step from the first tick on
            assert r.faulted == r.ticks, r
        if r.case.insole_fails:  # auto: the left leg onto the hips from the failure on, no fault
            assert r.on_hips == r.ticks - r.ticks // 2 and r.faulted == 0, r


# ---------------------------------------------------------------- builds that break the numerics

BAD_BUILDS = {
    "-ffast-math": (["-std=c99", "-O2", "-ffast-math"], "-ffast-math"),
    "-ffinite-math-only": (["-std=c99", "-O2", "-ffinite-math-only"], "-ffinite-math-only"),
    "-Ofast": (["-std=c99", "-Ofast"], "-ffast-math"),
}


@pytest.mark.parametrize("cc", COMPILERS)
@pytest.mark.parametrize("build", sorted(BAD_BUILDS))
def test_header_refuses_builds_that_assume_no_nan(tmp_path: Path, cc: str, build: str) -> None:
    """Under these flags a NaN EMG passed the range check and reached the torque: refused."""
    write_c(_spec(), tmp_path, "spec/carry_assist.yaml")
    flags, what = BAD_BUILDS[build]
    res = _cc([*flags, "-c", str(tmp_path / "carry_assist.c"), "-o", str(tmp_path / "x.o")], cc)
    assert res.returncode != 0
    assert "#error" in res.stderr and f"CARRY_ASSIST: built with {what}" in res.stderr, res.stderr


@pytest.mark.parametrize("std", [["-std=gnu99"], ["-std=gnu11"], []])
def test_header_refuses_gcc_in_gnu_mode(tmp_path: Path, std: list[str]) -> None:
    """gcc in GNU C mode fuses a*b+c into FMA (another output on x86 with FMA, and on the M4F)."""
    write_c(_spec(), tmp_path, "spec/carry_assist.yaml")
    res = _cc([*std, "-O2", "-c", str(tmp_path / "carry_assist.c"), "-o", str(tmp_path / "x.o")], "gcc")
    assert res.returncode != 0 and "gcc in GNU C mode contracts into FMA" in res.stderr, res.stderr


def _asm(tmp_path: Path, cc: list[str], source: Path) -> str:
    out = tmp_path / "x.s"
    res = subprocess.run([*cc, "-S", str(source), "-o", str(out)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return out.read_text()


@pytest.mark.skipif(shutil.which("clang") is None, reason="clang is not installed")
def test_clang_contracts_nothing_thanks_to_the_pragma(tmp_path: Path) -> None:
    """clang contracts within a statement in every C mode; the .c's `#pragma STDC FP_CONTRACT OFF`
    stops it (gnu99 with FMA hardware: no fused multiply-add), and without the pragma it fuses."""
    write_c(_spec(), tmp_path, "spec/carry_assist.yaml")
    clang = ["clang", "-std=gnu99", "-O2", "-march=haswell", "-I", str(tmp_path)]
    assert "vfmadd" not in _asm(tmp_path, clang, tmp_path / "carry_assist.c")
    text = (tmp_path / "carry_assist.c").read_text()
    assert text.count("#pragma STDC FP_CONTRACT OFF") == 1
    bare = tmp_path / "bare.c"
    bare.write_text(text.replace("#pragma STDC FP_CONTRACT OFF", ""))
    assert "vfmadd" in _asm(tmp_path, clang, bare)  # the control: the pragma is what prevents it


@pytest.mark.parametrize("cc", COMPILERS)
def test_the_documented_build_line_builds(tmp_path: Path, cc: str) -> None:
    write_c(_spec(), tmp_path, "spec/carry_assist.yaml")
    res = _cc([*STRICT, "-O2", "-march=native", "-c", str(tmp_path / "carry_assist.c"), "-o", str(tmp_path / "x.o")],
              cc)
    assert res.returncode == 0 and not res.stderr, res.stderr


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None, reason="arm-none-eabi-gcc is not installed")
def test_cortex_m4f_build_refuses_gnu_mode_and_fuses_nothing_in_c99(tmp_path: Path) -> None:
    write_c(_spec(), tmp_path, "spec/carry_assist.yaml")
    arm = ["arm-none-eabi-gcc", "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-O2"]
    res = subprocess.run([*arm, "-std=gnu99", "-c", str(tmp_path / "carry_assist.c"), "-o", str(tmp_path / "x.o")],
                         capture_output=True, text=True)
    assert res.returncode != 0 and "GNU C mode" in res.stderr
    asm = _asm(tmp_path, [*arm, "-std=c99", "-ffp-contract=off"], tmp_path / "carry_assist.c")
    assert not re.search(r"\bvf(ma|ms|nma|nms)\b", asm)  # fused forms (vmla rounds twice, as the model does)


# ---------------------------------------------------------------- the C a firmware engineer reads


def test_generated_c_reads_like_hand_written_code() -> None:
    files = generate_c(load_spec(DEFAULT_SPEC), "spec/carry_assist.yaml")
    source, header = files["carry_assist.c"], files["carry_assist.h"]
    for name, text in files.items():
        long = [line for line in text.splitlines() if len(line) > 120]
        assert not long, f"{name}: {long[:3]}"
    # slot names say what they hold
    assert not re.search(r"\bprev__\d|\blp__\b|ramp__", source + header)
    for name in ("prev_hv_r", "prev_hv_l", "prev2_hv_l", "lp_hv_l"):
        assert re.search(rf"\b{name};", header), name
    # one ramp helper over a per-output ramp struct, one finiteness helper
    assert source.count("static inline float gs_ramp(carry_assist_ramp *r") == 1
    assert source.count("gs_ramp(&s->ramp_k_l,") == 1 and source.count("gs_ramp(&s->ramp_k_r,") == 1
    assert "(x - x) == 0.0f" in source and source.count("- v__") == 0
    assert re.search(r"gs_is_finite\(v__tau_l\)", source)
    # the wildcard `not sensors_ok -> fault` comes first in every state it leaves: tested once
    assert source.count("!gs_sig_sensors_ok(in, ") == 1
    # after `!in->enable` failed, no later guard of that state tests `in->enable &&` again
    for case in re.split(r"\n\s*case ", source[source.index("void carry_assist_step("):]):
        if "(!in->enable)" in case:
            assert "in->enable &&" not in case.split("(!in->enable)", 1)[1], case
    # what nothing reads is not computed: fs8 is read by nothing; the gait machine counts its
    # ticks only for the one wait it has (fault -> disabled after ramp_off_ms)
    assert "sig__fs8" not in source and "(void)" not in source.split("_step(")[1]
    assert source.count("t >= p->ramp_off_ms__ticks") == 1
    assert "const char *carry_assist_gait_state_name(uint8_t state);" in header


def test_bool_inputs_are_bytes_where_nonzero_is_true() -> None:
    header = generate_c(load_spec(DEFAULT_SPEC), "spec/carry_assist.yaml")["carry_assist.h"]
    assert re.search(r"/\* nonzero is true,(?:(?!\*/).)*\*/\s*uint8_t enable;", header, flags=re.S)
    assert not re.search(r"^\s*bool enable;", header, flags=re.M)


# ---------------------------------------------------------------- the C structs seen through cffi


def _cdef_of(header: str) -> str:
    """The typedef structs and the API of a generated header, without comments, for cffi."""
    text = re.sub(r"/\*.*?\*/", "", header, flags=re.S)
    structs = re.findall(r"typedef struct \{[^}]*\} \w+;", text)
    enums = re.findall(r"typedef enum \{[^}]*\} \w+;|^enum \{[^}]*\};", text, flags=re.M)
    funcs = re.findall(r"^(?:void|int|const char \*)[^;(]*\([^;]*\);", text, flags=re.M)
    return "\n".join(["typedef float carry_assist_real;", *enums, *structs, *funcs])


@pytest.fixture(scope="module")
def c_structs(tmp_path_factory: pytest.TempPathFactory) -> object:
    """The generated step compiled with cffi against the header's own struct declarations
    (API mode: cffi checks every declared field against the compiler's layout)."""
    import importlib
    import sys

    import cffi

    tmp = tmp_path_factory.mktemp("cstructs")
    write_c(_spec(), tmp, "spec/carry_assist.yaml")
    ffi = cffi.FFI()
    ffi.cdef(_cdef_of((tmp / "carry_assist.h").read_text()))
    ffi.set_source("_carry_assist_structs", '#include "carry_assist.h"', sources=[str(tmp / "carry_assist.c")],
                   include_dirs=[str(tmp)], extra_compile_args=["-std=c99", "-ffp-contract=off"])
    ffi.compile(tmpdir=str(tmp), verbose=False)
    sys.path.insert(0, str(tmp))
    try:
        return importlib.import_module("_carry_assist_structs")
    finally:
        sys.path.pop(0)


def _step_with_enable(mod: Any, byte: int) -> tuple[int, float]:
    ffi, lib = mod.ffi, mod.lib
    p, s = ffi.new("carry_assist_params *"), ffi.new("carry_assist_state *")
    inp, out = ffi.new("carry_assist_inputs *"), ffi.new("carry_assist_outputs *")  # zeroed: every input fresh
    lib.carry_assist_params_init(p)
    lib.carry_assist_init(s)
    inp.emg = 0.5
    ffi.cast("uint8_t *", ffi.addressof(inp, "enable"))[0] = byte  # the byte a runtime would write
    lib.carry_assist_step(s, p, inp, out)
    return int(s.gait), float(out.tau_l)


@pytest.mark.parametrize("byte", [1, 2, 255])
def test_any_nonzero_enable_byte_is_true(c_structs: Any, byte: int) -> None:
    """A runtime that writes 2 or 255 into a `bool` was undefined behaviour; a uint8_t is not."""
    from gaitspec.sim.traces.runner import load_model_file

    gait, tau = _step_with_enable(c_structs, byte)
    assert (gait, tau) == (c_structs.lib.CARRY_ASSIST_GAIT_DOUBLE_STANCE, 2.5)
    model = load_model_file(ROOT / "python_sim" / "models" / "carry_assist.py").Controller()
    py_out, py_states = model.step({"fsr_l": [0.0] * 8, "fsr_r": [0.0] * 8, "hip_vel_l": 0.0, "hip_vel_r": 0.0,
                                    "emg": 0.5, "enable": byte})
    assert py_states["gait"] == "double_stance" and float(py_out["tau_l"]) == tau
    assert _step_with_enable(c_structs, 0) == (c_structs.lib.CARRY_ASSIST_GAIT_DISABLED, 0.0)


def test_structs_have_no_padding_between_fields(c_structs: Any) -> None:
    """Fields ordered by alignment: each starts where the one before it ends (the header's
    negative-array typedefs say the same to the compiler)."""
    ffi = c_structs.ffi
    for name in ("inputs", "params", "state", "outputs", "ramp"):
        fields = ffi.typeof(f"carry_assist_{name}").fields
        assert len(fields) >= 2
        for (a, fa), (b, fb) in itertools.pairwise(fields):
            assert fb.offset == fa.offset + ffi.sizeof(fa.type), f"carry_assist_{name}: padding between {a} and {b}"


def test_run_c_in_chunks_keeps_state_between_them(monkeypatch: pytest.MonkeyPatch) -> None:
    """A long trace runs in chunks (bounded copies); the state, ramps and parameters carry over
    chunk boundaries, so a chunk of 7 ticks gives the same run as one call and as the model."""
    from gaitspec.sim.native import cbridge

    spec = load_spec(DEFAULT_SPEC)
    trace = load_trace(spec, ROOT / "python_sim" / "data" / "gaitpdb_GaCo02_01.csv")
    params = {"ramp": "smoothstep", "ramp_on_ms": 80, "ramp_off_ms": 40, "k_myo": 12}
    whole = run_c(spec, trace, params)
    monkeypatch.setattr(cbridge, "CHUNK_TICKS", 7)
    chunked = run_c(spec, trace, params)
    assert first_difference(spec, whole, chunked) is None
    assert first_difference(spec, run_python(spec, trace, params), chunked) is None
    for o in whole.outputs:
        assert np.array_equal(whole.outputs[o].view(np.int64), chunked.outputs[o].view(np.int64))
