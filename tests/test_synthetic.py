"""The synthetic gait generator: calibration against the bundled recordings, events, faults."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitspec import ir
from gaitspec.sim.evaluation import gaitstats as gs
from gaitspec.sim.synthetic import (
    Enable,
    GaitParams,
    LoadChange,
    SensorFault,
    SpeedChange,
    Stop,
    Turn,
    synthesize,
    synthetic_trace,
    write_csv,
)
from gaitspec.sim.traces.runner import run_python
from gaitspec.sim.traces.trace import NEVER_MS
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace

GAITPDB = ("gaitpdb_GaCo01_01.csv", "gaitpdb_GaCo02_01.csv", "gaitpdb_GaCo03_01.csv")
GAITPRINT = ("gaitprint_healthy_young.csv", "gaitprint_healthy_middle.csv")

# Stated calibration tolerances: synthetic walk with default parameters against the bundled
# recordings (gaitpdb: 3 subjects at 100 Hz; GaitPrint: 2 subjects at 200 Hz).
STRIDE_REL = 0.12  # stride time within 12 % of the pooled median of the five recordings
STANCE_ABS = 0.02  # stance fraction within 0.02 of the pooled median
DOUBLE_ABS = 0.03  # double-support fraction within 0.03 of the pooled median
PEAK_REL = 0.15  # peak hip flexion velocity within 15 % of the GaitPrint mean
PEAK_MATCHED_REL = 0.10  # ... within 10 % when stride time and hip amplitude match the subject
WAVE_CORR = 0.95  # mean hip-velocity stride waveform correlates >= 0.95 with each real leg


def _csv(name: str) -> np.ndarray:
    return np.genfromtxt(bundled_recording(name), delimiter=",", names=True)


@pytest.fixture(scope="module")
def real() -> dict[str, np.ndarray]:
    return {n: _csv(n) for n in (*GAITPDB, *GAITPRINT)}


@pytest.fixture(scope="module")
def default_walk() -> gs.GaitStats:
    g = synthesize(GaitParams(), 100.0, seed=0)
    return gs.gait_stats(g.contact_l, g.contact_r, 100.0)


def _rate(name: str) -> float:
    return 200.0 if name.startswith("gaitprint") else 100.0


def test_timing_matches_the_recordings(real: dict[str, np.ndarray], default_walk: gs.GaitStats) -> None:
    stats = [gs.gait_stats(d["contact_l"], d["contact_r"], _rate(n)) for n, d in real.items()]
    stride = float(np.median([s.stride_s for s in stats]))
    stance = float(np.median([s.stance_fraction for s in stats]))
    double = float(np.median([s.double_support for s in stats]))
    assert abs(default_walk.stride_s - stride) <= STRIDE_REL * stride
    assert min(s.stride_s for s in stats) <= default_walk.stride_s <= max(s.stride_s for s in stats)
    assert abs(default_walk.stance_fraction - stance) <= STANCE_ABS
    assert abs(default_walk.double_support - double) <= DOUBLE_ABS
    assert default_walk.strides > 90


def test_hip_velocity_matches_gaitprint(real: dict[str, np.ndarray]) -> None:
    g = synthesize(GaitParams(), 200.0, seed=0)
    syn = {s: gs.hip_features(getattr(g, f"hip_vel_{s}"), getattr(g, f"contact_{s}"), 200.0) for s in "lr"}
    peaks = []
    for name in GAITPRINT:
        d = real[name]
        for s in "lr":
            f = gs.hip_features(d[f"hip_vel_{s}_dps"], d[f"contact_{s}"], 200.0)
            peaks.append(f.peak_flexion_dps)
            assert gs.waveform_correlation(f.waveform, syn[s].waveform) >= WAVE_CORR
    mean_peak = float(np.mean(peaks))
    for s in "lr":
        assert abs(syn[s].peak_flexion_dps - mean_peak) <= PEAK_REL * mean_peak
        assert syn[s].peak_extension_dps < -60.0  # extension in stance, flexion in swing


@pytest.mark.parametrize("name", GAITPRINT)
def test_hip_peak_matches_each_subject_when_matched(real: dict[str, np.ndarray], name: str) -> None:
    d = real[name]
    st = gs.gait_stats(d["contact_l"], d["contact_r"], 200.0)
    # The subject's own hip excursion: first harmonic of the mean stride waveform of the angle.
    amps = []
    for s in "lr":
        w = gs.stride_waveform(d[f"hip_angle_{s}_deg"], gs.strides(gs.contact_mask(d[f"contact_{s}"]), 200.0)).mean(axis=0)
        amps.append(2.0 * abs(np.fft.rfft(w - w.mean())[1]) / len(w))
    g = synthesize(GaitParams(cadence_spm=120.0 / st.stride_s, hip_amplitude_deg=float(np.mean(amps)),
                              stance_fraction=st.stance_fraction), 200.0, seed=1)
    for s in "lr":
        real_peak = gs.hip_features(d[f"hip_vel_{s}_dps"], d[f"contact_{s}"], 200.0).peak_flexion_dps
        syn_peak = gs.hip_features(getattr(g, f"hip_vel_{s}"), getattr(g, f"contact_{s}"), 200.0).peak_flexion_dps
        assert abs(syn_peak - real_peak) <= PEAK_MATCHED_REL * real_peak


def _stance_peaks(fsr: np.ndarray, contact: np.ndarray, rate: float) -> tuple[np.ndarray, float]:
    """Mean time of each sensor's peak as a fraction of stance, and the median peak total force."""
    hs, to = gs.edges(gs.contact_mask(contact))
    at, tot = [], []
    for h in hs:
        later = to[to > h]
        if len(later) == 0 or not 0.4 * rate <= later[0] - h <= 1.0 * rate:
            continue
        seg = fsr[h:later[0]]
        at.append(seg.argmax(axis=0) / len(seg))
        tot.append(seg.sum(axis=1).max())
    return np.mean(at, axis=0), float(np.median(tot))


def test_insole_loads_heel_to_toe_at_body_weight(real: dict[str, np.ndarray]) -> None:
    g = synthesize(GaitParams(), 100.0, seed=0)
    syn_at, syn_peak = _stance_peaks(g.fsr_l, g.contact_l, 100.0)
    peaks = []
    for name in GAITPDB:
        d = real[name]
        f = np.stack([d[f"fsr_l{i}_N"] for i in range(1, 9)], axis=1)
        at, peak = _stance_peaks(f, d["contact_l"], 100.0)
        peaks.append(peak)
        for a in (at, syn_at):  # heel strike loads 1-3, roll-over, toe-off from 6-8
            assert a[0] < a[1:3].min() + 0.05
            assert a[1:3].max() < a[5:8].min()
    assert 0.9 * min(peaks) <= syn_peak <= 1.1 * max(peaks)


def test_any_rate() -> None:
    for rate in (50.0, 500.0):
        g = synthesize(GaitParams(duration_s=20.0), rate, seed=0)
        st = gs.gait_stats(g.contact_l, g.contact_r, rate)
        assert len(g.time_s) == int(20.0 * rate) + 1
        assert abs(st.stride_s - 1.1) < 0.05
        assert abs(st.stance_fraction - 0.61) < 0.02


def test_stop_and_start() -> None:
    g = synthesize(GaitParams(duration_s=20.0, events=(Stop(5.0, 3.0),)), 100.0, seed=0)
    both = np.concatenate([[0], ((g.contact_l > 0.5) & (g.contact_r > 0.5)).astype(int), [0]])
    starts, stops = np.flatnonzero(np.diff(both) == 1), np.flatnonzero(np.diff(both) == -1)
    longest = int(np.argmax(stops - starts))
    assert 5.0 <= starts[longest] / 100.0 <= 6.5  # both feet down within a stride of the request
    assert (stops[longest] - starts[longest]) / 100.0 >= 3.0
    mid = slice(starts[longest] + 50, stops[longest] - 50)
    assert np.abs(g.hip_vel_l[mid]).max() < 15.0  # standing still: noise only
    left, right = g.fsr_l[mid].sum(axis=1), g.fsr_r[mid].sum(axis=1)
    assert abs(float(np.mean(left / (left + right))) - 0.5) < 0.05  # the weight splits between the feet
    assert gs.gait_stats(g.contact_l[1000:], g.contact_r[1000:], 100.0).strides > 10  # walking resumes
    # Standing at the start: both feet down, then the left leg leaves first.
    g = synthesize(GaitParams(duration_s=6.0, stand_s=2.0), 100.0, seed=0)
    assert (g.contact_l[:200] > 0.5).all() and (g.contact_r[:200] > 0.5).all()
    first_off = [int(np.argmax(c < 0.5)) for c in (g.contact_l, g.contact_r)]
    assert 200 < first_off[0] < first_off[1]


def test_speed_turn_asymmetry_and_load() -> None:
    fast = synthesize(GaitParams(duration_s=40.0, events=(SpeedChange(20.0, 1.8, 1.0),)), 100.0, seed=0)
    before = gs.gait_stats(fast.contact_l[:1900], fast.contact_r[:1900], 100.0)
    after = gs.gait_stats(fast.contact_l[2200:], fast.contact_r[2200:], 100.0)
    assert after.stride_s < 0.9 * before.stride_s
    assert after.stance_fraction < before.stance_fraction

    turn = synthesize(GaitParams(duration_s=20.0, events=(Turn(5.0, 10.0, "left"),)), 100.0, seed=0)
    inside = slice(700, 1300)
    assert np.ptp(turn.hip_angle_l[inside]) < 0.85 * np.ptp(turn.hip_angle_r[inside])

    g = synthesize(GaitParams(asymmetry=0.1), 100.0)
    stance = []
    for c in (g.contact_l, g.contact_r):
        st = gs.strides(gs.contact_mask(c), 100.0)
        stance.append(float(np.median((st.toe_off - st.start) / (st.stop - st.start))))
    assert stance[0] < stance[1] - 0.03

    carry = synthesize(GaitParams(duration_s=20.0, events=(LoadChange(10.0, 15.0),)), 100.0, seed=0)
    assert carry.emg[1200:].mean() > 0.4 > 0.1 > carry.emg[:900].mean()
    weight = carry.fsr_l.sum(axis=1) + carry.fsr_r.sum(axis=1)
    assert weight[1200:].mean() > weight[:900].mean() + 100.0  # 15 kg more on the insoles


def test_faults_reach_the_trace_and_the_controller(default_spec: ir.Spec) -> None:
    events = (
        SensorFault(3.0, 0.2, "fsr_l", "dropout"),
        SensorFault(5.0, 0.05, "hip_vel_r", "nan"),
        SensorFault(7.0, 0.0, "fsr_r", "spike", element=3),
        Enable(3.5, False),
        Enable(3.7, True),
    )
    tr = synthetic_trace(default_spec, GaitParams(duration_s=9.0, events=events), seed=0)
    k3 = 300
    # From 3.0 s no new sample: the tick at 3.0 s holds the one from 2.99 s.
    assert list(tr.ages_ms["fsr_l"][k3 - 1:k3 + 2]) == [0, 10, 20] and tr.ages_ms["fsr_l"][k3 + 5] == 60
    assert np.array_equal(tr.values["fsr_l"][k3 + 5], tr.values["fsr_l"][k3 - 1])  # the value is held
    assert np.isnan(tr.values["hip_vel_r"][500:505]).all() and not np.isnan(tr.values["hip_vel_r"][505])
    assert tr.values["fsr_r"][700, 3] == 6000.0 and tr.values["fsr_r"][701, 3] < 3000.0
    assert tr.values["enable"][360] == 0.0 and tr.values["enable"][380] == 1.0
    res = run_python(default_spec, tr, {"framework": "foot_sensors"})
    names = res.state_names["gait"]
    gait = np.array([names[i] for i in res.states["gait"]])
    assert gait[310] == "fault"  # stale insole (30 ms deadline)
    assert gait[395] != "fault"  # released and re-enabled after the inputs were good again
    assert gait[700] == "fault"  # out-of-range spike
    assert gait[200] in ("double_stance", "single_stance_l", "single_stance_r")


def test_csv_round_trip(default_spec: ir.Spec, tmp_path: Path) -> None:
    tr = synthetic_trace(default_spec, GaitParams(duration_s=3.0, events=(SensorFault(1.0, 0.1, "emg", "dropout"),)))
    path = tmp_path / "walk.csv"
    write_csv(default_spec, tr, path)
    back = load_trace(default_spec, path)
    assert back.ticks == tr.ticks
    for name, v in tr.values.items():
        # read back in the spec's real type, which is what the model sees
        np.testing.assert_allclose(back.values[name], v.astype(back.values[name].dtype), rtol=0, atol=0, equal_nan=True)
        np.testing.assert_array_equal(back.ages_ms[name], tr.ages_ms[name])
    for c in ("contact_l", "contact_r"):
        np.testing.assert_array_equal(back.reference[c], tr.reference[c])
    assert tr.ages_ms["hip_vel_l"].max() == 0 and NEVER_MS not in tr.ages_ms["emg"]
