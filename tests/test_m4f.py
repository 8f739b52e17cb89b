"""The generated C on a bare-metal Cortex-M4F (QEMU mps2-an386) computes what the x86 build
computes, bit for bit: every machine state and output bit pattern (NaN canonicalised) and the
violated invariants, at -O2 and -O0, on recorded gait, on a ramped variant and on inputs that
are NaN, infinite, out of range or stale. The x86 build agrees with the Python model on the same
traces, so the M4F does too.

No skips: CI installs the cross compiler and QEMU through setup.sh, and a missing tool fails
each test with the package to install.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gaitspec import ir
from gaitspec.sim.native import m4f
from gaitspec.sim.native.cbridge import first_difference, run_c
from gaitspec.sim.synthetic import GaitParams, SensorFault, synthetic_trace
from gaitspec.sim.traces.runner import run_python
from gaitspec.sim.traces.trace import NEVER_MS, Trace
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace

TICKS = 400
START = 500  # into the recording: walking, past the first steps
ACTUATORS = {"framework": "actuators_velocity"}
MINJERK = {"ramp": "minjerk", "ramp_on_ms": 100, "ramp_off_ms": 60}


@pytest.fixture(scope="module", autouse=True)
def _tools() -> None:
    missing = None
    try:
        m4f.require("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size", "qemu-system-arm")
    except m4f.ToolMissing as e:
        missing = str(e)
    if missing:
        pytest.fail(missing, pytrace=False)


def _excerpt(spec: ir.Spec, recording: str) -> Trace:
    return load_trace(spec, bundled_recording(recording)).slice(START, START + TICKS)


def _corrupt(trace: Trace) -> Trace:
    """The excerpt with bad samples in every input: NaN, infinities, -0, out of range, stale, none."""
    rng = np.random.default_rng(7)
    values = {k: np.array(v, dtype=np.float64) for k, v in trace.values.items()}
    ages = {k: np.array(v, dtype=np.uint32) for k, v in trace.ages_ms.items()}
    n = trace.ticks
    values["emg"] = rng.uniform(0.0, 1.0, n)  # the recordings hold it constant: vary the torque
    bad = [np.nan, np.inf, -np.inf, -0.0, 1e9, -1e9]
    for name, v in values.items():
        rows = rng.choice(n, size=n // 10, replace=False)
        picks = rng.choice(len(bad), size=rows.size)
        flat = v.reshape(n, -1)
        flat[rows, rng.integers(0, flat.shape[1], rows.size)] = np.asarray(bad)[picks]
        stale = rng.choice(n, size=n // 20, replace=False)
        ages[name][stale] = rng.choice([31, 101, 1000, NEVER_MS], size=stale.size).astype(np.uint32)
    values["enable"][150:170] = 0.0  # released, then taken again
    return Trace(trace.rate_hz, trace.time_s, values, ages, {}, f"{trace.source}, corrupted")


def _case(spec: ir.Spec, name: str) -> tuple[Trace, dict[str, Any] | None]:
    gaitpdb, gaitprint = _excerpt(spec, "gaitpdb_GaCo01_01.csv"), _excerpt(spec, "gaitprint_healthy_young.csv")
    return {
        "gaitpdb foot_sensors": (gaitpdb, None),
        "gaitprint actuators_velocity": (gaitprint, ACTUATORS),
        "gaitpdb minjerk ramps": (gaitpdb, MINJERK),
        "corrupted foot_sensors": (_corrupt(gaitpdb), None),
        "corrupted actuators_velocity": (_corrupt(gaitprint), ACTUATORS),
    }[name]


def _check(spec: ir.Spec, trace: Trace, params: dict[str, Any] | None, out_dir: Path, opt: str) -> m4f.M4fRun:
    elf = m4f.build_firmware(spec, trace, params, out_dir, opt=opt)
    stdout, status = m4f.run_qemu(elf)
    assert status == 0, stdout
    run = m4f.parse_dump(spec, stdout)
    with np.errstate(all="ignore"):
        x86 = run_c(spec, trace, params)
        assert first_difference(spec, run_python(spec, trace, params), x86) is None
    bad = m4f.compare_with_x86(spec, trace, params, run, x86)
    assert bad is None, f"M4F and x86 differ at tick {bad[0]}: {bad[1]}"
    return run


@pytest.mark.parametrize("opt", ["-O2", "-O0"])
@pytest.mark.parametrize("name", ["gaitpdb foot_sensors", "gaitprint actuators_velocity", "gaitpdb minjerk ramps",
                                  "corrupted foot_sensors", "corrupted actuators_velocity"])
def test_m4f_matches_x86(default_spec: ir.Spec, tmp_path: Path, name: str, opt: str) -> None:
    trace, params = _case(default_spec, name)
    run = _check(default_spec, trace, params, tmp_path, opt)
    assert run.result is not None
    states = run.result.states["gait"]
    if name.startswith("corrupted"):
        assert (states == 0).any() and (states == 4).any()  # reached disabled and fault
    else:
        assert len(set(states.tolist())) >= 3  # walking: double and both single stances


def test_m4f_auto_insole_failing_mid_walk(default_spec: ir.Spec, tmp_path: Path) -> None:
    """Framework auto on a synthetic walk whose left insole drops out for a second: the left leg
    goes onto the hip encoders and comes back, on the M4F as in the model, without a fault."""
    fault = SensorFault(at_s=1.5, duration_s=1.0, input="fsr_l", kind="dropout")
    trace = synthetic_trace(default_spec, GaitParams(duration_s=(TICKS - 1) / 100.0, events=(fault,)), rate_hz=100.0)
    params = {"framework": "auto", "return_ms": 300}
    run = _check(default_spec, trace, params, tmp_path, "-O2")
    assert run.result is not None
    source = run.result.outputs["source_l"]
    assert source[:150].max() == 0 and source[160:250].min() == 1 and source[-50:].max() == 0
    assert run.result.outputs["source_r"].max() == 0
    assert not (run.result.states["gait"] == 4).any()


def test_m4f_matches_x86_float64(default_spec: ir.Spec, tmp_path: Path) -> None:
    """Doubles are soft-float on the M4F's single-precision FPU, and still agree."""
    spec = dataclasses.replace(default_spec, real="float64")
    trace, params = _case(spec, "corrupted foot_sensors")
    _check(spec, trace, params, tmp_path, "-O2")


def test_quiet_build_checksum(default_spec: ir.Spec, tmp_path: Path) -> None:
    """The build the cost benchmark runs (no dump, no monitor) hashes to the x86 result."""
    trace, params = _case(default_spec, "gaitpdb minjerk ramps")
    elf = m4f.build_firmware(default_spec, trace, params, tmp_path, dump=False, monitor=False)
    stdout, status = m4f.run_qemu(elf, icount=True)
    run = m4f.parse_dump(default_spec, stdout)
    assert status == 0 and run.result is None and run.ticks == TICKS
    x86 = dataclasses.replace(run_c(default_spec, trace, params), violated=[])
    assert run.checksum == m4f.checksum(default_spec, x86)
    assert run.systick is not None and run.instructions() > 100 * TICKS


def test_step_references_no_libm(default_spec: ir.Spec, tmp_path: Path) -> None:
    trace, _ = _case(default_spec, "gaitpdb foot_sensors")
    m4f.build_firmware(default_spec, trace.slice(0, 1), None, tmp_path)
    needed = m4f.undefined_symbols(m4f.step_object(default_spec, tmp_path))
    libm = m4f.libm_symbols()
    assert "cosf" in libm and not needed & libm, sorted(needed & libm)
    # What it needs is libgcc's soft double arithmetic, for the parameter setter.
    assert all(s.startswith("__aeabi_") for s in needed), sorted(needed)


def test_refused_parameter_is_the_exit_status(default_spec: ir.Spec, tmp_path: Path) -> None:
    trace, _ = _case(default_spec, "gaitpdb foot_sensors")
    elf = m4f.build_firmware(default_spec, trace.slice(0, 1), {"ramp": "linear", "k_myo": 1000.0}, tmp_path)
    stdout, status = m4f.run_qemu(elf)
    assert status == 11, stdout  # 10 + the index of the refused parameter
    with pytest.raises(ValueError, match="not a carry_assist firmware run"):
        m4f.parse_dump(default_spec, stdout)
