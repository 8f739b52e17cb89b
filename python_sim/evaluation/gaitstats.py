"""Gait-cycle statistics from contact sequences and hip signals.

Shared by the evaluation (event extraction), the synthetic generator's calibration test and
the bench scripts, so that real and synthetic data are measured by one definition.

A stride is the interval between two consecutive heel strikes (contact 0 -> 1) of one leg.
Strides longer than `max_stride_s` (stops, standing, turns on the spot) are left out of the
statistics: they describe pauses, not the walking cycle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def edges(phase: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ticks where a boolean sequence turns on (0 -> 1) and off (1 -> 0).

    The tick returned is the first tick of the new value, as a detector reports it.
    """
    b = np.asarray(phase, dtype=bool).astype(np.int8)
    d = np.diff(b)
    return np.flatnonzero(d == 1) + 1, np.flatnonzero(d == -1) + 1


def contact_mask(reference: np.ndarray) -> np.ndarray:
    """A reference contact column as booleans; NaN (unknown) reads as no contact."""
    return np.nan_to_num(np.asarray(reference, dtype=np.float64), nan=0.0) > 0.5


@dataclass(frozen=True)
class Strides:
    """Complete strides of one leg: heel-strike ticks and the toe-off inside each stride."""

    start: np.ndarray  # (n,) heel strike tick of each stride
    stop: np.ndarray  # (n,) next heel strike tick
    toe_off: np.ndarray  # (n,) the first toe-off tick inside the stride


def strides(contact: np.ndarray, rate_hz: float, max_stride_s: float = 2.0) -> Strides:
    """Strides with exactly the walking pattern: one toe-off between two heel strikes."""
    hs, to = edges(contact)
    if len(hs) < 2:
        empty = np.zeros(0, dtype=np.int64)
        return Strides(empty, empty, empty)
    start, stop = hs[:-1], hs[1:]
    # First toe-off after each heel strike; a stride is kept if it falls before the next one.
    k = np.searchsorted(to, start, side="right")
    has = k < len(to)
    tof = np.where(has, to[np.minimum(k, len(to) - 1)] if len(to) else 0, -1)
    ok = has & (tof < stop) & ((stop - start) <= max_stride_s * rate_hz)
    return Strides(start[ok], stop[ok], tof[ok])


@dataclass(frozen=True)
class GaitStats:
    stride_s: float  # median stride time, both legs pooled
    stride_cv: float  # coefficient of variation of the stride time
    stance_fraction: float  # median stance time / stride time, both legs pooled
    double_support: float  # median fraction of a (left) stride with both feet loaded
    strides: int  # strides measured, both legs


def gait_stats(contact_l: np.ndarray, contact_r: np.ndarray, rate_hz: float, max_stride_s: float = 2.0) -> GaitStats:
    """Stride time, stance and double-support fractions from the two contact sequences."""
    cl, cr = contact_mask(contact_l), contact_mask(contact_r)
    sl, sr = strides(cl, rate_hz, max_stride_s), strides(cr, rate_hz, max_stride_s)
    dur = np.concatenate([sl.stop - sl.start, sr.stop - sr.start]).astype(np.float64)
    if len(dur) == 0:
        nan = float("nan")
        return GaitStats(nan, nan, nan, nan, 0)
    stance = np.concatenate([sl.toe_off - sl.start, sr.toe_off - sr.start]) / dur
    both = np.cumsum(np.concatenate([[0], (cl & cr).astype(np.int64)]))
    ds = (both[sl.stop] - both[sl.start]) / np.maximum(sl.stop - sl.start, 1) if len(sl.start) else np.array([np.nan])
    return GaitStats(
        stride_s=float(np.median(dur) / rate_hz),
        stride_cv=float(np.std(dur) / np.mean(dur)),
        stance_fraction=float(np.median(stance)),
        double_support=float(np.median(ds)),
        strides=len(dur),
    )


def stride_waveform(signal: np.ndarray, st: Strides, points: int = 100) -> np.ndarray:
    """Each stride of `signal` resampled to `points` samples from heel strike to heel strike.

    Returns (strides, points); linear interpolation between ticks.
    """
    if len(st.start) == 0:
        return np.zeros((0, points))
    x = np.arange(points) / points
    pos = st.start[:, None] + x[None, :] * (st.stop - st.start)[:, None]
    out: np.ndarray = np.interp(pos, np.arange(len(signal)), np.asarray(signal, dtype=np.float64))
    return out


@dataclass(frozen=True)
class HipFeatures:
    peak_flexion_dps: float  # median over strides of the largest (flexion) velocity
    peak_extension_dps: float  # median over strides of the most negative velocity
    waveform: np.ndarray  # (100,) mean velocity over the normalised stride, heel strike at 0


def hip_features(hip_vel: np.ndarray, contact: np.ndarray, rate_hz: float, max_stride_s: float = 2.0) -> HipFeatures:
    """Velocity features of one hip over the strides of the same leg."""
    st = strides(contact_mask(contact), rate_hz, max_stride_s)
    w = stride_waveform(hip_vel, st)
    if len(w) == 0:
        return HipFeatures(float("nan"), float("nan"), np.full(100, np.nan))
    return HipFeatures(float(np.median(w.max(axis=1))), float(np.median(w.min(axis=1))), w.mean(axis=0))


def waveform_correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation of two stride waveforms (shape, not scale or offset)."""
    return float(np.corrcoef(a, b)[0, 1])
