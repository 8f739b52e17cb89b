"""The single-precision parameter setter `<name>_set_param_f(p, id, float value)`.

A firmware receives parameter values as IEEE float32 (the DBC's ParamSet value) and runs on an
FPU without double precision, where the double setter pulls libgcc's soft-double helpers into
the image. This setter gives, for every float `v`, the same result code and the same bytes in
`p` as `<name>_set_param(p, id, (double)v)`:

- range bounds are rounded inward to float (the smallest float >= lo, the largest <= hi), so a
  float passes the float compare exactly when it passes the double one; enums by index, bools as
  value != 0, as the double setter;
- derived tick counts and low-pass coefficients are computed in integer arithmetic that gives
  exactly what the double formulas give (see the helpers' comments for why each is exact), when
  the spec's rate allows it: an integer rate for tick counts, a 1000 / rate that is a short
  binary fraction (100 Hz: 10, 400 Hz: 2.5) for coefficients, and a time-constant range within
  2^(50 - its binary places). Otherwise, and for a float64 spec, the setter derives in double
  as the double setter does (same result, no saving in size).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from fractions import Fraction

import numpy as np

from ... import ir
from ...ir import Ty
from ...semantics import real_repr
from .layout import Out
from .names import Names

_F32_MAX = float(np.finfo(np.float32).max)

# The double setter's derivation of a parameter's tick counts and coefficients (out, p, ticks, alphas).
Derive = Callable[[Out, ir.Param, set[str], set[str]], None]


def f32_lit(v: float) -> str:
    """A C float literal of a float32 value (finite)."""
    return real_repr(v, "float32") + "f"


def bound_up(lo: float) -> float:
    """The smallest float32 >= lo (inf when lo is above the largest float)."""
    if lo > _F32_MAX:
        return math.inf
    f = np.float32(lo)
    if float(f) < lo:
        f = np.nextafter(f, np.float32(np.inf))
    return float(f)


def bound_down(hi: float) -> float:
    """The largest float32 <= hi (-inf when hi is below the lowest float)."""
    return -bound_up(-hi)


def range_test(lo: float, hi: float) -> str:
    """A C condition on the float `value` that holds exactly for the floats v with lo <= v <= hi
    (as doubles), NaN never."""
    terms: list[str] = []
    flo, fhi = bound_up(lo), bound_down(hi)
    if flo == math.inf:
        terms.append(f"value > {f32_lit(_F32_MAX)}")  # only +inf is >= lo
    elif flo != -math.inf:
        terms.append(f"value >= {f32_lit(flo)}")
    if fhi == -math.inf:
        terms.append(f"value < {f32_lit(-_F32_MAX)}")
    elif fhi != math.inf:
        terms.append(f"value <= {f32_lit(fhi)}")
    return " && ".join(terms) if terms else "value == value"


def _dyadic(x: float, max_bits: int, max_places: int) -> tuple[int, int] | None:
    """(D, C) with x == D * 2^-C, D < 2^max_bits, 0 <= C <= max_places; None if there is none."""
    fr = Fraction(x)
    den = fr.denominator
    if den & (den - 1) or fr.numerator <= 0:
        return None
    c = den.bit_length() - 1
    if fr.numerator >= 1 << max_bits or c > max_places:
        return None
    return fr.numerator, c


class SetterF32:
    def __init__(self, spec: ir.Spec, names: Names, cite: Callable[[object], str]) -> None:
        self.spec = spec
        self.names = names
        self.cite = cite
        self.f32 = spec.real == "float32"
        rate = float(spec.rate_hz)
        self.rate_int = int(rate) if rate == int(rate) and rate < 2**20 else None
        self.dt = _dyadic(1000.0 / rate, 16, 30)  # dt as the double gs_alpha computes it
        self.uses_bits = False
        self.exact_ticks = False
        self.exact_alpha = False

    def alpha_exact_for(self, p: ir.Param) -> bool:
        if not self.f32 or self.dt is None or p.lo is None or p.hi is None:
            return False
        return p.lo >= 0.0 and bound_down(p.hi) <= 2.0 ** (50 - self.dt[1])

    def ticks_exact(self) -> bool:
        return self.f32 and self.rate_int is not None

    # ------------------------------------------------------------- helpers

    def helper_lines(self) -> list[str]:
        lines: list[str] = []
        if self.uses_bits:
            lines += [
                "/* The bits of a float (reading another union member than the one written is defined in C99). */",
                "typedef union {",
                "    float f;",
                "    uint32_t u;",
                "} gs_f32_bits;",
                "",
            ]
        if self.exact_ticks:
            lines += self._ticks_lines()
        if self.exact_alpha:
            lines += self._alpha_lines()
        return lines

    def _ticks_lines(self) -> list[str]:
        r = self.rate_int
        return [
            f"/* gs_ms_to_ticks((double)ms) without double arithmetic: ceil(ms * {r} / 1000) saturated to uint32.",
            f" * With an integer rate below 2^20, ms * {r} is exact in double, and rounding the quotient by 1000",
            " * to double never reaches or crosses an integer (its distance to one is at least 2^-53 of it), so",
            " * the double formula gives the exact ceiling, which this computes with integers. */",
            "static uint32_t gs_ms_to_ticks_f(float ms)",
            "{",
            "    gs_f32_bits b;",
            "    uint64_t k;",
            "    uint32_t e, hi, lo, q, r;",
            "    int ex;",
            "    if (!(ms > 0.0f)) {",
            "        return 0u; /* also NaN, as the double formula's !(t > 0.0) */",
            "    }",
            "    b.f = ms;",
            "    e = (b.u >> 23) & 0xFFu;",
            "    if (e == 0xFFu) {",
            "        return UINT32_MAX; /* +inf */",
            "    }",
            "    /* ms = m * 2^ex, m below 2^24 */",
            f"    k = (uint64_t)((b.u & 0x7FFFFFu) | (e != 0u ? 0x800000u : 0u)) * {r}u;",
            "    ex = (e != 0u ? (int)e : 1) - 150;",
            "    if (ex > 20) {",
            "        return UINT32_MAX; /* ms * rate >= 2^43 > 1000 * UINT32_MAX */",
            "    }",
            "    if (ex >= 0) {",
            "        k <<= ex;",
            "    } else if (ex > -64) {",
            "        /* ceil(k / (2^-ex * 1000)) == ceil(ceil(k / 2^-ex) / 1000) */",
            "        k = (k >> -ex) + ((k & ((UINT64_C(1) << -ex) - 1u)) != 0u ? 1u : 0u);",
            "    } else {",
            "        k = 1u; /* 0 < k < 2^-ex */",
            "    }",
            "    if (k > UINT64_C(1000) * 4294967294u) {",
            "        return UINT32_MAX;",
            "    }",
            "    /* ceil(k / 1000) in two 32-bit divisions (k < 2^42; no 64-bit division helper) */",
            "    hi = (uint32_t)(k >> 21);",
            "    lo = (uint32_t)k & 0x1FFFFFu;",
            "    q = hi / 1000u;",
            "    r = ((hi % 1000u) << 21) | lo;",
            "    return (q << 21) + r / 1000u + (r % 1000u != 0u ? 1u : 0u);",
            "}",
            "",
        ]

    def _alpha_lines(self) -> list[str]:
        assert self.dt is not None
        d, c = self.dt
        dt = d * 2.0**-c
        tiny = dt * 2.0**-26
        return [
            f"/* (float)gs_alpha((double)tau) without double arithmetic: dt / (tau + dt) with dt = {dt!r} ms, rounded",
            " * to double and then to float, as the double formula does. For tau below dt * 2^-26 that is 1.0f.",
            " * Above, tau + dt is exact in double (tau's last bit is above the sum's last double bit, and the",
            " * range check keeps tau within 2^(50 - the binary places of dt)), so both are integers over one",
            " * power of two below 2^53: long division gives 54 quotient bits and a sticky bit, rounded to",
            " * nearest even to the double's 53 bits, then to the float's 24. */",
            "static float gs_alpha_f(float tau)",
            "{",
            "    gs_f32_bits b;",
            "    uint64_t s, n, q, m53;",
            "    uint32_t keep, rem;",
            "    int ex, k, i;",
            f"    if (!(tau >= {f32_lit(tiny)})) {{",
            "        return 1.0f; /* tau is 0 (or tiny): no filtering */",
            "    }",
            "    b.f = tau;",
            "    ex = (int)((b.u >> 23) & 0xFFu) - 150; /* tau = m * 2^ex */",
            f"    k = -ex > {c} ? -ex : {c}; /* tau and dt are integers over 2^k */",
            f"    n = (uint64_t){d}u << (k - {c});",
            "    s = ((uint64_t)((b.u & 0x7FFFFFu) | 0x800000u) << (ex + k)) + n;",
            "    ex = 0;",
            "    while (n < s) { /* normalise: 1 <= n / s < 2, the quotient is 2^ex * n / s */",
            "        n <<= 1;",
            "        ex--;",
            "    }",
            "    q = 0u;",
            "    for (i = 0; i < 54; i++) {",
            "        q <<= 1;",
            "        if (n >= s) {",
            "            n -= s;",
            "            q |= 1u;",
            "        }",
            "        n <<= 1;",
            "    }",
            "    m53 = q >> 1; /* the remainder n is the sticky bit */",
            "    if ((q & 1u) != 0u && (n != 0u || (m53 & 1u) != 0u)) {",
            "        m53++;",
            "    }",
            "    if (m53 == (UINT64_C(1) << 53)) {",
            "        m53 >>= 1;",
            "        ex++;",
            "    }",
            "    keep = (uint32_t)(m53 >> 29);",
            "    rem = (uint32_t)m53 & 0x1FFFFFFFu;",
            "    if (rem > 0x10000000u || (rem == 0x10000000u && (keep & 1u) != 0u)) {",
            "        keep++;",
            "    }",
            "    if (keep == 0x1000000u) {",
            "        keep >>= 1;",
            "        ex++;",
            "    }",
            "    b.u = ((uint32_t)(ex + 127) << 23) | (keep & 0x7FFFFFu);",
            "    return b.f;",
            "}",
            "",
        ]

    # ------------------------------------------------------------- the setter

    def _tabled(self, p: ir.Param) -> tuple[float, float, int] | None:
        """(lo, hi, check) of a parameter the bounds table checks (check 2: also a whole number)."""
        if p.kind is Ty.ENUM:
            return 0.0, float(len(p.members) - 1), 2
        if p.kind is Ty.REAL:
            lo, hi = bound_up(float(p.lo)), bound_down(float(p.hi))
            if math.isfinite(lo) and math.isfinite(hi):
                return lo, hi, 1
        return None  # a bool, or a bound beyond the float range: checked in its case

    def function(self, derive: Derive, ticks: set[str], alphas: set[str]) -> list[str]:
        """The setter's lines; `derive(out, p)` writes the double setter's derivations (the fallback)."""
        spec, n, names = self.spec, self.names.n, self.names
        out = Out()
        w = out.w
        table = [self._tabled(p) for p in spec.params]
        if any(t is not None for t in table):
            rows = [t or (0.0, 0.0, 0) for t in table]
            w("/* The float setter's checks by parameter id: 1 range, 2 range and a whole number (an enum index),")
            w(" * 0 none here; the bounds rounded inward to float (one table instead of a compare per case). */")
            w(f"static const uint8_t gs_setf_check[{len(rows)}] = {{{', '.join(f'{c}u' for _, _, c in rows)}}};")
            w(f"static const float gs_setf_lo[{len(rows)}] = {{{', '.join(f32_lit(lo) for lo, _, _ in rows)}}};")
            w(f"static const float gs_setf_hi[{len(rows)}] = {{{', '.join(f32_lit(hi) for _, hi, _ in rows)}}};")
            w()
        w(f"int {n}_set_param_f({n}_params *p, {n}_param_id id, float value)")
        w("{")
        out.ind = 1
        if not spec.params:
            w("(void)p;")
            w("(void)value;")
        if any(t is not None for t in table):
            w(f"if ((uint32_t)id < {len(table)}u && gs_setf_check[id] != 0u) {{")
            w("    if (!(value >= gs_setf_lo[id] && value <= gs_setf_hi[id])) {")
            w(f"        return {names.P}_ERANGE;")
            w("    }")
            w("    if (gs_setf_check[id] == 2u && (float)(uint8_t)value != value) {")
            w(f"        return {names.P}_ERANGE;")
            w("    }")
            w("}")
        w("switch (id) {")
        for p, t in zip(spec.params, table, strict=True):
            w(f"case {names.param_const(p)}: /* {self.cite(p.loc)} */")
            out.ind += 1
            if p.kind is Ty.ENUM:
                w(f"p->{p.name} = (uint8_t)value;")
            elif p.kind is Ty.BOOL:
                w(f"p->{p.name} = value != 0.0f;")
            else:
                if t is None:
                    w(f"if (!({range_test(float(p.lo), float(p.hi))})) {{")
                    w(f"    return {names.P}_ERANGE;")
                    w("}")
                w(f"p->{p.name} = value;" if self.f32 else f"p->{p.name} = (double)value;")
            self._derive(out, p, derive, ticks, alphas)
            w(f"return {names.P}_OK;")
            out.ind -= 1
        w("default:")
        w(f"    return {names.P}_EUNKNOWN;")
        w("}")
        out.ind = 0
        w("}")
        w()
        return out.lines

    def _derive(self, out: Out, p: ir.Param, derive: Derive, ticks: set[str], alphas: set[str]) -> None:
        exact_t = p.name in ticks and self.ticks_exact()
        exact_a = p.name in alphas and self.alpha_exact_for(p)
        if exact_t:
            self.uses_bits = self.exact_ticks = True
            out.w(f"p->{p.name}__ticks = gs_ms_to_ticks_f(p->{p.name});")
        if exact_a:
            self.uses_bits = self.exact_alpha = True
            out.w(f"p->{p.name}__alpha = gs_alpha_f(p->{p.name});")
        rest_t = ticks if not exact_t else ticks - {p.name}
        rest_a = alphas if not exact_a else alphas - {p.name}
        derive(out, p, rest_t, rest_a)
