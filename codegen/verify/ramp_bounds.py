"""Peak rate and peak second derivative of a ramped torque step, from CasADi exact derivatives.

A ramp moves an output by dT over T seconds along a shape s -> sh(s) on [0, 1], so
d tau/dt = dT/T * sh'(s) and d2 tau/dt2 = dT/T^2 * sh''(s). The shapes are the polynomials the
generated code evaluates (the raised cosine as its sine polynomial, gaitspec.semantics).
CasADi differentiates them symbolically; the peak of |sh'| (and |sh''|) on [0, 1] is located on
a grid and polished by Newton steps on the next derivative. A shape whose slope is not zero at
an end (linear) has a kink there: its second derivative is an impulse, reported as infinite.

Known peak rates, which `known_peak_factors` checks CasADi reproduces: linear dT/T, raised
cosine pi/2 dT/T, smoothstep 3/2 dT/T, minimum-jerk quintic 15/8 dT/T.
"""

from __future__ import annotations

import math
from functools import cache
from typing import Any

import casadi as ca

from ..semantics import PI, SIN_COEFFS

KNOWN_RATE = {"linear": 1.0, "smoothstep": 1.5, "minjerk": 15.0 / 8.0, "cosine": math.pi / 2}
KNOWN_SECOND = {"linear": math.inf, "smoothstep": 6.0, "minjerk": 10.0 / math.sqrt(3.0), "cosine": math.pi ** 2 / 2}
SHAPES = ("linear", "smoothstep", "minjerk", "cosine")


def shape_expr(shape: str, s: Any) -> Any:
    """sh(s) as a CasADi expression, the same polynomial as the generated code."""
    if shape == "linear":
        return s
    if shape == "smoothstep":
        return s * s * (3 - 2 * s)
    if shape == "minjerk":
        return s * s * s * (10 + s * (6 * s - 15))
    if shape == "cosine":
        u = PI * (s - 0.5)
        u2 = u * u
        poly = SIN_COEFFS[5]
        for c in reversed(SIN_COEFFS[:5]):
            poly = c + u2 * poly
        return 0.5 + 0.5 * (u * poly)
    raise ValueError(f"no ramp shape {shape!r} (have {', '.join(SHAPES)}, none)")


@cache
def _derivs(shape: str) -> Any:
    s = ca.SX.sym("s")
    f = shape_expr(shape, s)
    d1 = ca.jacobian(f, s)
    d2 = ca.jacobian(d1, s)
    d3 = ca.jacobian(d2, s)
    d4 = ca.jacobian(d3, s)
    return ca.Function(f"ramp_{shape}", [s], [f, d1, d2, d3, d4])


def _peak_abs(fn: Any, k: int) -> float:
    """max over s in [0, 1] of |k-th derivative|, k in (1, 2); Newton on the (k+1)-th."""
    n = 2001
    vals = [float(fn(i / (n - 1))[k]) for i in range(n)]
    best = max(range(n), key=lambda i: abs(vals[i]))
    s = best / (n - 1)
    for _ in range(30):
        out = fn(s)
        g = float(out[k + 1])  # derivative of the k-th derivative: zero at an interior peak
        h = float(out[k + 2])
        if h == 0.0 or not 0.0 < s < 1.0:
            break
        step = g / h
        s_new = min(max(s - step, 0.0), 1.0)
        if abs(s_new - s) < 1e-15:
            break
        s = s_new
    cands = [abs(float(fn(x)[k])) for x in (s, best / (n - 1), 0.0, 1.0)]
    return max(cands)


@cache
def shape_factors(shape: str) -> tuple[float, float]:
    """(max |sh'|, max |sh''|) on [0, 1]; the second is inf when sh' is not 0 at both ends."""
    fn = _derivs(shape)
    rate = _peak_abs(fn, 1)
    # The cosine's sine polynomial leaves a slope of about 1e-7 at the ends; only a real kink
    # (linear: slope 1) counts as an impulse.
    ends = max(abs(float(fn(0.0)[1])), abs(float(fn(1.0)[1])))
    second = math.inf if ends > 1e-6 * rate else _peak_abs(fn, 2)
    return rate, second


def peak_rates(shape: str, dT: float, T_s: float) -> tuple[float, float]:
    """Peak |d tau/dt| and peak |d2 tau/dt2| of a step of dT ramped over T_s seconds.

    `none` (an instant switch) or T_s <= 0 gives infinities for any dT != 0."""
    if dT == 0.0:
        return 0.0, 0.0
    if shape == "none" or T_s <= 0.0:
        return math.inf, math.inf
    rate, second = shape_factors(shape)
    return rate * abs(dT) / T_s, second * abs(dT) / (T_s * T_s)


def peak_rate_factors() -> dict[str, tuple[float, float]]:
    """(max |sh'|, max |sh''|) of every ramp shape: the table the variant study is given."""
    return {sh: shape_factors(sh) for sh in SHAPES}


def known_peak_factors() -> dict[str, tuple[float, float]]:
    """CasADi's peak-rate factor next to the known closed form, per shape."""
    return {sh: (shape_factors(sh)[0], KNOWN_RATE[sh]) for sh in SHAPES}


def min_duration_s(shape: str, dT: float, max_rate: float) -> float:
    """The shortest ramp time whose peak rate stays within `max_rate` (inf for `none`)."""
    if dT == 0.0:
        return 0.0
    if shape == "none" or max_rate <= 0.0:
        return math.inf
    return shape_factors(shape)[0] * abs(dT) / max_rate
