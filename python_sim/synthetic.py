"""Synthetic gait: bilateral 8-sensor insole forces, hip angle and velocity, forearm EMG.

No public recording has plantar force, hip kinematics and EMG of one walk, so this generator
fills the gap, calibrated against the bundled real recordings (tests/test_synthetic.py checks
the calibration; docs/synthetic.md describes the model):

* each leg follows a gait phase (0 at heel strike, `stance_fraction` at toe-off, 1 at the next
  heel strike) whose rate is the stride frequency; stops hold each leg's phase in mid-stance;
* hip angle is a 6-harmonic template of the mean GaitPrint stride (heel strike at 0, toe-off
  at 0.603), warped to the requested stance fraction; velocity is its exact time derivative;
* each insole sensor follows a smooth trapezoid over normalised stance, fitted to the mean
  gaitpdb profiles (heel sensors load first, the toe sensors unload last), scaled by body
  weight and carried load; standing shares the weight between the feet;
* EMG rises with the carried load (forearm flexors holding it), lightly modulated by steps.

Scripted events (`Stop`, `SpeedChange`, `Turn`, `LoadChange`, `SensorFault`, `Enable`) make
the situations a controller must survive. All times are in seconds of trace time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, get_args

import numpy as np

from gaitspec import ir
from gaitspec.sim.traces.trace import NEVER_MS, Trace, empty_inputs

G = 9.81

# Hip angle template, normalised so that its first harmonic has unit amplitude: the mean of the
# four legs of the bundled GaitPrint excerpts (each mean stride waveform with its mean removed
# and scaled to a unit first harmonic), phase 0 at heel strike. Correlation of this template
# with each leg's mean waveform: 0.988-0.994.
_HIP_COS = (0.9335, -0.2090, 0.0309, -0.0109, 0.0055, 0.0009)
_HIP_SIN = (-0.3462, -0.0748, 0.0479, -0.0099, 0.0049, -0.0051)
_HIP_NORM = math.hypot(_HIP_COS[0], _HIP_SIN[0])
TEMPLATE_TOE_OFF = 0.603  # mean toe-off phase of the GaitPrint strides the template came from

# Insole sensors 1 (heel) .. 8 (toe): force = amplitude * body weight * smooth trapezoid over
# normalised stance u (0 at heel strike, 1 at toe-off as the 10 %-of-span reference sees them),
# rising from u0 to u1 and falling from u2 to u3. Least-squares fit to the mean profiles of the
# six feet of the bundled gaitpdb excerpts, each normalised by its subject's mean total force
# (R^2 0.97-0.997 per sensor).
_FSR_BUMPS = np.array([
    # amplitude, u0, u1, u2, u3
    [0.328, -0.033, 0.023, 0.084, 0.909],
    [0.216, -0.035, 0.140, 0.210, 0.909],
    [0.209, -0.043, 0.161, 0.163, 0.917],
    [0.190, -0.099, 0.753, 0.753, 0.940],
    [0.042, -0.034, 0.730, 0.730, 0.923],
    [0.258, -0.093, 0.863, 0.863, 0.995],
    [0.233, -0.013, 0.878, 0.878, 1.023],
    [0.114, 0.028, 0.946, 0.946, 1.032],
])

# Empirical speed scaling around the reference speed (cadence ~ v^0.4, step length ~ v^0.6).
_CADENCE_EXP = 0.4
_AMPLITUDE_EXP = 0.6
_STANCE_PER_MPS = -0.05  # stance fraction falls as walking gets faster
_INTERNAL_RATE = 200.0  # phases are integrated at this rate at least, then sampled


# ------------------------------------------------------------------ scripted events


@dataclass(frozen=True)
class Stop:
    """Stand still for `duration_s`: each leg stops in mid-stance, then walking resumes."""

    at_s: float
    duration_s: float


@dataclass(frozen=True)
class SpeedChange:
    """Change the walking speed to `speed_mps` over `over_s` (smoothstep)."""

    at_s: float
    speed_mps: float
    over_s: float = 1.0


@dataclass(frozen=True)
class Turn:
    """A turn: shorter, slower steps of the inner leg, weight shifted onto the inner foot."""

    at_s: float
    duration_s: float
    direction: Literal["left", "right"] = "left"


@dataclass(frozen=True)
class LoadChange:
    """Pick up or put down a load: the carried mass becomes `load_kg` over `over_s`."""

    at_s: float
    load_kg: float
    over_s: float = 0.5


FaultKind = Literal["dropout", "nan", "spike", "stuck", "zero"]
FAULT_KINDS: tuple[str, ...] = get_args(FaultKind)


@dataclass(frozen=True)
class SensorFault:
    """A fault of one input over [at_s, at_s + duration_s) (at least one tick).

    dropout: the last value is held and its age grows (the whole input goes stale);
    nan: the value reads NaN (one element of an array, or all of it);
    spike: the value jumps to `value` (default: twice the top of the declared range);
    stuck: a frozen sensor: the value (or the element) holds what it read at `at_s`, or
    `value` when given, and stays fresh;
    zero: a torn lead: the value (or the element) reads 0 and stays fresh.
    """

    at_s: float
    duration_s: float
    input: str
    kind: FaultKind
    element: int | None = None
    value: float | None = None


@dataclass(frozen=True)
class Enable:
    """The operator's enable switch from `at_s` on (it is on from the start otherwise).

    After a sensor fault the controller stays in its fault state until enable is released, so a
    recovery scenario releases and re-enables it.
    """

    at_s: float
    on: bool


Event = Stop | SpeedChange | Turn | LoadChange | SensorFault | Enable


@dataclass(frozen=True)
class GaitParams:
    """What the walk looks like. Defaults reproduce the bundled recordings (see the module doc)."""

    duration_s: float = 60.0
    speed_mps: float = 1.2  # reference speed; cadence, stance and amplitude below are at this speed
    cadence_spm: float = 109.0  # steps per minute (stride 1.10 s)
    stance_fraction: float = 0.61
    asymmetry: float = 0.0  # > 0: left leg shorter stance and smaller hip excursion by asymmetry/2
    noise: float = 1.0  # 1 = the sensor noise of the recordings (FSR 2 N, hip 2 deg/s, EMG 0.01)
    stride_cv: float = 0.015  # stride-to-stride variability of the stride time
    body_weight_n: float = 1050.0  # insole total force in quiet standing (gaitpdb subjects' mean)
    load_kg: float = 0.0  # carried load at the start
    hip_amplitude_deg: float = 21.8  # first-harmonic amplitude of the hip angle
    hip_offset_deg: float = 10.0  # mean hip angle (depends on how the sensor is zeroed)
    emg_rest: float = 0.05  # EMG envelope with empty hands (fraction of EMG_max)
    emg_per_kg: float = 0.03  # EMG rise per kg carried
    stand_s: float = 0.0  # standing still before the first step
    events: tuple[Event, ...] = field(default_factory=tuple)


@dataclass
class SyntheticGait:
    """Per-sample signals of a synthetic walk."""

    rate_hz: float
    time_s: np.ndarray
    fsr_l: np.ndarray  # (T, 8) N, sensor 1 heel .. 8 toe
    fsr_r: np.ndarray
    hip_angle_l: np.ndarray  # deg, flexion positive
    hip_angle_r: np.ndarray
    hip_vel_l: np.ndarray  # deg/s, flexion positive
    hip_vel_r: np.ndarray
    emg: np.ndarray  # 0..1 of EMG_max
    contact_l: np.ndarray  # 1 = foot loaded (reference)
    contact_r: np.ndarray
    faults: tuple[SensorFault, ...] = ()
    enable: np.ndarray | None = None  # 0/1 operator enable; None: on throughout


# ------------------------------------------------------------------ helpers


def _smoothstep(x: np.ndarray) -> np.ndarray:
    c = np.clip(x, 0.0, 1.0)
    out: np.ndarray = c * c * (3.0 - 2.0 * c)
    return out


def hip_template(psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalised hip angle and its derivative d/dpsi at template phase `psi`."""
    ang = np.zeros_like(psi)
    der = np.zeros_like(psi)
    for n, (a, b) in enumerate(zip(_HIP_COS, _HIP_SIN, strict=True), start=1):
        w = 2.0 * math.pi * n
        ang += a * np.cos(w * psi) + b * np.sin(w * psi)
        der += w * (b * np.cos(w * psi) - a * np.sin(w * psi))
    return ang / _HIP_NORM, der / _HIP_NORM


def _neutral_phase() -> float:
    """Template phase in stance where the hip passes its mean angle: where a stop holds a leg."""
    psi = np.linspace(0.0, TEMPLATE_TOE_OFF, 2001)
    ang, _ = hip_template(psi)
    k = int(np.flatnonzero((ang[:-1] > 0) & (ang[1:] <= 0))[0])
    return float(psi[k])


def _fsr_profile(u: np.ndarray) -> np.ndarray:
    """(..., 8) sensor forces in body weights at normalised stance `u` (zero outside the bumps)."""
    a, u0, u1, u2, u3 = (_FSR_BUMPS[:, i] for i in range(5))
    x = u[..., None]
    rise = _smoothstep((x - u0) / np.maximum(u1 - u0, 1e-3))
    fall = 1.0 - _smoothstep((x - u2) / np.maximum(u3 - u2, 1e-3))
    out: np.ndarray = a * rise * fall
    return out


def _hann_smooth(x: np.ndarray, width: int) -> np.ndarray:
    """Moving Hann-window average; the ends are extended linearly so trends are kept."""
    if width < 3:
        return x.copy()
    w = np.hanning(width + 2)[1:-1]
    w /= w.sum()
    pad = width // 2
    xp = np.pad(x, pad, mode="reflect", reflect_type="odd")
    out: np.ndarray = np.convolve(xp, w, mode="same")[pad:pad + len(x)]
    return out


def _window(t: np.ndarray, start: float, stop: float, edge: float) -> np.ndarray:
    """1 inside [start, stop], smoothstep edges of `edge` s inside the interval."""
    e = max(edge, 1e-6)
    return _smoothstep((t - start) / e) * (1.0 - _smoothstep((t - (stop - e)) / e))


# ------------------------------------------------------------------ the walk


def _phases(p: GaitParams, t: np.ndarray, freq: np.ndarray, phi_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-leg phase (2, T) and the mask of ticks where each leg is held still (2, T)."""
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    n = len(t)
    run = np.ones((2, n))
    if p.stand_s > 0:
        # Both legs start in mid-stance; the left sets off first, the right half a stride later.
        phi0 = np.array([phi_s, phi_s])
        k_go = round(p.stand_s / dt)
        run[0, :k_go] = 0.0
        k_r = min(n, k_go + round(0.5 / max(float(freq[min(k_go, n - 1)]), 1e-6) / dt))
        run[1, :k_r] = 0.0
    else:
        phi0 = np.array([0.25, 0.75])

    def integrate() -> np.ndarray:
        step = freq[None, :] * run * dt
        out: np.ndarray = phi0[:, None] + np.concatenate([np.zeros((2, 1)), np.cumsum(step[:, :-1], axis=1)], axis=1)
        return out

    phi = integrate()
    for ev in sorted((e for e in p.events if isinstance(e, Stop)), key=lambda e: e.at_s):
        a = min(n - 1, max(0, round(ev.at_s / dt)))
        # Each leg stops when it next passes mid-stance; the first to arrive also restarts first,
        # and both stand still equally long, so the half-stride offset survives the stop.
        target = phi_s + np.floor(phi[:, a] - phi_s) + 1.0
        arrive = np.array([int(np.searchsorted(phi[j], target[j])) for j in range(2)])
        first = int(np.argmin(arrive))
        k1, k2 = int(arrive[first]), int(arrive[1 - first])
        k_go = k2 + round(ev.duration_s / dt)
        run[first, k1:min(n, k_go)] = 0.0
        run[1 - first, k2:min(n, k_go + (k2 - k1))] = 0.0
        phi = integrate()
    # A short smoothing turns the stop and start into a deceleration rather than a jump.
    smooth = np.stack([_hann_smooth(phi[j], round(0.12 / dt)) for j in range(2)])
    return smooth, run == 0.0


def synthesize(params: GaitParams | None = None, rate_hz: float = 100.0, seed: int = 0) -> SyntheticGait:
    """Generate a walk at `rate_hz` (any rate; phases are integrated at 200 Hz or more)."""
    p = params or GaitParams()
    rng = np.random.default_rng(seed)
    over = max(1, math.ceil(_INTERNAL_RATE / rate_hz))
    fine_rate = rate_hz * over
    n_out = math.floor(p.duration_s * rate_hz + 1e-9) + 1
    n = (n_out - 1) * over + 1
    t = np.arange(n) / fine_rate

    # Speed schedule, each change blended in with a smoothstep.
    v = np.full(n, p.speed_mps)
    for sc in sorted((e for e in p.events if isinstance(e, SpeedChange)), key=lambda e: e.at_s):
        w = _smoothstep((t - sc.at_s) / max(sc.over_s, 1e-6))
        v = v * (1.0 - w) + sc.speed_mps * w
    rel = np.maximum(v, 0.05) / p.speed_mps

    # Turn intensity of the inner leg per side (0 left, 1 right).
    inner = np.zeros((2, n))
    for tu in (e for e in p.events if isinstance(e, Turn)):
        inner[0 if tu.direction == "left" else 1] += _window(t, tu.at_s, tu.at_s + tu.duration_s, 0.5)
    inner = np.clip(inner, 0.0, 1.0)
    turning = inner.max(axis=0)

    # Carried load schedule.
    load = np.full(n, p.load_kg)
    for lc in sorted((e for e in p.events if isinstance(e, LoadChange)), key=lambda e: e.at_s):
        w = _smoothstep((t - lc.at_s) / max(lc.over_s, 1e-6))
        load = load * (1.0 - w) + lc.load_kg * w

    # Stride frequency with slow stride-to-stride variability (one random value per stride).
    f0 = p.cadence_spm / 120.0
    knots = np.arange(0.0, t[-1] + 2.0 / f0, 1.0 / f0)
    jitter = np.interp(t, knots, rng.standard_normal(len(knots)))
    freq = f0 * rel**_CADENCE_EXP * (1.0 - 0.05 * turning) * (1.0 + p.stride_cv * jitter)

    side = np.array([-0.5, 0.5])[:, None]  # asymmetry: left leg minus, right leg plus
    sf = (p.stance_fraction + _STANCE_PER_MPS * (v - p.speed_mps) + 0.001 * load)[None, :]
    sf = sf * (1.0 + side * p.asymmetry) + 0.02 * inner
    sf = np.clip(sf, 0.45, 0.85)
    amp = p.hip_amplitude_deg * rel**_AMPLITUDE_EXP * (1.0 - 0.004 * load)
    amp = amp[None, :] * (1.0 + side * p.asymmetry) * (1.0 - 0.25 * inner + 0.05 * inner[::-1])

    phi_s = _neutral_phase() * p.stance_fraction / TEMPLATE_TOE_OFF
    phi, held = _phases(p, t, freq, phi_s)
    x = phi - np.floor(phi)
    contact = x < sf

    # Hip: template warped piecewise-linearly so its toe-off lands on this leg's stance fraction.
    in_st = x < sf
    psi = np.where(in_st, x * TEMPLATE_TOE_OFF / sf, TEMPLATE_TOE_OFF + (x - sf) * (1 - TEMPLATE_TOE_OFF) / (1 - sf))
    dpsi = np.where(in_st, TEMPLATE_TOE_OFF / sf, (1 - TEMPLATE_TOE_OFF) / (1 - sf))
    h, dh = hip_template(psi)
    dphi = np.gradient(phi, axis=1) * fine_rate
    damp = np.gradient(amp, axis=1) * fine_rate
    hip_angle = p.hip_offset_deg + amp * h
    hip_vel = amp * dh * dpsi * dphi + damp * h

    # Insoles: stance profile plus the force tails just before heel strike and after toe-off.
    forces = _fsr_profile(x / sf) + _fsr_profile((x - 1.0) / sf)  # (2, T, 8)
    weight = p.body_weight_n + load * G
    share = 1.0 + 0.1 * inner - 0.1 * inner[::-1]
    standing = _hann_smooth((held[0] & held[1]).astype(np.float64), round(0.3 * fine_rate))
    total = forces.sum(axis=2)
    # Walking: each foot carries its stance profile; standing: the weight splits between the feet.
    scale = (1.0 - standing) + standing / np.maximum(total.sum(axis=0), 0.1)
    forces = forces * (weight * scale)[None, :, None] * share[:, :, None]

    # EMG: forearm flexors hold the load; step impacts modulate the envelope a little.
    emg = (p.emg_rest + p.emg_per_kg * load) * (1.0 + 0.05 * np.sin(4.0 * math.pi * phi[0]))

    sel = slice(0, n, over)
    m = n_out
    noise = max(p.noise, 0.0)
    fsr = forces[:, sel] + rng.normal(0.0, 2.0 * noise, (2, m, 8))
    fsr = np.maximum(fsr, 0.0)  # force sensors do not read negative
    hv = hip_vel[:, sel] + rng.normal(0.0, 2.0 * noise, (2, m))
    ha = hip_angle[:, sel] + rng.normal(0.0, 0.05 * noise, (2, m))
    e = np.clip(emg[sel] + rng.normal(0.0, 0.01 * noise, m), 0.0, 1.0)
    faults = tuple(ev for ev in p.events if isinstance(ev, SensorFault))
    t_out = t[sel].copy()
    enable = np.ones(m)
    for en in sorted((ev for ev in p.events if isinstance(ev, Enable)), key=lambda ev: ev.at_s):
        enable[t_out >= en.at_s - 1e-9] = 1.0 if en.on else 0.0
    return SyntheticGait(
        rate_hz, t_out, fsr[0], fsr[1], ha[0], ha[1], hv[0], hv[1], e,
        contact[0, sel].astype(np.float64), contact[1, sel].astype(np.float64), faults, enable,
    )


# ------------------------------------------------------------------ traces


_SIGNALS = {"fsr_l": "fsr_l", "fsr_r": "fsr_r", "hip_vel_l": "hip_vel_l", "hip_vel_r": "hip_vel_r", "emg": "emg"}


def to_trace(spec: ir.Spec, gait: SyntheticGait) -> Trace:
    """The walk as a Trace for `spec`: inputs matched by name, `enable` as scripted, faults applied.

    Inputs the generator does not make stay absent (never fresh). Reference columns:
    contact_l, contact_r and the hip angles (hip_angle_l_deg, hip_angle_r_deg).
    """
    ticks = len(gait.time_s)
    values, ages = empty_inputs(spec, ticks)
    for inp in spec.inputs:
        attr = _SIGNALS.get(inp.name)
        if attr is not None:
            arr = np.asarray(getattr(gait, attr), dtype=np.float64)
            if arr.shape != values[inp.name].shape:
                continue  # same name, other shape: not ours to guess
            values[inp.name] = arr.copy()
            ages[inp.name] = np.zeros(ticks, dtype=np.uint32)
        elif inp.name == "enable" and inp.kind is ir.Ty.BOOL:
            values[inp.name] = np.ones(ticks) if gait.enable is None else gait.enable.copy()
            ages[inp.name] = np.zeros(ticks, dtype=np.uint32)
    by_name = {i.name: i for i in spec.inputs}
    for fault in gait.faults:
        if fault.input in by_name:
            apply_fault(fault, by_name[fault.input], gait.time_s, values, ages)
    reference = {
        "contact_l": gait.contact_l.copy(),
        "contact_r": gait.contact_r.copy(),
        "hip_angle_l_deg": gait.hip_angle_l.copy(),
        "hip_angle_r_deg": gait.hip_angle_r.copy(),
    }
    return Trace(gait.rate_hz, gait.time_s.copy(), values, ages, reference, "synthetic")


def apply_fault(f: SensorFault, inp: ir.Input, t: np.ndarray, values: dict[str, np.ndarray],
                ages: dict[str, np.ndarray]) -> None:
    """Apply one fault in place to an input's per-tick `values` and `ages` (tick times `t`)."""
    k0 = int(np.searchsorted(t, f.at_s - 1e-9))
    k1 = max(k0 + 1, int(np.searchsorted(t, f.at_s + f.duration_s - 1e-9)))
    if k0 >= len(t):
        return
    v, a = values[inp.name], ages[inp.name]
    rows: tuple[slice] | tuple[slice, int] = (slice(k0, k1),) if inp.size is None or f.element is None else (slice(k0, k1), f.element)
    if f.kind == "dropout":
        # The receiver keeps the last sample it had; its age is the time since that sample.
        if k0 == 0:
            v[:k1] = np.nan
            a[:k1] = NEVER_MS
            return
        v[k0:k1] = v[k0 - 1]
        a[k0:k1] = np.rint((t[k0:k1] - t[k0 - 1]) * 1000.0).astype(np.uint32) + a[k0 - 1]
    elif f.kind == "nan":
        v[rows] = np.nan
    elif f.kind == "stuck":
        # A frozen sensor still answers on time: the age is untouched.
        v[rows] = np.copy(v[(k0, *rows[1:])]) if f.value is None else f.value
    elif f.kind == "zero":
        v[rows] = 0.0
    else:
        hi = inp.hi if inp.hi is not None else 1e6
        value = f.value if f.value is not None else (2.0 * hi if hi > 0 else hi + 1000.0)
        v[rows] = value


def synthetic_trace(spec: ir.Spec, params: GaitParams | None = None, rate_hz: float | None = None,
                    seed: int = 0) -> Trace:
    """A synthetic walk as a Trace for `spec`, at the spec's rate unless `rate_hz` is given."""
    return to_trace(spec, synthesize(params, rate_hz or spec.rate_hz, seed))


def write_csv(spec: ir.Spec, trace: Trace, path: str | Path) -> None:
    """Write a trace in the native CSV schema (docs/traces.md), ages and reference included."""
    from gaitspec.sim.traces.tracefile import write_trace

    write_trace(spec, trace, path)
