"""The sensor-fallback figure: sources, phases, gait state and torque around an insole failure.

One PNG (matplotlib, Agg backend: no display needed), two columns: about +-4 s around the
failure and around the insole coming back. Rows: each leg's phase source (0 its insole, 1 the
hip encoders), each leg's detected phase against the reference contact, the gait state, and
tau_l and tau_r of the fallback run against the run that faults to zero and the run without
the fault. The fault window is shaded in every panel.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # the backend is chosen before pyplot loads
import numpy as np
from matplotlib.axes import Axes

from gaitspec.outfiles import replacing
from gaitspec.sim.traces.trace import RunResult, Trace

LEFT, RIGHT = "tab:blue", "tab:red"
# run key -> legend label, colour, line style, width
STYLES = {
    "auto": ("framework auto (fallback)", "tab:green", "-", 1.8),
    "fault_to_zero": ("foot sensors (fault to zero)", "tab:orange", "--", 1.4),
    "no_fault": ("no fault (auto)", "0.15", ":", 1.0),
}
DPI = 110


@dataclass(frozen=True)
class FallbackRuns:
    """One walk with an insole fault, run three ways (`STYLES` names the keys of `runs`)."""

    trace: Trace  # the walk with the fault (its reference contact is the ground truth)
    clean: Trace  # the same walk without it
    runs: Mapping[str, RunResult]  # "auto", "fault_to_zero", "no_fault"
    fault_s: tuple[float, float]  # the fault window [start, end) in trace time
    leg: str  # the failing insole's leg, "l" or "r"


def _window(t: np.ndarray, centre: float, half: float) -> slice:
    lo = int(np.searchsorted(t, centre - half))
    hi = int(np.searchsorted(t, centre + half))
    return slice(lo, max(hi, lo + 1))


def _state(result: RunResult, machine: str, name: str) -> np.ndarray:
    out: np.ndarray = result.states[machine] == result.state_names[machine].index(name)
    return out


def _shade(ax: Axes, fault_s: tuple[float, float], lo: float, hi: float) -> None:
    a, b = max(fault_s[0], lo), min(fault_s[1], hi)
    if a < b:
        ax.axvspan(a, b, color="0.85", zorder=0, lw=0)


def plot_fallback(path: Path, fr: FallbackRuns, walk: str = "", half_width_s: float = 4.0) -> Path:
    """Write the figure to `path` and return it; `walk` names the walk in the title (default: the trace's source)."""
    trace, auto = fr.trace, fr.runs["auto"]
    t = trace.time_s
    centres = (("failure", fr.fault_s[0]), ("insole's return", fr.fault_s[1]))
    gait_names = auto.state_names["gait"]
    fig, axes = plt.subplots(5, 2, figsize=(13, 11), sharex="col", sharey="row",
                             gridspec_kw={"height_ratios": [0.8, 1.0, 1.2, 1.6, 1.6]})
    for col, (what, centre) in enumerate(centres):
        w = _window(t, centre, half_width_s)
        tw = t[w]
        lo, hi = float(tw[0]), float(tw[-1])
        ax = axes[:, col]
        for a in ax:
            _shade(a, fr.fault_s, lo, hi)
            a.grid(True, color="0.92", lw=0.6)
        # Row 0: phase sources (right drawn slightly lower so that equal sources stay visible).
        ax[0].step(tw, auto.outputs["source_l"][w], where="post", color=LEFT, lw=1.8, label="source_l")
        ax[0].step(tw, auto.outputs["source_r"][w] * 0.94, where="post", color=RIGHT, lw=1.4, label="source_r")
        ax[0].set_yticks([0, 1], ["insole", "hips"])
        ax[0].set_ylim(-0.2, 1.25)
        ax[0].set_title(f"around the {what} (t = {centre:.2f} s)", fontsize=10)
        # Row 1: each leg's detected phase (filled: stance) and the reference contact (line).
        for base, side, colour in ((1.2, "l", LEFT), (0.0, "r", RIGHT)):
            stance = _state(auto, f"leg_{side}", "stance")[w].astype(np.float64)
            ax[1].fill_between(tw, base, base + 0.8 * stance, step="post", color=colour, alpha=0.45, lw=0)
            ref = trace.reference.get(f"contact_{side}")
            if ref is not None:
                contact = (np.nan_to_num(ref[w]) > 0.5).astype(np.float64)
                ax[1].step(tw, base + 0.8 * contact, where="post", color="k", lw=0.8)
        ax[1].set_yticks([0.4, 1.6], ["right", "left"])
        ax[1].set_ylim(-0.15, 2.15)
        # Row 2: gait state, the fallback run and the fault-to-zero run.
        for key in ("auto", "fault_to_zero"):
            label, colour, style, lw = STYLES[key]
            ax[2].step(tw, fr.runs[key].states["gait"][w], where="post", color=colour, ls=style, lw=lw, label=label)
        ax[2].set_yticks(range(len(gait_names)), [n.replace("_", " ") for n in gait_names], fontsize=8)
        ax[2].set_ylim(-0.5, len(gait_names) - 0.5)
        # Rows 3, 4: torque of each leg, the three runs.
        for row, out in ((3, "tau_l"), (4, "tau_r")):
            for key in ("fault_to_zero", "auto", "no_fault"):
                label, colour, style, lw = STYLES[key]
                ax[row].plot(tw, fr.runs[key].outputs[out][w], color=colour, ls=style, lw=lw, label=label,
                             drawstyle="steps-post")
            if not col:
                ax[row].set_ylabel(f"{out} (Nm)")
        ax[4].set_xlabel("time (s)")
        ax[4].set_xlim(lo, hi)
        if col:  # each row shares the left column's scale
            for a in ax:
                a.tick_params(labelleft=False)
    axes[0, 0].set_ylabel("phase source")
    axes[1, 0].set_ylabel("phase\n(filled: stance,\nline: reference)", fontsize=9)
    axes[2, 0].set_ylabel("gait state")
    # One legend for the figure, below the panels: the torque runs, then the sources.
    handles, labels = axes[3, 0].get_legend_handles_labels()
    h0, l0 = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles + h0, labels + l0, loc="lower center", ncol=5, fontsize=9, frameon=False)
    side = "left" if fr.leg == "l" else "right"
    fig.suptitle(f"Sensor fallback: the {side} insole fails from {fr.fault_s[0]:.2f} s to {fr.fault_s[1]:.2f} s "
                 f"(shaded), {walk or trace.source or 'a walk'}", fontsize=11)
    # Fixed margins: tight_layout measures every tick label of the 10 panels (seconds here).
    fig.subplots_adjust(left=0.09, right=0.985, top=0.93, bottom=0.08, hspace=0.12, wspace=0.06)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with replacing(path) as tmp:  # written whole: no half figure after a failure
            fig.savefig(tmp, dpi=DPI, format="png")
    finally:
        plt.close(fig)
    return path
