"""The demo's sensor-fallback case: the left insole fails mid-walk and comes back (framework auto)."""

from __future__ import annotations

import contextlib
import io
import re
import struct
from pathlib import Path

import numpy as np
import pytest

from gaitspec import ir
from gaitspec.frontend import load_spec
from gaitspec.sim import demo
from gaitspec.sim.evaluation.fallback import STEP_TICKS
from gaitspec.sim.evaluation.fallback_plot import FallbackRuns, plot_fallback
from gaitspec.specs import bundled

from .conftest import ROOT


@pytest.fixture(scope="module")
def fallback(default_spec: ir.Spec) -> tuple[list[demo.FallbackCase], str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        cases = demo.run_fallback(default_spec)
    return cases, out.getvalue()


def _case(fallback: tuple[list[demo.FallbackCase], str], kind: str) -> demo.FallbackCase:
    return next(c for c in fallback[0] if c.fault.kind == kind)


def _ticks(fr: FallbackRuns) -> tuple[int, int]:
    k0, k1 = (int(np.searchsorted(fr.trace.time_s, s - 1e-9)) for s in fr.fault_s)
    return k0, k1


def _param(spec: ir.Spec, name: str) -> float:
    return float(next(p.default for p in spec.params if p.name == name))


def _fresh(spec: ir.Spec, name: str) -> float:
    return float(next(i.fresh_ms for i in spec.inputs if i.name == name) or 0.0)


def test_the_walk_has_both_sources_and_the_fault_only_where_it_is_scripted(
        default_spec: ir.Spec, fallback: tuple[list[demo.FallbackCase], str]) -> None:
    fr = _case(fallback, "dropout").runs
    k0, k1 = _ticks(fr)
    for name in ("fsr_l", "fsr_r", "hip_vel_l", "hip_vel_r"):
        assert np.all(np.isfinite(fr.clean.values[name])) and np.all(fr.clean.ages_ms[name] <= _fresh(default_spec, name))
    # The dropout stops the left insole's frames (its age grows) and nothing else.
    assert np.all(np.diff(fr.trace.ages_ms["fsr_l"][k0:k1].astype(np.int64)) > 0)
    assert np.array_equal(fr.trace.ages_ms["fsr_l"][:k0], fr.clean.ages_ms["fsr_l"][:k0])
    assert np.array_equal(fr.trace.ages_ms["fsr_l"][k1:], fr.clean.ages_ms["fsr_l"][k1:])
    for name in ("fsr_r", "hip_vel_l", "hip_vel_r", "emg"):
        assert np.array_equal(fr.trace.values[name], fr.clean.values[name])


def test_auto_keeps_assisting_on_the_hips_while_the_insole_is_out(
        default_spec: ir.Spec, fallback: tuple[list[demo.FallbackCase], str]) -> None:
    fr = _case(fallback, "dropout").runs
    auto, zero = fr.runs["auto"], fr.runs["fault_to_zero"]
    k0, k1 = _ticks(fr)
    gait = auto.state_names["gait"]
    # No fault at all in auto, and the gait keeps alternating through the failure.
    assert not np.any(auto.states["gait"] == gait.index("fault"))
    assert {"single_stance_l", "single_stance_r", "double_stance"} <= {gait[s] for s in auto.states["gait"][k0:k1]}
    # The left leg's source turns to the hips on the tick its insole is no longer valid (stale
    # after fresh_ms), or the next; the right leg never leaves its insole.
    invalid = k0 + int(np.flatnonzero(fr.trace.ages_ms["fsr_l"][k0:] > _fresh(default_spec, "fsr_l"))[0])
    source_l, source_r = auto.outputs["source_l"], auto.outputs["source_r"]
    switch = k0 + int(np.flatnonzero(source_l[k0:] == 1)[0])
    assert not np.any(source_l[:k0]) and 0 <= switch - invalid <= 1
    assert np.all(source_l[switch:k1] == 1) and not np.any(source_r)
    # Back on the insole once it has been valid for return_ms (plus the tick it takes).
    back = k1 + int(np.flatnonzero(source_l[k1:] == 0)[0])
    n_return = int(np.ceil(_param(default_spec, "return_ms") * default_spec.rate_hz / 1000.0))
    assert n_return <= back - k1 <= n_return + 1 and not np.any(source_l[back:])
    # Torque kept: every stride of the failure has torque on each leg; fault to zero has none.
    stride = int(1.5 * default_spec.rate_hz)
    assert all(np.any(auto.outputs[o][k:k + stride] > 0) for o in ("tau_l", "tau_r") for k in range(k0, k1 - stride, stride))
    fault = gait.index("fault")
    assert np.all(zero.states["gait"][invalid:k1] == fault) and zero.states["gait"][invalid - 1] != fault
    assert not np.any(zero.outputs["tau_l"][invalid:k1]) and not np.any(zero.outputs["tau_r"][invalid:k1])


def test_a_stuck_insole_is_left_within_stuck_ms_without_a_fault(
        default_spec: ir.Spec, fallback: tuple[list[demo.FallbackCase], str]) -> None:
    fr = _case(fallback, "stuck").runs
    auto = fr.runs["auto"]
    k0, k1 = _ticks(fr)
    assert not np.any(auto.states["gait"] == auto.state_names["gait"].index("fault"))
    switch = k0 + int(np.flatnonzero(auto.outputs["source_l"][k0:] == 1)[0])
    n_stuck = int(np.ceil(_param(default_spec, "stuck_ms") * default_spec.rate_hz / 1000.0))
    assert switch - k0 <= n_stuck + 1 and np.all(auto.outputs["source_l"][switch:k1] == 1)
    assert not np.any(auto.outputs["source_r"])


def test_the_rows_report_what_the_runs_show(default_spec: ir.Spec, fallback: tuple[list[demo.FallbackCase], str]) -> None:
    cases, printed = fallback
    tick = 1000.0 / default_spec.rate_hz
    drop, stuck = _case(fallback, "dropout"), _case(fallback, "stuck")
    left = next(leg for leg in drop.report.legs if leg.leg == "left")
    fresh = _fresh(default_spec, "fsr_l")
    assert left.switch_ms is not None and fresh <= left.switch_ms <= fresh + 2 * tick
    assert left.return_ms is not None and _param(default_spec, "return_ms") <= left.return_ms <= _param(default_spec, "return_ms") + tick
    assert left.accuracy["during"].f1 is not None and left.accuracy["during"].f1 >= 0.95
    for case in (drop, stuck):
        assert case.report.fault_state_ms == 0.0
        assert case.report.assist_kept is not None and 0.8 < case.report.assist_kept < 1.25
    # Today's rules: the dropout faults them to zero torque.
    assert drop.report.assist_fault_to_zero is not None and drop.report.assist_fault_to_zero < 0.05
    assert drop.report.fault_state_ms_fault_to_zero > 0
    for case in cases:
        assert demo.fallback_row(case) in printed
    assert "composite" in printed  # which walk it ran


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR"
    w, h = struct.unpack(">II", head[16:24])
    return int(w), int(h)


def test_the_figure_is_written_whole(fallback: tuple[list[demo.FallbackCase], str], tmp_path: Path) -> None:
    path = plot_fallback(tmp_path / "fallback.png", _case(fallback, "dropout").runs, demo.FALLBACK_WALK)
    assert _png_size(path) == (1430, 1210)
    assert [p.name for p in tmp_path.iterdir()] == ["fallback.png"]  # no temporary left behind


def test_the_readme_table_shows_these_runs(fallback: tuple[list[demo.FallbackCase], str]) -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("\n## Sensor fallback\n", 1)[1].split("\n## ", 1)[0]
    for case in fallback[0]:
        row = next(line for line in section.splitlines() if line.startswith(f"| {case.fault.kind} "))
        shown = [float(x) for x in re.findall(r"\| (-?[0-9.]+) (?:ms|%)", row)]
        r = case.report
        left = next(leg for leg in r.legs if leg.leg == "left")
        want = [left.switch_ms, left.return_ms, r.fault_state_ms, r.assist_kept, r.assist_fault_to_zero,
                left.accuracy["during"].f1]
        assert None not in want, (case.fault.kind, want)
        scale = (1, 1, 1, 100, 100, 100)
        assert shown == [round(float(w or 0.0) * k, 1) for w, k in zip(want, scale, strict=True)], (row, want)


def test_with_ramps_a_switch_steps_the_torque_no_more_than_walking_does() -> None:
    spec = load_spec(bundled("carry_assist.yaml"), {"ramp": "minjerk"})
    walk = demo.fallback_walk(spec)
    case = demo.run_fallback_case(spec, walk, demo.FALLBACK_FAULTS[0])
    step = case.report.max_step_nm
    assert step is not None and case.report.max_step_no_fault_nm is not None
    assert 0.0 < step == case.report.max_step_no_fault_nm <= case.no_fault_max_step_nm
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("\n## Sensor fallback\n", 1)[1].split("\n## ", 1)[0]
    shown = re.search(r"\(`--set ramp=minjerk`\)\s+([0-9.]+) Nm per tick", section)
    assert shown is not None and float(shown[1]) == round(step, 2)
    assert _param(spec, "ramp_on_ms") == 100.0


def test_the_readme_shows_the_instant_switch_step(fallback: tuple[list[demo.FallbackCase], str]) -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    shown = re.search(r"phase change's: ([0-9.]+) Nm in one tick\s+with the paper's instant switch", readme)
    step = _case(fallback, "dropout").report.max_step_nm
    assert shown is not None and step is not None and float(shown[1]) == round(step, 2)
    assert step == _case(fallback, "dropout").report.max_step_no_fault_nm  # the same steps without the fault
    assert STEP_TICKS == 5  # "within 5 ticks"
