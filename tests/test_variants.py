"""The transition-smoothing variant study: metric definitions by hand, sanity on real data, report."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from gaitspec import ir
from gaitspec.sim.progress import Progress
from gaitspec.sim.traces.trace import Trace
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace
from gaitspec.sim.variants import report as R
from gaitspec.sim.variants import study as V
from gaitspec.verify import ramp_bounds

# Peak slope and peak second derivative of each ramp shape on [0, 1] (s', s'' maxima), the
# analytic values the CasADi bound must reproduce.
SHAPE_PEAKS = {
    "linear": (1.0, math.inf),
    "smoothstep": (1.5, 6.0),
    "minjerk": (15.0 / 8.0, 10.0 / math.sqrt(3.0)),
    "cosine": (math.pi / 2.0, math.pi**2 / 2.0),
}
TOL = 1e-3  # relative slack for float32 rounding of the ramped factor
# Detection thresholds fixed here so the sanity checks do not move with the spec's defaults.
FS = {"framework": "foot_sensors", "fsr_on": 60.0, "fsr_off": 30.0, "debounce_ms": 80.0}


@pytest.fixture(scope="module")
def table() -> V.PeakRateTable:
    return R.verifier_peak_rates()


@pytest.fixture(scope="module")
def walk(default_spec: ir.Spec) -> Trace:
    return load_trace(default_spec, bundled_recording("gaitpdb_GaCo01_01.csv")).slice(0, 2000)


@pytest.fixture(scope="module")
def rows(default_spec: ir.Spec, walk: Trace, table: V.PeakRateTable) -> dict[str, V.VariantRow]:
    vs = V.default_variants()
    runs = V.run_variants(default_spec, walk, vs, FS, progress=False)
    return {r.name: r for r in V.variant_rows(default_spec, walk, runs, vs, FS, peak_rates=table)}


def test_metrics_by_hand() -> None:
    step = np.array([[0.0, 0.0, 1.0, 1.0]])
    assert V.peak_rate(step, 100.0) == 100.0
    assert V.peak_accel(step, 100.0) == 1e4
    target = np.array([[0.0] * 5 + [1.0] * 20])
    ramp = np.array([[0.0] * 5 + [0.1 * i for i in range(1, 11)] + [1.0] * 10])  # 10-tick linear ramp
    on, off = V.delay_to_90(ramp, target, 100.0)
    assert on == pytest.approx(80.0) and off is None  # 0.9 at the 9th tick of the ramp
    assert V.delay_to_90(target, target, 100.0) == (0.0, None)  # the instant switch
    assert V.target_steps(ramp, target) == (1.0, 0.0)
    # A target replaced before 90 % is censored; the new (falling) one is measured.
    target2 = target.copy()
    target2[0, 8:] = 0.0
    ramp2 = ramp.copy()
    ramp2[0, 8:] = [0.3 * (1 - 0.5 * i) if i < 2 else 0.0 for i in range(17)]
    on, off = V.delay_to_90(ramp2, target2, 100.0)
    assert on is None and off == pytest.approx(20.0)
    mask = np.array([[True, False, True, True]])
    assert V.per_stride(np.ones((1, 4)), mask, 100.0, 3) == pytest.approx(0.01)


def test_instant_switch_has_the_largest_rate(rows: dict[str, V.VariantRow]) -> None:
    instant = rows["instant"].peak_rate
    assert instant == pytest.approx(0.5 * 6.0 * 100.0, rel=TOL)  # half of tau_exo = 6 Nm in one tick
    for name, r in rows.items():
        assert r.peak_rate <= instant * (1 + TOL)
        if r.shape != "none":
            assert r.peak_rate < 0.5 * instant, name


def test_measured_rates_within_the_analytic_bound(rows: dict[str, V.VariantRow]) -> None:
    for name, r in rows.items():
        if r.shape == "none":
            assert r.rate_bound is None
            continue
        assert r.rate_bound is not None, name
        assert r.peak_rate <= r.rate_bound * (1 + TOL), name
        # The discrete ramp meets its bound closely: within one tick's worth of the ramp.
        assert r.peak_rate >= r.rate_bound * (1 - 0.12), name
        # Ramps that always settle before the next target stay within the shape's
        # second-derivative bound as well (an interrupted ramp turns around in a kink).
        if r.accel_bound is not None and r.interrupted == 0:
            assert r.peak_accel <= r.accel_bound * (1 + TOL), name
    assert rows["linear 100 ms"].accel_bound is None  # a linear ramp has corners
    assert rows["minjerk 50 ms"].interrupted == 0 and rows["minjerk 50 ms"].accel_bound is not None


def test_longer_ramps_cost_more(rows: dict[str, V.VariantRow]) -> None:
    for shape in V.RAMP_SHAPES:
        r = [rows[f"{shape} {d:g} ms"] for d in V.DURATIONS_MS]
        assert 0.0 < r[0].stance_loss < r[1].stance_loss < r[2].stance_loss, shape
        assert rows["instant"].interference < r[0].interference < r[1].interference < r[2].interference
        assert r[0].delay_on_ms is not None and r[1].delay_on_ms is not None and r[2].delay_on_ms is not None
        assert r[0].delay_on_ms < r[1].delay_on_ms < r[2].delay_on_ms
        assert r[0].peak_rate > r[1].peak_rate > r[2].peak_rate
    # Symmetric shapes (s(x) + s(1 - x) = 1) lose the same area at one duration: shape buys
    # smoothness, duration decides the loss.
    losses = [rows[f"{s} 100 ms"].stance_loss for s in V.RAMP_SHAPES]
    assert max(losses) - min(losses) <= 0.05 * max(losses)
    assert rows["instant"].delay_on_ms == 0.0 and rows["instant"].stance_loss == 0.0


def test_asymmetric_and_single_stance_factor(rows: dict[str, V.VariantRow]) -> None:
    asym, sym = rows["minjerk on 150 / off 50 ms"], rows["minjerk 100 ms"]
    assert asym.delay_on_ms is not None and asym.delay_off_ms is not None
    assert asym.delay_on_ms > asym.delay_off_ms
    assert asym.interference < sym.interference  # assistance leaves the swinging leg faster
    assert asym.stance_loss > sym.stance_loss  # and arrives later in stance
    assert rows["instant, k_single 1.0"].stance_loss < 0.0  # more assistance than the paper's 0.5
    assert rows["instant, k_single 1.0"].k_single == 1.0 and rows["instant"].k_single == 0.5


def test_report(default_spec: ir.Spec, walk: Trace, tmp_path: Path, table: V.PeakRateTable) -> None:
    vs = (V.Variant("instant"), V.Variant("minjerk 100 ms", "minjerk", 100.0, 100.0),
          V.Variant("smoothstep 50 ms", "smoothstep", 50.0, 50.0),
          V.Variant("minjerk on 150 / off 50 ms", "minjerk", 150.0, 50.0),
          V.Variant("instant, k_single 1.0", k_single=1.0))
    report = R.compare_variants(default_spec, walk.slice(0, 1000), tmp_path / "fs", FS, peak_rates=table,
                                overrides={"k_myo": "12"}, variants=vs, progress=False)
    text = report.read_text(encoding="utf-8")
    assert "| minjerk 100 ms |" in text and "Analytic bounds: from gaitspec.verify.ramp_bounds (CasADi)" in text
    assert "parameter overrides: --set k_myo=12, framework=foot_sensors" in text
    for png in ("fig1.png", "overlay_shapes.png", "overlay_durations.png", "overlay_k_single.png", "tradeoff.png"):
        assert (tmp_path / "fs" / png).stat().st_size > 5000
        assert f"]({png})" in text
    data = json.loads((tmp_path / "fs" / "variants.json").read_text(encoding="utf-8"))
    assert [r["name"] for r in data["rows"]] == [v.name for v in vs]
    hips = load_trace(default_spec, bundled_recording("gaitprint_healthy_middle.csv")).slice(0, 800)
    report = R.compare_variants(default_spec, hips, tmp_path / "av", {"framework": "actuators_velocity"},
                                peak_rates=None, variants=vs[:2], progress=False)
    text = report.read_text(encoding="utf-8")
    assert (tmp_path / "av" / "fig1.png").exists() and "actuators_velocity" in text
    assert "Analytic bounds: none given" in text and "| minjerk 100 ms | " in text
    assert json.loads((tmp_path / "av" / "variants.json").read_text())["rows"][1]["rate_bound"] is None


def test_progress_bar() -> None:
    out = io.StringIO()
    bar = Progress(3, "variants", enabled=True, stream=out)
    for name in ("a", "b", "c"):
        bar.step(name)
    bar.close()
    assert "3/3" in out.getvalue() and out.getvalue().endswith("\n")
    quiet = io.StringIO()
    Progress(3, "variants", enabled=False, stream=quiet).step("a")
    assert quiet.getvalue() == ""


def test_casadi_bounds_match_the_analytic_peaks(table: V.PeakRateTable) -> None:
    for shape, (c1, c2) in SHAPE_PEAKS.items():
        f1, f2 = table.factors[shape]
        assert f1 == pytest.approx(c1, rel=1e-6), shape
        # the raised cosine is the generated code's sine polynomial: its curvature is close, not exact
        assert f2 == pytest.approx(c2, rel=1e-3) if math.isfinite(c2) else math.isinf(f2), shape
        rate, acc = ramp_bounds.peak_rates(shape, 3.0, 0.1)
        assert rate == pytest.approx(c1 * 3.0 / 0.1, rel=1e-3)
        assert acc == pytest.approx(c2 * 3.0 / 0.01, rel=1e-3) if math.isfinite(c2) else math.isinf(acc)


def test_interrupted_ramps_counted() -> None:
    target = np.array([[0.0] * 3 + [1.0] * 3 + [0.0] * 10])
    ramp = np.array([[0.0] * 3 + [0.25, 0.5, 0.75] + [0.5, 0.25, 0.0] + [0.0] * 7])
    assert V.interrupted_ramps(ramp, target) == 1  # the fall began before the rise had settled
    assert V.interrupted_ramps(target, target) == 0
