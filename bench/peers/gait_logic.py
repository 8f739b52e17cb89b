"""What every port shares: the default spec's foot-sensors framework outside the machines.

The ports (plain Python, `transitions`, `python-statemachine`, `sismic`) differ only in how the
three machines (leg_l, leg_r, gait) are written; the per-tick signals before them (input
validity, cluster sums, Schmitt-trigger thresholds, tau_exo) and the torque allocation after
them are this module's plain Python, in double precision, as the spec defines them
(spec/carry_assist.yaml, framework foot_sensors, no ramps). Constants come from the spec's
declared ranges and defaults, so a changed default changes every port.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from gaitspec import ir
from gaitspec.semantics import ms_to_ticks

U32_MAX = 4294967295
GAIT_STATES = ("disabled", "double_stance", "single_stance_l", "single_stance_r", "fault")
LEG_STATES = ("stance", "swing")

Row = Mapping[str, Any]  # one tick's inputs: name -> value (a tuple for an insole), name_age_ms -> int


@dataclass(frozen=True)
class Consts:
    fsr_hi: float
    fsr_fresh: float
    emg_hi: float
    emg_fresh: float
    enable_fresh: float
    fsr_on: float
    fsr_off: float
    k_myo: float
    emg_max: float
    k_double: float
    k_single: float
    k_swing: float
    tau_hi: float
    debounce_ticks: int

    @classmethod
    def of(cls, spec: ir.Spec) -> Consts:
        inp = {i.name: i for i in spec.inputs}
        par = {p.name: p.default for p in spec.params}
        out = {o.name: o for o in spec.outputs}
        hi = out["tau_l"].hi
        assert inp["fsr_l"].hi is not None and inp["emg"].hi is not None and hi is not None
        return cls(inp["fsr_l"].hi, inp["fsr_l"].fresh_ms, inp["emg"].hi, inp["emg"].fresh_ms, inp["enable"].fresh_ms,
                   par["fsr_on"], par["fsr_off"], par["k_myo"], par["emg_max"], par["k_double"], par["k_single"],
                   par["k_swing"], hi, ms_to_ticks(par["debounce_ms"], spec.rate_hz))


@dataclass
class Signals:
    load_l: bool
    unload_l: bool
    load_r: bool
    unload_r: bool
    sensors_ok: bool
    enable: bool
    tau_exo: float


def _insole_ok(values: Sequence[float], age: int, c: Consts) -> bool:
    return age <= c.fsr_fresh and all(0.0 <= v <= c.fsr_hi for v in values)  # NaN fails both


def signals(row: Row, c: Consts) -> Signals:
    fl, fr, emg = row["fsr_l"], row["fsr_r"], row["emg"]
    back_l, front_l = fl[0] + fl[1] + fl[2] + fl[3], fl[4] + fl[5] + fl[6] + fl[7]
    back_r, front_r = fr[0] + fr[1] + fr[2] + fr[3], fr[4] + fr[5] + fr[6] + fr[7]
    ok = (row["emg_age_ms"] <= c.emg_fresh and 0.0 <= emg <= c.emg_hi and row["enable_age_ms"] <= c.enable_fresh
          and _insole_ok(fl, row["fsr_l_age_ms"], c) and _insole_ok(fr, row["fsr_r_age_ms"], c))
    x = emg / c.emg_max
    x = 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)  # NaN passes through, as clamp() does
    return Signals(back_l > c.fsr_on or front_l > c.fsr_on, back_l + front_l < c.fsr_off,
                   back_r > c.fsr_on or front_r > c.fsr_on, back_r + front_r < c.fsr_off,
                   ok, bool(row["enable"]), c.k_myo * x)


def _saturate(v: float, hi: float) -> float:
    return 0.0 if v != v else (0.0 if v < 0.0 else (hi if v > hi else v))


def allocation(gait: str, tau_exo: float, c: Consts) -> tuple[float, float]:
    """(tau_l, tau_r) after the gait machine's transition: the state's factors times tau_exo,
    zero in fault, saturated to the declared output range (NaN: 0)."""
    if gait == "fault":
        return 0.0, 0.0
    k_l, k_r = {"disabled": (0.0, 0.0), "double_stance": (c.k_double, c.k_double),
                "single_stance_l": (c.k_single, c.k_swing), "single_stance_r": (c.k_swing, c.k_single)}[gait]
    return _saturate(k_l * tau_exo, c.tau_hi), _saturate(k_r * tau_exo, c.tau_hi)


def next_ticks(t: int) -> int:
    """A leg's ticks in its state, counted before its guards are read (saturating)."""
    return t + 1 if t < U32_MAX else t


class GaitPort:
    """One port: `step(row) -> (leg_l, leg_r, gait, tau_l, tau_r)` after the tick, states by name."""

    name = ""

    def step(self, row: Row) -> tuple[str, str, str, float, float]:
        raise NotImplementedError
