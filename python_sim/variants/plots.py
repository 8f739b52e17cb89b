"""PNG figures of the variant study (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # the backend is chosen before pyplot loads
import numpy as np

from gaitspec.sim.evaluation.gaitstats import contact_mask, edges
from gaitspec.sim.traces.trace import RunResult, Trace
from gaitspec.sim.variants.study import VariantRow

LEFT, RIGHT = "tab:blue", "tab:red"
DPI = 110


def two_strides(trace: Trace, result: RunResult, start_s: float = 2.0) -> slice:
    """Ticks of two left strides (heel strike to the second next), after `start_s` if possible."""
    if "contact_l" in trace.reference:
        contact = contact_mask(trace.reference["contact_l"])
    else:
        contact = result.states["leg_l"] == result.state_names["leg_l"].index("stance")
    hs, _ = edges(contact)
    first = int(start_s * trace.rate_hz)
    later = hs[hs >= first]
    cand = later if len(later) >= 3 else hs
    if len(cand) >= 3:
        pad = int(0.1 * (cand[2] - cand[0]))
        return slice(max(int(cand[0]) - pad, 0), min(int(cand[2]) + pad, trace.ticks))
    return slice(0, min(trace.ticks, int(4.5 * trace.rate_hz)))  # the paper's 4.5 s window


def _stance(result: RunResult, machine: str) -> np.ndarray:
    out: np.ndarray = result.states[machine] == result.state_names[machine].index("stance")
    return out


def _has(trace: Trace, name: str) -> bool:
    return name in trace.values and bool(np.any(np.isfinite(trace.values[name])))


def plot_fig1(path: Path, trace: Trace, paper: RunResult, ramped: RunResult | None, ramp_name: str,
              framework: str | None, window: slice) -> Path:
    """Sensor signals, detected phases and torque per leg over two strides, as the paper's Fig. 1."""
    t = trace.time_s[window]
    use_hips = (framework == "actuators_velocity" or not _has(trace, "fsr_l")) and _has(trace, "hip_vel_l")
    fig, ax = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True, gridspec_kw={"height_ratios": [2.2, 1, 2]})
    if use_hips:
        hv = {s: trace.values[f"hip_vel_{s}"][window] for s in "lr"}
        ax[0].plot(t, hv["l"], color=LEFT, label="left hip")
        ax[0].plot(t, hv["r"], color=RIGHT, label="right hip")
        ax[0].axhline(0.0, color="0.6", lw=0.8)
        for side, other, col in (("l", "r", LEFT), ("r", "l", RIGHT)):
            on, off = edges(_stance(paper, f"leg_{side}")[window])
            # Stance starts at the contralateral zero crossing, swing at the ipsilateral peak.
            ax[0].plot(t[on], hv[other][on], "o", mfc="none", color=col, ms=7)
            ax[0].plot(t[off], hv[side][off], "^", color=col, ms=7)
        ax[0].set_ylabel("hip velocity (deg/s)")
        ax[0].set_title("(a) actuators velocity: o stance start (contralateral zero crossing), ^ swing start (peak)",
                        fontsize=9)
    elif _has(trace, "fsr_l"):
        two = framework == "foot_sensors_2"
        for side, col in (("l", LEFT), ("r", RIGHT)):
            f = trace.values[f"fsr_{side}"][window]
            back, front = (f[:, 0], f[:, 6]) if two else (f[:, :4].sum(axis=1), f[:, 4:].sum(axis=1))
            name = "left" if side == "l" else "right"
            ax[0].plot(t, back, color=col, label=f"{name} back")
            ax[0].plot(t, front, color=col, ls="--", label=f"{name} front")
        ax[0].set_ylabel("force (N)")
        ax[0].set_title("(a) foot sensors: " + ("sensor 1 (back) and 7 (front)" if two else
                                                "back = sensors 1-4, front = sensors 5-8"), fontsize=9)
    ax[0].legend(loc="upper right", fontsize=8, ncol=2)
    for y, side, col in ((1.0, "l", LEFT), (0.0, "r", RIGHT)):
        st = _stance(paper, f"leg_{side}")[window]
        ax[1].fill_between(t, y - 0.35, y + 0.35, where=st, color=col, alpha=0.45, step="post", lw=0)
        ref = trace.reference.get(f"contact_{side}")
        if ref is not None:
            ax[1].step(t, y + 0.4 * contact_mask(ref[window]) - 0.2, where="post", color="k", lw=0.8)
    ax[1].set_yticks([0.0, 1.0], ["right", "left"])
    ax[1].set_ylim(-0.6, 1.6)
    ax[1].set_title("(b) detected stance (shaded) and reference contact (line)", fontsize=9)
    for side, col in (("l", LEFT), ("r", RIGHT)):
        ax[2].step(t, paper.outputs[f"tau_{side}"][window], where="post", color=col, alpha=0.5,
                   label=f"tau_{side} instant (paper)")
        if ramped is not None:
            ax[2].plot(t, ramped.outputs[f"tau_{side}"][window], color=col, label=f"tau_{side} {ramp_name}")
    ax[2].set_ylabel("torque (Nm)")
    ax[2].set_xlabel("time (s)")
    ax[2].set_title("(c) torque per leg", fontsize=9)
    ax[2].legend(loc="upper right", fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def plot_overlay(path: Path, trace: Trace, curves: Sequence[tuple[str, np.ndarray]], window: slice, title: str,
                 stance: np.ndarray | None = None) -> Path:
    """Left-leg torque of several variants over the same two strides."""
    t = trace.time_s[window]
    fig, ax = plt.subplots(figsize=(9, 3.8))
    if stance is not None:
        lo = min(float(np.min(c[window])) for _, c in curves)
        hi = max(float(np.max(c[window])) for _, c in curves)
        ax.fill_between(t, lo, hi + 0.05 * (hi - lo + 1e-9), where=stance[window], color="0.9", step="post",
                        lw=0, label="left stance (reference)")
    for i, (label, tau) in enumerate(curves):
        ax.plot(t, tau[window], lw=1.6 if i else 1.2, ls="-" if i else "--", color=None if i else "k", label=label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("tau_l (Nm)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def plot_tradeoff(path: Path, rows: Sequence[VariantRow]) -> Path:
    """Peak torque rate against stance assistance lost and against interference."""
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    colours = {"none": "k", "linear": "tab:blue", "smoothstep": "tab:orange", "minjerk": "tab:green",
               "cosine": "tab:purple"}
    for r in rows:
        c = colours.get(r.shape, "tab:gray")
        marker = "s" if r.k_single != rows[0].k_single else ("D" if r.on_ms != r.off_ms else "o")
        ax[0].scatter(r.stance_loss, r.peak_rate, color=c, marker=marker)
        ax[1].scatter(r.interference, r.peak_rate, color=c, marker=marker)
        for a, x in ((ax[0], r.stance_loss), (ax[1], r.interference)):
            a.annotate(r.name, (x, r.peak_rate), fontsize=6, xytext=(3, 2), textcoords="offset points")
    ax[0].set_xlabel("stance assistance lost vs instant (Nm*s per stride)")
    ax[1].set_xlabel("torque on the swing leg (Nm*s per stride)")
    for a in ax:
        a.set_yscale("log")
        a.set_ylabel("peak torque rate (Nm/s)")
        a.grid(alpha=0.3)
    fig.suptitle("smoothness bought against assistance lost (o symmetric, D asymmetric, s other k_single)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path
