"""Composite recordings: real insoles and real hip velocities on the same strides.

No bundled recording has both: the gaitpdb walks have 8 force sensors per foot and no hip
kinematics, the GaitPrint walks have hip velocity and no force. A composite takes a gaitpdb
walk whole (its insoles, its clock, its reference contact) and gives it hip velocities made
from a GaitPrint walk, stride by stride and leg by leg, so that the insole contacts and the hip
events belong to the same strides:

* a stride of a leg runs from one heel contact (a rising edge of `contact_l` / `contact_r`) to
  the next, in each recording's own reference contact;
* the k-th stride of the gaitpdb leg gets the GaitPrint stride k of the same leg (cyclically:
  the GaitPrint walk is shorter, so its strides are used again in order), time-warped linearly
  onto the gaitpdb stride: gaitpdb time a + u * D (u in [0, 1), D its duration) takes the
  GaitPrint hip velocity at c + u * E (E the GaitPrint stride's duration), linearly interpolated
  between its 200 Hz samples, and multiplied by E / D, since a velocity is a derivative (the hip
  angle's excursion is kept, its rate follows the new stride time);
* the part before the first gaitpdb heel contact counts as a stride as long as the first one
  (and takes the tail of the last GaitPrint stride); the part after the last, as long as the
  last one (and takes the head of the next GaitPrint stride);
* the GaitPrint contact warped the same way is kept as the reference column `hips_contact_l` /
  `hips_contact_r` (1 = loaded): its heel contacts fall on the gaitpdb ones by construction,
  its toe-offs where the GaitPrint subject's stance fraction puts them.

What a composite is not: one person's walk. Within a stride, the hip waveform is the GaitPrint
subject's (its stance fraction, its velocity profile), on the gaitpdb subject's stride times;
across the legs, the phase between the left and the right comes from the gaitpdb heel contacts.
Turns and irregular strides of the gaitpdb walk stretch or compress a GaitPrint stride that was
walked straight. The EMG and enable inputs are those of the gaitpdb binding (constants).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaitspec import ir
from gaitspec.errors import UsageError
from gaitspec.sim.traces.trace import Trace
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace

# The bundled pairs, both GaitPrint walks used: GaCo02, whose strides are the shortest (1.10 s
# median), with the middle-aged walk (0.89 s), GaCo01 and GaCo03 (1.23 s) with the young (1.13 s).
PAIRS = (
    ("gaitpdb_GaCo01_01.csv", "gaitprint_healthy_young.csv"),
    ("gaitpdb_GaCo02_01.csv", "gaitprint_healthy_middle.csv"),
    ("gaitpdb_GaCo03_01.csv", "gaitprint_healthy_young.csv"),
)
_LEGS = (("l", "contact_l", "hip_vel_l"), ("r", "contact_r", "hip_vel_r"))


@dataclass(frozen=True)
class Provenance:
    """What a composite is made of, per leg: the two recordings and the strides mapped."""

    insoles: str  # the gaitpdb file: insoles, clock, reference contact
    hips: str  # the GaitPrint file: hip velocity
    strides: dict[str, int]  # leg -> gaitpdb strides given a GaitPrint stride (partial ones included)
    hip_strides: dict[str, int]  # leg -> GaitPrint strides available (used cyclically)
    ratio: dict[str, tuple[float, float]]  # leg -> (min, max) of E / D, the velocity scale

    def text(self) -> str:
        legs = "; ".join(f"{s}: {self.strides[s]} strides from {self.hip_strides[s]} hip strides, "
                         f"velocity scale {self.ratio[s][0]:.2f}-{self.ratio[s][1]:.2f}" for s in ("l", "r"))
        return (f"composite: insoles of {self.insoles}, hip velocity of {self.hips} time-warped "
                f"stride by stride onto its heel contacts ({legs})")


def _heel_contacts(contact: np.ndarray) -> np.ndarray:
    """Ticks where a 0/1 contact column rises (NaN reads as unloaded), the first tick loaded.

    The same edges as gaitspec.sim.evaluation.gaitstats.edges, which this layer may not import."""
    c = np.nan_to_num(np.asarray(contact, dtype=np.float64), nan=0.0) > 0.5
    out: np.ndarray = np.flatnonzero(~c[:-1] & c[1:]) + 1
    return out


def _read_hips(path: Path) -> dict[str, np.ndarray]:
    want = ("time_s", "hip_vel_l_dps", "hip_vel_r_dps", "contact_l", "contact_r")
    with path.open(newline="", encoding="utf-8") as fh:
        rows = csv.reader(fh)
        header = next(rows)
        missing = [w for w in want if w not in header]
        if missing:
            raise UsageError(f"{path}: not a GaitPrint recording: no column {', '.join(missing)}")
        idx = [header.index(w) for w in want]
        data = np.array([[float(r[i]) for i in idx] for r in rows], dtype=np.float64)
    return dict(zip(want, data.T, strict=True))


def _warp(t: np.ndarray, bounds: np.ndarray, hip_t: np.ndarray, hip_bounds: np.ndarray,
          hip_values: tuple[np.ndarray, ...]) -> tuple[list[np.ndarray], np.ndarray]:
    """Each tick time in `t` mapped into the GaitPrint stride of its gaitpdb stride.

    `bounds`: gaitpdb heel-contact times (at least 2); `hip_bounds`: GaitPrint's. Returns the
    GaitPrint columns interpolated at the warped times and the duration ratio E / D per tick.
    """
    d_first, d_last = bounds[1] - bounds[0], bounds[-1] - bounds[-2]
    ext = np.concatenate([[bounds[0] - d_first], bounds, [bounds[-1] + d_last]])
    k = np.clip(np.searchsorted(ext, t, side="right") - 1, 0, len(ext) - 2)  # extended stride per tick
    j = (k - 1) % (len(hip_bounds) - 1)  # extended stride 0 is the one before the first heel contact
    a, dur = ext[k], ext[k + 1] - ext[k]
    c, e = hip_bounds[j], hip_bounds[j + 1] - hip_bounds[j]
    s = c + (t - a) / dur * e
    return [np.interp(s, hip_t, v) for v in hip_values], e / dur


def composite_trace(spec: ir.Spec, insoles: str | Path = PAIRS[0][0], hips: str | Path = PAIRS[0][1]) -> Trace:
    """The gaitpdb walk `insoles` with the GaitPrint walk `hips`'s hip velocity, at the spec's rate.

    Bundled file names (python_sim/data) or paths. The spec needs `hip_vel_l` and `hip_vel_r`
    inputs; the trace's `source` says what it is made of (Provenance.text).
    """
    ins_path = Path(insoles) if Path(insoles).exists() else bundled_recording(str(insoles))
    hip_path = Path(hips) if Path(hips).exists() else bundled_recording(str(hips))
    names = {i.name for i in spec.inputs}
    if not {"hip_vel_l", "hip_vel_r"} <= names:
        raise UsageError(f"{spec.name} has no inputs hip_vel_l and hip_vel_r for a composite's hip velocity")
    trace = load_trace(spec, ins_path, warn=lambda _m: None)
    raw = _read_hips(hip_path)
    strides: dict[str, int] = {}
    hip_strides: dict[str, int] = {}
    ratio: dict[str, tuple[float, float]] = {}
    for leg, contact, hip in _LEGS:
        if contact not in trace.reference:
            raise UsageError(f"{ins_path}: no reference column '{contact}' to find its strides")
        on = _heel_contacts(trace.reference[contact])
        hip_on = _heel_contacts(raw[contact])
        if len(on) < 2 or len(hip_on) < 2:
            raise UsageError(f"{ins_path if len(on) < 2 else hip_path}: fewer than two heel contacts of leg {leg}")
        cols, scale = _warp(trace.time_s, trace.time_s[on], raw["time_s"], raw["time_s"][hip_on],
                            (raw[f"hip_vel_{leg}_dps"], raw[contact]))
        vel, hip_contact = cols
        trace.values[hip] = vel * scale
        trace.ages_ms[hip] = np.zeros(trace.ticks, dtype=np.uint32)
        trace.reference[f"hips_contact_{leg}"] = (hip_contact > 0.5).astype(np.float64)
        strides[leg] = len(on) + 1
        hip_strides[leg] = len(hip_on) - 1
        ratio[leg] = (float(scale.min()), float(scale.max()))
    prov = Provenance(ins_path.name, hip_path.name, strides, hip_strides, ratio)
    trace.source = prov.text()
    return trace


def composite_traces(spec: ir.Spec) -> list[Trace]:
    """The bundled pairs (PAIRS), one composite each: every gaitpdb walk with GaitPrint hips."""
    return [composite_trace(spec, a, b) for a, b in PAIRS]
