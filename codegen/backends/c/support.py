"""The generated source around the step: static helpers, the parameter functions, init, the
state-name functions and the static size contract of the structs."""

from __future__ import annotations

from ... import ir
from ...ir import Ty
from ...semantics import PI, SIN_COEFFS
from .expressions import CExpr
from .header import Field, Header
from .layout import Out
from .names import Names
from .setter_f32 import SetterF32

# Ramp shapes by code; a selector member of another name takes the cosine, as the reference
# model's `_shape` falls through to it.
SHAPES = ("none", "linear", "smoothstep", "minjerk", "cosine")


def shape_code(name: str) -> int:
    return SHAPES.index(name) if name in SHAPES else SHAPES.index("cosine")


class Support:
    def __init__(self, spec: ir.Spec, names: Names, ex: CExpr, header: Header, cite: str) -> None:
        self.spec = spec
        self.names = names
        self.ex = ex
        self.header = header
        self.file = cite
        self.real = "float" if spec.real == "float32" else "double"
        self.helpers: set[str] = set()
        self.shapes: set[str] = set()  # ramp shapes the step can select
        self.setter_f32 = SetterF32(spec, names, self.cite)

    def cite(self, loc: object) -> str:
        return f"{self.file}:{getattr(loc, 'line', 0)}"

    def helper(self, name: str) -> str:
        self.helpers.add(name)
        return f"gs_{name}"

    # ------------------------------------------------------------- static helpers

    def helper_lines(self) -> list[str]:
        """Static helpers with exactly the reference model's semantics (`a < b ? a : b` etc.)."""
        R, h, L = self.real, self.helpers, self.ex.lit
        zero = L(0.0)
        rate = repr(float(self.spec.rate_hz))
        lines: list[str] = []
        if "ms_to_ticks" in h:
            lines += [
                "/* ceil(ms * rate / 1000) in double precision, saturated to uint32 (semantics.ms_to_ticks). */",
                "static uint32_t gs_ms_to_ticks(double ms)",
                "{",
                f"    const double t = ms * {rate} / 1000.0;",
                "    uint32_t n;",
                "    if (!(t > 0.0)) {",
                "        return 0u;",
                "    }",
                "    if (t >= 4294967295.0) {",
                "        return UINT32_MAX;",
                "    }",
                "    n = (uint32_t)t;",
                "    return ((double)n < t) ? n + 1u : n;",
                "}",
                "",
            ]
        if "alpha" in h:
            lines += [
                "/* dt / (tau + dt) in double precision (semantics.lowpass_alpha). */",
                "static double gs_alpha(double tau_ms)",
                "{",
                f"    const double dt_ms = 1000.0 / {rate};",
                "    return dt_ms / (tau_ms + dt_ms);",
                "}",
                "",
            ]
        simple = {
            "is_finite": ("/* Neither infinite nor NaN: x - x is 0 only then (no libm, and no -ffinite-math-only). */",
                          f"static inline bool gs_is_finite({R} x) {{ return (x - x) == {zero}; }}"),
            "min": ("", f"static inline {R} gs_min({R} a, {R} b) {{ return a < b ? a : b; }}"),
            "max": ("", f"static inline {R} gs_max({R} a, {R} b) {{ return a > b ? a : b; }}"),
            "clamp": ("", f"static inline {R} gs_clamp({R} x, {R} lo, {R} hi) {{ return x < lo ? lo : (x > hi ? hi : x); }}"),
            "abs": ("", f"static inline {R} gs_abs({R} x) {{ return x < {zero} ? -x : x; }}"),
        }
        for name, (doc, text) in simple.items():
            if name in h:
                lines += ([doc] if doc else []) + [text]
        if "all_in" in h:
            lines += [
                "/* Every element within [lo, hi] (false for NaN). With SIMD, counting the elements in range",
                " * without an early exit lets the compiler test four at a time (gcc does not vectorise at -Os);",
                " * without, stopping at the first element out of range is cheaper. */",
                f"static inline bool gs_all_in(const {R} *x, uint32_t n, {R} lo, {R} hi)",
                "{",
                "    uint32_t k;",
                "#if (defined(__SSE2__) || defined(__ARM_NEON)) && !(defined(__OPTIMIZE_SIZE__) && !defined(__clang__))",
                "    uint32_t in = 0u;",
                "#if defined(__clang__)",
                "#pragma clang loop unroll(disable) /* clang -O2 unrolls the loop whole, and then does not vectorise it */",
                "#endif",
                "    for (k = 0u; k < n; k++) {",
                "        in += (uint32_t)(x[k] >= lo) & (uint32_t)(x[k] <= hi);",
                "    }",
                "    return in == n;",
                "#else",
                "    for (k = 0u; k < n; k++) {",
                "        if (!(x[k] >= lo && x[k] <= hi)) {",
                "            return false;",
                "        }",
                "    }",
                "    return true;",
                "#endif",
                "}",
            ]
        if "ramp" in h:
            lines += self._shape_lines() + self._ramp_lines()
        if lines and lines[-1] != "":
            lines.append("")
        lines += self.setter_f32.helper_lines()
        if lines and lines[-1] != "":
            lines.append("")
        return lines

    def _shape_lines(self) -> list[str]:
        """Ramp shapes as the same Horner polynomials as the reference model's `_shape`."""
        R, L = self.real, self.ex.lit
        used = [s for s in SHAPES if s in self.shapes]
        lines = ["/* ramp shapes, by code */", "enum {"]
        lines += [f"    GS_SHAPE_{s.upper()} = {SHAPES.index(s)}{',' if k + 1 < len(used) else ''}"
                  for k, s in enumerate(used)]
        lines += ["};"]
        c = [L(v) for v in SIN_COEFFS]
        half = L(0.5)
        lines += [
            "",
            "/* The shape on [0, 1], a polynomial in Horner form (no libm), evaluated in the model's order. */",
            f"static inline {R} gs_shape(uint8_t shape, {R} x)",
            "{",
        ]
        body: dict[str, list[str]] = {
            "none": [f"return {L(1.0)}; /* reached only if the shape is switched to none mid-ramp: jump */"],
            "linear": ["return x;"],
            "smoothstep": [f"return x * x * ({L(3.0)} - {L(2.0)} * x);"],
            "minjerk": [f"return x * x * x * ({L(10.0)} + x * ({L(6.0)} * x - {L(15.0)}));"],
            "cosine": [
                "/* (1 - cos(pi x)) / 2 = 1/2 + sin(pi (x - 1/2)) / 2, sin as an odd Taylor polynomial */",
                f"const {R} u = {L(PI)} * (x - {half});",
                f"const {R} u2 = u * u;",
                f"const {R} sn = u * ({c[0]} + u2 * ({c[1]} + u2 * ({c[2]} + u2 * ({c[3]} + u2 * ({c[4]} + u2 * {c[5]})))));",
                f"return {half} + {half} * sn;",
            ],
        }
        if len(used) == 1:
            unused = ["    (void)shape;"] + (["    (void)x;"] if used == ["none"] else [])
            lines += unused + [f"    {b}" for b in body[used[0]]]
        else:
            lines.append("    switch (shape) {")
            for s in used[:-1]:
                lines.append(f"    case GS_SHAPE_{s.upper()}:")
                lines += [f"        {b}" for b in body[s]]
            lines.append(f"    default: /* GS_SHAPE_{used[-1].upper()} */")
            if len(body[used[-1]]) > 1:
                lines.append("    {")
                lines += [f"        {b}" for b in body[used[-1]]]
                lines.append("    }")
            else:
                lines += [f"        {b}" for b in body[used[-1]]]
            lines.append("    }")
        lines += ["}", ""]
        return lines

    def _ramp_lines(self) -> list[str]:
        R, n = self.real, self.names.n
        none = "none" in self.shapes
        length = "(*shape == GS_SHAPE_NONE) ? 0u : (v > r->start ? *on : *off)" if none else "v > r->start ? *on : *off"
        return [
            "/* One tick of a ramped output (docs/semantics.md): a new target starts from the current value and",
            " * takes `on` ticks upward, `off` downward; returns the ramped value. The shape and lengths are",
            " * passed by address: read only when used, they cost a step at rest nothing. */",
            f"static inline {R} gs_ramp({n}_ramp *r, {R} v, bool first, const uint8_t *shape, const uint32_t *on,",
            "                           const uint32_t *off)",
            "{",
            "    if (first) {",
            "        r->y = v;",
            "        r->start = v;",
            "        r->target = v;",
            "    } else if (v != r->target) {",
            "        r->start = r->y;",
            "        r->target = v;",
            "        r->k = 0u;",
            f"        r->n = {length};",
            "    }",
            "    if (r->k < r->n) {",
            "        r->k++;",
            "    }",
            "    if (r->k >= r->n) {",
            "        r->y = v;",
            "    } else {",
            f"        r->y = r->start + (v - r->start) * gs_shape(*shape, ({R})r->k / ({R})r->n);",
            "    }",
            "    return r->y;",
            "}",
        ]

    # ------------------------------------------------------------- parameter functions

    def params_functions(self) -> list[str]:
        spec, n, names = self.spec, self.names.n, self.names
        ticks, alphas = self.header.derived()
        tick_names = {p.name for p in ticks}
        alpha_names = {p.name for p in alphas}
        out = Out()
        w = out.w
        w(f"void {n}_params_init({n}_params *p)")
        w("{")
        out.ind = 1
        for p in spec.params:
            if p.kind is Ty.ENUM:
                w(f"p->{p.name} = {names.member_const(p, int(p.default))}; /* {self.cite(p.loc)} */")
            elif p.kind is Ty.BOOL:
                w(f"p->{p.name} = {'true' if p.default else 'false'}; /* {self.cite(p.loc)} */")
            else:
                w(f"p->{p.name} = {self.ex.lit(p.default)}; /* {self.cite(p.loc)} */")
        for p in spec.params:
            self._derive(out, p, tick_names, alpha_names)
        if not spec.params:
            w("p->unused__ = 0u;")
        out.ind = 0
        w("}")
        w()
        w(f"int {n}_set_param({n}_params *p, {n}_param_id id, double value)")
        w("{")
        out.ind = 1
        if not spec.params:
            w("(void)p;")
            w("(void)value;")
        w("switch (id) {")
        for p in spec.params:
            w(f"case {names.param_const(p)}: /* {self.cite(p.loc)} */")
            out.ind += 1
            if p.kind is Ty.ENUM:
                w(f"if (!(value >= 0.0 && value <= {len(p.members) - 1}.0) || (double)(uint8_t)value != value) {{")
                w(f"    return {names.P}_ERANGE;")
                w("}")
                w(f"p->{p.name} = (uint8_t)value;")
            elif p.kind is Ty.BOOL:
                w(f"p->{p.name} = value != 0.0;")
            else:
                w(f"if (!(value >= {p.lo!r} && value <= {p.hi!r})) {{")
                w(f"    return {names.P}_ERANGE;")
                w("}")
                w(f"p->{p.name} = ({self.real})value;" if self.real == "float" else f"p->{p.name} = value;")
            self._derive(out, p, tick_names, alpha_names)
            w(f"return {names.P}_OK;")
            out.ind -= 1
        w("default:")
        w(f"    return {names.P}_EUNKNOWN;")
        w("}")
        out.ind = 0
        w("}")
        w()
        return out.lines + self.setter_f32.function(self._derive, tick_names, alpha_names)

    def _derive(self, out: Out, p: ir.Param, ticks: set[str], alphas: set[str]) -> None:
        if p.name in ticks:
            out.w(f"p->{p.name}__ticks = {self.helper('ms_to_ticks')}((double)p->{p.name});")
        if p.name in alphas:
            cast = "(float)" if self.real == "float" else ""
            out.w(f"p->{p.name}__alpha = {cast}{self.helper('alpha')}((double)p->{p.name});")

    def init_function(self) -> list[str]:
        n, zero = self.names.n, self.ex.lit(0.0)
        out = Out()
        w = out.w
        w(f"void {n}_init({n}_state *s)")
        w("{")
        out.ind = 1
        for f in self.header.state_fields():
            m = next((m for m in self.spec.machines if m.name == f.name), None)
            if m is not None:
                w(f"s->{f.name} = {self.names.state_const(m, m.initial)};")
            elif f.ctype.endswith("_ramp"):
                for sub, value in (("y", zero), ("start", zero), ("target", zero), ("k", "0u"), ("n", "0u")):
                    w(f"s->{f.name}.{sub} = {value};")
            elif f.ctype == "bool":
                w(f"s->{f.name} = false;")
            elif f.ctype == "uint32_t":
                w(f"s->{f.name} = 0u;")
            else:
                w(f"s->{f.name} = {zero};")
        out.ind = 0
        w("}")
        w()
        return out.lines

    def state_name_functions(self) -> list[str]:
        lines: list[str] = []
        for m in self.spec.machines:
            lines += [f"const char *{self.names.state_name_fn(m)}(uint8_t state)", "{", "    switch (state) {"]
            for st in m.states:
                lines += [f"    case {self.names.state_const(m, st.index)}:", f'        return "{st.name}";']
            lines += ["    default:", '        return "?";', "    }", "}", ""]
        return lines

    def size_contract(self) -> list[str]:
        """Negative-array typedefs (C99 has no _Static_assert): no padding between struct fields."""
        lines = [
            "/* Static size contract: the fields of each struct follow one another without padding (they are",
            " * ordered by alignment). A build where this fails has an unusual ABI: the array size becomes -1. */",
        ]
        for name, fields in self.header.structs().items():
            last: Field = fields[-1]
            before = sum(f.size for f in fields) - last.size
            lines.append(f"typedef char {name}_unpadded[offsetof({name}, {last.name}) == {before}u ? 1 : -1];")
        return [*lines, ""]
