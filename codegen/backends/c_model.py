"""IR -> C99: a header and a source file per spec, mirroring the Python reference model.

The generated step performs the same floating-point operations, in the same order and with the
same association, as the model from `python_model.py`, so that a build with
`-std=c99 -ffp-contract=off` agrees with it bit for bit (float32 or float64, the spec's `real`).
Derived parameters (tick counts, low-pass coefficients) are computed in double precision by the
same formulas as `common.ms_to_ticks` and `common.lowpass_alpha`.

Shape of the output, after StateSmith and nanopb: readable code, each guard, transition and
output citing `spec:line` and its text; a defensive `default:` on each state switch; no heap,
no globals, no libm; the header carries the spec hash and the generator format, and refuses to
build against a runtime of another format.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from .. import GENERATOR_FORMAT, ir
from ..errors import Loc, SpecError
from ..ir import Ty
from ..semantics import PI, SIN_COEFFS, lowpass_alpha, ms_to_ticks, real_repr, shape_members, signal_stateful
from ..units import fmt

_CMP = {"<", "<=", ">", ">=", "==", "!="}
_ARITH = {"+", "-", "*", "/"}
# Shapes with their own polynomial; any other selector value takes the cosine branch, exactly as
# the reference model's `_shape` falls through to it.
_POLY_SHAPES = ("linear", "smoothstep", "minjerk")


def _comment(text: str) -> str:
    """Text made safe inside a C block comment, on one line."""
    return " ".join(text.replace("*/", "* /").replace("/*", "/ *").split())


def _unparen(text: str) -> str:
    """`(a == b)` -> `a == b`, for `if (...)` (clang warns about doubled parentheses)."""
    if not (text.startswith("(") and text.endswith(")")):
        return text
    depth = 0
    for k, ch in enumerate(text):
        depth += ch == "("
        depth -= ch == ")"
        if depth == 0 and k < len(text) - 1:
            return text  # the first parenthesis closes before the end: `(a) && (b)`
    return text[1:-1]


@dataclass
class _Out:
    """Lines of one generated file, with indentation."""

    lines: list[str] = field(default_factory=list)
    ind: int = 0

    def w(self, text: str = "") -> None:
        self.lines.append(("    " * self.ind + text) if text else "")

    def text(self) -> str:
        return "\n".join(self.lines) + "\n"


class _CEmitter:
    def __init__(self, spec: ir.Spec, rel_file: str) -> None:
        self.spec = spec
        self.file = rel_file
        self.f32 = spec.real == "float32"
        self.real = "float" if self.f32 else "double"
        self.n = spec.name
        self.P = spec.name.upper()
        self.helpers: set[str] = set()  # static helpers the .c file needs
        self.locals: list[str] = []  # step locals, to mark the ones the step never reads
        self.inline: dict[str, str] = {}  # pure locals written out where they are used -> machine
        self._check_supported()
        self._check_names()

    # ------------------------------------------------------------- names and literals

    def _check_supported(self) -> None:
        for m in self.spec.machines:
            for t in m.transitions:
                for node in ir.walk(t.guard):
                    if isinstance(node, ir.StateOut) and node.machine is m:
                        raise SpecError(
                            node.loc, f"a guard of machine '{m.name}' reads its own output key "
                            f"'{node.key}', which is only defined after the transition"
                        )

    def _check_names(self) -> None:
        """Refuse specs whose names would make two C identifiers the same (`a`.`b_c` and `a_b`.`c`)."""
        seen: dict[str, str] = {}

        def claim(ident: str, what: str, loc: Loc | None) -> None:
            if ident in seen and seen[ident] != what:
                raise SpecError(loc, f"{what} and {seen[ident]} both become the C name {ident}: rename one")
            seen[ident] = what

        for word in ("H", "GENERATOR_FORMAT", "SPEC_HASH", "SPEC_HASH32", "RATE_HZ", "N_INPUTS", "N_PARAMS",
                     "N_MACHINES", "N_OUTPUTS", "N_INVARIANTS", "CHECK_INVARIANTS", "OK", "EUNKNOWN", "ERANGE",
                     "PARAM_COUNT"):
            claim(f"{self.P}_{word}", "a generated macro", None)
        for p in self.spec.params:
            claim(self.param_const(p), f"parameter {p.name}", p.loc)
            for k, member in enumerate(p.members):
                claim(self.member_const(p, k), f"enum member {p.name}.{member}", p.loc)
        for m in self.spec.machines:
            for st in m.states:
                claim(self.state_const(m, st.index), f"state {m.name}.{st.name}", st.loc)
        fields: dict[str, str] = {}
        for i in self.spec.inputs:
            for f in (i.name, f"{i.name}_age_ms"):
                if f in fields:
                    raise SpecError(i.loc, f"input field {f} is both {fields[f]} and input {i.name}'s")
                fields[f] = f"input {i.name}'s"

    def cite(self, loc: object) -> str:
        return f"{self.file}:{getattr(loc, 'line', 0)}"

    def lit(self, value: float) -> str:
        """A real literal with exactly the value the Python model's constant has."""
        text = real_repr(value, self.spec.real) + ("f" if self.f32 else "")
        return f"({text})" if text.startswith("-") else text

    def state_const(self, m: ir.Machine, index: int) -> str:
        return f"{self.P}_{m.name.upper()}_{m.states[index].name.upper()}"

    def member_const(self, p: ir.Param, index: int) -> str:
        return f"{self.P}_{p.name.upper()}_{p.members[index].upper()}"

    def param_const(self, p: ir.Param) -> str:
        return f"{self.P}_PARAM_{p.name.upper()}"

    def helper(self, name: str) -> str:
        self.helpers.add(name)
        return f"gs_{name}"

    def fresh_limit(self, i: ir.Input) -> str:
        """`age <= fresh_ms` for an integer age: the deadline rounded down."""
        return f"{int(i.fresh_ms)}u"

    # ------------------------------------------------------------- expressions

    def expr(self, e: ir.Expr) -> str:
        if isinstance(e, ir.Const):
            if e.ty is Ty.BOOL:
                return "true" if e.value else "false"
            return self.lit(e.value)
        if isinstance(e, ir.InputElem):
            return f"in->{e.input.name}" if e.elem is None else f"in->{e.input.name}[{e.elem}]"
        if isinstance(e, ir.ParamRef):
            return f"p->{e.param.name}"
        if isinstance(e, ir.EnumIs):
            return f"(p->{e.param.name} == {self.member_const(e.param, e.member)})"
        if isinstance(e, ir.SignalRef):
            if f"sig__{e.signal.name}" in self.inline:
                return f"gs_sig_{e.signal.name}({', '.join(self.free(e.signal.expr))})"
            return f"sig__{e.signal.name}"
        if isinstance(e, ir.InState):
            return f"(st__{e.machine.name} == {self.state_const(e.machine, e.state)})"
        if isinstance(e, ir.StateOut):
            return f"so__{e.machine.name}__{e.key}"
        if isinstance(e, ir.OutputRef):
            return f"o__{e.output.name}"
        if isinstance(e, ir.Settled):
            j = e.output.ramp_slot
            return f"(s->ramp__k[{j}] >= s->ramp__n[{j}])"
        if isinstance(e, ir.Valid):
            if f"ok__{e.input.name}" in self.inline:
                return f"gs_valid_{e.input.name}(in)"
            return f"ok__{e.input.name}"
        if isinstance(e, ir.Prev):
            return f"prev__{e.slot}"
        if isinstance(e, ir.LowPass):
            return f"lp__{e.slot}"
        if isinstance(e, ir.Unary):
            a = self.expr(e.arg)
            if e.op == "not":
                return f"(!{a})"
            if e.op == "neg":
                return f"(-{a})"
            return f"{self.helper('abs')}({a})"
        if isinstance(e, ir.Binary):
            return self.binary(e)
        if isinstance(e, ir.Cond):
            return f"({self.expr(e.cond)} ? {self.expr(e.then)} : {self.expr(e.other)})"
        if isinstance(e, ir.Clamp):
            return f"{self.helper('clamp')}({self.expr(e.arg)}, {self.expr(e.lo)}, {self.expr(e.hi)})"
        raise TypeError(f"unhandled IR node {type(e).__name__}")

    def free(self, e: ir.Expr) -> list[str]:
        """What a signal function needs passed: `in`, `p` and the step locals it reads."""
        names: set[str] = set()
        stack = [e]
        while stack:
            node = stack.pop()
            if isinstance(node, ir.SignalRef):
                name = f"sig__{node.signal.name}"
                if name in self.inline:
                    names.update(self.free(node.signal.expr))
                else:
                    names.add(name)
            elif isinstance(node, ir.Valid):
                names.add("in" if f"ok__{node.input.name}" in self.inline else f"ok__{node.input.name}")
            elif isinstance(node, ir.Prev):
                names.add(f"prev__{node.slot}")
            elif isinstance(node, ir.LowPass):
                names.add(f"lp__{node.slot}")
            else:
                if isinstance(node, ir.InputElem):
                    names.add("in")
                elif isinstance(node, (ir.ParamRef, ir.EnumIs)):
                    names.add("p")
                stack.extend(ir.children(node))
        first = [n for n in ("in", "p") if n in names]
        return first + sorted(names - {"in", "p"})

    def _param_decl(self, name: str) -> str:
        if name == "in":
            return f"const {self.n}_inputs *in"
        if name == "p":
            return f"const {self.n}_params *p"
        if name.startswith("sig__"):
            sig = next(x for x in self.spec.signals if f"sig__{x.name}" == name)
            return f"{self.ctype(sig.ty)} {name}"
        if name.startswith("prev__"):
            return f"{self.ctype(self.spec.prev_slots[int(name[6:])])} {name}"
        if name.startswith("lp__"):
            return f"{self.real} {name}"
        return f"bool {name}"

    def _lazy_functions(self) -> list[str]:
        """The signals and validity checks the step evaluates only where a state needs them."""
        lines: list[str] = []
        for i in self.spec.inputs:
            if f"ok__{i.name}" in self.inline:
                lines += [
                    f"/* input {i.name} valid: fresh, finite and within range, {self.cite(i.loc)} */",
                    f"static inline bool gs_valid_{i.name}(const {self.n}_inputs *in)",
                    "{",
                    f"    return {self._valid_cond(i)};",
                    "}",
                    "",
                ]
        for sig in self.spec.signals:
            if f"sig__{sig.name}" not in self.inline:
                continue
            params = ", ".join(self._param_decl(n) for n in self.free(sig.expr)) or "void"
            doc = f": {_comment(sig.doc)}" if sig.doc else ""
            lines += [
                f"/* signal {sig.name}, {self.cite(sig.loc)}{doc} */",
                f"static inline {self.ctype(sig.ty)} gs_sig_{sig.name}({params})",
                "{",
                f"    return {_unparen(self.expr(sig.expr))};",
                "}",
                "",
            ]
        return lines

    def binary(self, e: ir.Binary) -> str:
        a, b = self.expr(e.left), self.expr(e.right)
        if e.op in ("min", "max"):
            return f"{self.helper(e.op)}({a}, {b})"
        if e.op == "and":
            return f"({a} && {b})"
        if e.op == "or":
            return f"({a} || {b})"
        if e.op in _CMP or e.op in _ARITH:
            return f"({a} {e.op} {b})"
        raise TypeError(f"unhandled operator {e.op}")

    def duration(self, d: ir.Duration) -> str:
        if d.param is not None:
            return f"p->{d.param.name}__ticks"
        assert d.ms is not None
        return f"{ms_to_ticks(d.ms, self.spec.rate_hz)}u"

    def ctype(self, ty: Ty) -> str:
        return "bool" if ty is Ty.BOOL else self.real

    # ------------------------------------------------------------- files

    def files(self) -> dict[str, str]:
        source = self.source()  # first: it decides which helpers exist
        return {f"{self.n}.h": self.header(), f"{self.n}.c": source}

    def banner(self, out: _Out, what: str) -> None:
        spec = self.spec
        out.w(f"/* {what} of spec `{spec.name}`, generated by gaitspec from {self.file}.")
        out.w(" *")
        out.w(" * Do not edit: change the spec and run `gaitspec generate`. Each guard, transition and")
        out.w(" * output cites the spec line it comes from. The semantics of a tick are in docs/semantics.md.")
        if spec.doc:
            out.w(" *")
            out.w(f" * {_comment(spec.doc)}")
        out.w(" */")

    # ------------------------------------------------------------- header

    def header(self) -> str:
        spec, P, n, R = self.spec, self.P, self.n, self.real
        out = _Out()
        w = out.w
        self.banner(out, "Interface")
        w(f"#ifndef {P}_H")
        w(f"#define {P}_H")
        w()
        w("#include <stdbool.h>")
        w("#include <stdint.h>")
        w()
        w("/* Generator and runtime are locked by format: gaitspec_runtime.h checks GAITSPEC_GENERATED_FORMAT,")
        w(" * and this header checks GAITSPEC_RUNTIME_FORMAT when the runtime header came first. */")
        w(f"#define {P}_GENERATOR_FORMAT {GENERATOR_FORMAT}")
        w(f"#define GAITSPEC_GENERATED_FORMAT {GENERATOR_FORMAT}")
        w(f"#if defined(GAITSPEC_RUNTIME_FORMAT) && (GAITSPEC_RUNTIME_FORMAT != {P}_GENERATOR_FORMAT)")
        w(f'#error "{n}.h was generated for another gaitspec format than this runtime: regenerate it with `gaitspec generate`"')
        w("#endif")
        w()
        w("/* sha256 of the spec text (and any --set overrides); the uint32 is its first 8 hex digits. */")
        w(f'#define {P}_SPEC_HASH "{spec.source_hash}"')
        w(f"#define {P}_SPEC_HASH32 UINT32_C(0x{spec.source_hash[:8]})")
        w(f"#define {P}_RATE_HZ {spec.rate_hz!r}")
        w(f"#define {P}_N_INPUTS {len(spec.inputs)}")
        w(f"#define {P}_N_PARAMS {len(spec.params)}")
        w(f"#define {P}_N_MACHINES {len(spec.machines)}")
        w(f"#define {P}_N_OUTPUTS {len(spec.outputs)}")
        w(f"#define {P}_N_INVARIANTS {len(spec.invariants)}")
        w()
        w(f"/* Build with -D{P}_CHECK_INVARIANTS=1 to have the step evaluate the spec's invariants into")
        w(" * outputs.violated__ (a runtime monitor); otherwise that field stays 0 and costs nothing. */")
        w(f"#ifndef {P}_CHECK_INVARIANTS")
        w(f"#define {P}_CHECK_INVARIANTS 0")
        w("#endif")
        w()
        w(f"typedef {R} {n}_real;")
        w()
        w(f"#define {P}_OK 0")
        w(f"#define {P}_EUNKNOWN (-1) /* no such parameter */")
        w(f"#define {P}_ERANGE (-2) /* outside the declared range, or not an enum member index */")
        self._header_enums(out)
        self._header_inputs(out)
        self._header_params(out)
        self._header_state(out)
        self._header_outputs(out)
        w("/* Fill `p` with the spec's defaults (and their derived tick counts and coefficients). */")
        w(f"void {n}_params_init({n}_params *p);")
        w()
        w("/* Set one parameter (an enum by member index, a bool as value != 0) and refresh what is")
        w(f" * derived from it. Returns {P}_OK, or {P}_ERANGE / {P}_EUNKNOWN and leaves `p` unchanged.")
        w(" * Call it between steps, never concurrently with a step that reads the same `p`. */")
        w(f"int {n}_set_param({n}_params *p, {n}_param_id id, double value);")
        w()
        w("/* Put every machine in its initial state; the next step is the first tick. */")
        w(f"void {n}_init({n}_state *s);")
        w()
        w("/* One tick: inputs are sampled, signals computed, each machine takes at most one transition")
        w(" * (in step order), then outputs are computed from the post-transition states.")
        w(" * Reentrant: it touches only its arguments, which must not overlap. */")
        w(f"void {n}_step({n}_state *s, const {n}_params *p, const {n}_inputs *in, {n}_outputs *out);")
        w()
        w(f"#endif /* {P}_H */")
        return out.text()

    def _header_enums(self, out: _Out) -> None:
        w = out.w
        for p in self.spec.params:
            if p.kind is Ty.ENUM:
                w()
                w(f"/* parameter {p.name}, {self.cite(p.loc)} */")
                w("enum {")
                for k in range(len(p.members)):
                    w(f"    {self.member_const(p, k)} = {k}{',' if k + 1 < len(p.members) else ''}")
                w("};")
        for m in self.spec.machines:
            w()
            w(f"/* states of machine {m.name}, {self.cite(m.loc)}; held in a uint8_t */")
            w("enum {")
            for st in m.states:
                w(f"    {self.state_const(m, st.index)} = {st.index}{',' if st.index + 1 < len(m.states) else ''}")
            w("};")
        w()
        w("typedef enum {")
        for p in self.spec.params:
            w(f"    {self.param_const(p)} = {p.index},")
        w(f"    {self.P}_PARAM_COUNT = {len(self.spec.params)}")
        w(f"}} {self.n}_param_id;")
        w()

    def _header_inputs(self, out: _Out) -> None:
        w, n = out.w, self.n
        w("/* Sampled once a tick. An input is valid when its age is within fresh_ms and its value is")
        w(" * finite and within range; `<input>_age_ms` is how old the sample is (UINT32_MAX: none). */")
        w("typedef struct {")
        for i in self.spec.inputs:
            ty = self.ctype(i.kind)
            rng = f", [{i.lo:g}, {i.hi:g}]" if i.lo is not None and i.hi is not None else ""
            unit = fmt(i.unit)
            arr = f"[{i.size}]" if i.size is not None else ""
            doc = f": {_comment(i.doc)}" if i.doc else ""
            w(f"    {ty} {i.name}{arr}; /* {unit}{rng}, fresh {i.fresh_ms:g} ms, {self.cite(i.loc)}{doc} */")
            w(f"    uint32_t {i.name}_age_ms;")
        if not self.spec.inputs:
            w("    uint8_t unused__; /* the spec has no inputs */")
        w(f"}} {n}_inputs;")
        w()

    def _derived(self) -> tuple[list[ir.Param], list[ir.Param]]:
        ticks = [d.param for d in self.spec.durations() if d.param is not None]
        alphas = [a.tau.param for a in self.spec.alphas() if a.tau.param is not None]
        return ticks, alphas

    def _header_params(self, out: _Out) -> None:
        w, n = out.w, self.n
        w("/* Parameters, set with the setter so that derived fields stay consistent. */")
        w("typedef struct {")
        for p in self.spec.params:
            if p.kind is Ty.ENUM:
                w(f"    uint8_t {p.name}; /* enum {', '.join(p.members)}, {self.cite(p.loc)} */")
            elif p.kind is Ty.BOOL:
                w(f"    bool {p.name}; /* {self.cite(p.loc)} */")
            else:
                w(f"    {self.real} {p.name}; /* [{p.lo:g}, {p.hi:g}], {self.cite(p.loc)} */")
        ticks, alphas = self._derived()
        for p in ticks:
            w(f"    uint32_t {p.name}__ticks; /* derived: ceil({p.name} * rate / 1000) */")
        for p in alphas:
            w(f"    {self.real} {p.name}__alpha; /* derived: low-pass coefficient dt / ({p.name} + dt) */")
        if not self.spec.params:
            w("    uint8_t unused__; /* the spec has no parameters */")
        w(f"}} {n}_params;")
        w()

    def _header_state(self, out: _Out) -> None:
        spec, w, n, R = self.spec, out.w, self.n, self.real
        nr = len(spec.ramped())
        w("/* Everything kept between ticks. */")
        w("typedef struct {")
        for m in spec.machines:
            w(f"    uint8_t {m.name}; /* state of machine {m.name} ({self.P}_{m.name.upper()}_*) */")
            w(f"    uint32_t {m.name}__ticks; /* ticks since it entered that state, saturating */")
        for k, ty in enumerate(spec.prev_slots):
            w(f"    {self.ctype(ty)} prev__{k}; /* prev() slot {k} */")
        if spec.lowpass_slots:
            w(f"    {R} lp__[{spec.lowpass_slots}]; /* lowpass() outputs */")
        if nr:
            w(f"    {R} ramp__y[{nr}]; /* ramped value */")
            w(f"    {R} ramp__start[{nr}]; /* value when the current target was set */")
            w(f"    {R} ramp__target[{nr}];")
            w(f"    uint32_t ramp__k[{nr}]; /* ticks into the ramp */")
            w(f"    uint32_t ramp__n[{nr}]; /* ramp length in ticks (0: instant) */")
        w("    bool started__; /* false until the first tick */")
        w(f"}} {n}_state;")
        w()

    def _header_outputs(self, out: _Out) -> None:
        spec, w, n = self.spec, out.w, self.n
        w("/* Computed each tick from the post-transition states; always finite and within range. */")
        w("typedef struct {")
        for o in spec.outputs:
            doc = f": {_comment(o.doc)}" if o.doc else ""
            w(f"    {self.real} {o.name}; /* [{o.lo:g}, {o.hi:g}], safe {o.safe:g}, {self.cite(o.loc)}{doc} */")
        if spec.invariants:
            words = (len(spec.invariants) + 31) // 32
            w(f"    uint32_t violated__[{words}]; /* bit k: invariant k does not hold after this tick */")
        w(f"}} {n}_outputs;")
        w()

    # ------------------------------------------------------------- source

    def source(self) -> str:
        step = self._step()  # first: the step decides what is evaluated lazily and which helpers exist
        lazy = self._lazy_functions()
        params = self._params_functions()
        init = self._init_function()
        out = _Out()
        w = out.w
        self.banner(out, "Step function")
        w()
        w(f'#include "{self.n}.h"')
        w()
        out.lines += self._helpers()
        out.lines += params + init + lazy + step
        return out.text()

    def _helpers(self) -> list[str]:
        """Static helpers with exactly the reference model's semantics (`a < b ? a : b` etc.)."""
        R, h = self.real, self.helpers
        zero = self.lit(0.0)
        rate = repr(float(self.spec.rate_hz))
        lines: list[str] = []
        if "ms_to_ticks" in h:
            lines += [
                "/* ceil(ms * rate / 1000) in double precision, saturated to uint32 (common.ms_to_ticks). */",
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
                "/* dt / (tau + dt) in double precision (common.lowpass_alpha). */",
                "static double gs_alpha(double tau_ms)",
                "{",
                f"    const double dt_ms = 1000.0 / {rate};",
                "    return dt_ms / (tau_ms + dt_ms);",
                "}",
                "",
            ]
        simple = {
            "min": f"static inline {R} gs_min({R} a, {R} b) {{ return a < b ? a : b; }}",
            "max": f"static inline {R} gs_max({R} a, {R} b) {{ return a > b ? a : b; }}",
            "clamp": f"static inline {R} gs_clamp({R} x, {R} lo, {R} hi) {{ return x < lo ? lo : (x > hi ? hi : x); }}",
            "abs": f"static inline {R} gs_abs({R} x) {{ return x < {zero} ? -x : x; }}",
        }
        for name, text in simple.items():
            if name in h:
                lines.append(text)
        if "all_in" in h:
            lines += [
                "/* Every element within [lo, hi] (false for NaN). */",
                f"static inline bool gs_all_in(const {R} *x, uint32_t n, {R} lo, {R} hi)",
                "{",
                "    uint32_t k;",
                "    for (k = 0u; k < n; k++) {",
                "        if (!(x[k] >= lo && x[k] <= hi)) {",
                "            return false;",
                "        }",
                "    }",
                "    return true;",
                "}",
            ]
        lines += self._shape_helpers()
        if lines and lines[-1] != "":
            lines.append("")
        return lines

    def _shape_helpers(self) -> list[str]:
        """Ramp shapes as the same Horner polynomials as python_model._shape."""
        R, h, L = self.real, self.helpers, self.lit
        lines: list[str] = []
        if "smoothstep" in h:
            lines.append(f"static inline {R} gs_smoothstep({R} x) {{ return x * x * ({L(3.0)} - {L(2.0)} * x); }}")
        if "minjerk" in h:
            lines.append(f"static inline {R} gs_minjerk({R} x) {{ return x * x * x * ({L(10.0)} + x * ({L(6.0)} * x - {L(15.0)})); }}")
        if "cosine" in h:
            c = [L(v) for v in SIN_COEFFS]
            half = L(0.5)
            lines += [
                "/* (1 - cos(pi x)) / 2 = 1/2 + sin(pi (x - 1/2)) / 2, sin as an odd Taylor polynomial. */",
                f"static inline {R} gs_cosine({R} x)",
                "{",
                f"    const {R} u = {L(PI)} * (x - {half});",
                f"    const {R} u2 = u * u;",
                f"    const {R} sn = u * ({c[0]} + u2 * ({c[1]} + u2 * ({c[2]} + u2 * ({c[3]} + u2 * ({c[4]} + u2 * {c[5]})))));",
                f"    return {half} + {half} * sn;",
                "}",
            ]
        return lines

    # ------------------------------------------------------------- parameter functions

    def _params_functions(self) -> list[str]:
        spec, n = self.spec, self.n
        ticks, alphas = self._derived()
        tick_names = {p.name for p in ticks}
        alpha_names = {p.name for p in alphas}
        out = _Out()
        w = out.w
        w(f"void {n}_params_init({n}_params *p)")
        w("{")
        out.ind = 1
        for p in spec.params:
            if p.kind is Ty.ENUM:
                w(f"p->{p.name} = {self.member_const(p, int(p.default))}; /* {self.cite(p.loc)} */")
            elif p.kind is Ty.BOOL:
                w(f"p->{p.name} = {'true' if p.default else 'false'}; /* {self.cite(p.loc)} */")
            else:
                w(f"p->{p.name} = {self.lit(p.default)}; /* {self.cite(p.loc)} */")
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
            w(f"case {self.param_const(p)}: /* {self.cite(p.loc)} */")
            out.ind += 1
            if p.kind is Ty.ENUM:
                w(f"if (!(value >= 0.0 && value <= {len(p.members) - 1}.0) || (double)(uint8_t)value != value) {{")
                w(f"    return {self.P}_ERANGE;")
                w("}")
                w(f"p->{p.name} = (uint8_t)value;")
            elif p.kind is Ty.BOOL:
                w(f"p->{p.name} = value != 0.0;")
            else:
                w(f"if (!(value >= {p.lo!r} && value <= {p.hi!r})) {{")
                w(f"    return {self.P}_ERANGE;")
                w("}")
                w(f"p->{p.name} = ({self.real})value;" if self.f32 else f"p->{p.name} = value;")
            self._derive(out, p, tick_names, alpha_names)
            w(f"return {self.P}_OK;")
            out.ind -= 1
        w("default:")
        w(f"    return {self.P}_EUNKNOWN;")
        w("}")
        out.ind = 0
        w("}")
        w()
        return out.lines

    def _derive(self, out: _Out, p: ir.Param, ticks: set[str], alphas: set[str]) -> None:
        if p.name in ticks:
            out.w(f"p->{p.name}__ticks = {self.helper('ms_to_ticks')}((double)p->{p.name});")
        if p.name in alphas:
            cast = "(float)" if self.f32 else ""
            out.w(f"p->{p.name}__alpha = {cast}{self.helper('alpha')}((double)p->{p.name});")

    def _init_function(self) -> list[str]:
        spec, n = self.spec, self.n
        zero = self.lit(0.0)
        out = _Out()
        w = out.w
        w(f"void {n}_init({n}_state *s)")
        w("{")
        out.ind = 1
        for m in spec.machines:
            w(f"s->{m.name} = {self.state_const(m, m.initial)};")
            w(f"s->{m.name}__ticks = 0u;")
        for k, ty in enumerate(spec.prev_slots):
            w(f"s->prev__{k} = {'false' if ty is Ty.BOOL else zero};")
        for k in range(spec.lowpass_slots):
            w(f"s->lp__[{k}] = {zero};")
        for j in range(len(spec.ramped())):
            w(f"s->ramp__y[{j}] = {zero};")
            w(f"s->ramp__start[{j}] = {zero};")
            w(f"s->ramp__target[{j}] = {zero};")
            w(f"s->ramp__k[{j}] = 0u;")
            w(f"s->ramp__n[{j}] = 0u;")
        w("s->started__ = false;")
        out.ind = 0
        w("}")
        w()
        return out.lines

    # ------------------------------------------------------------- the step

    def _step(self) -> list[str]:
        spec, n = self.spec, self.n
        out = _Out()
        w = out.w
        out.ind = 1
        self.locals = []
        self.inline = _plan_inlining(spec)
        w("const bool first = !s->started__;")
        self.locals.append("first")
        w("/* inputs: fresh (age within the deadline), finite and within range */")
        for i in spec.inputs:
            self._valid(out, i)
        plan = signal_stateful(spec)
        w("/* signals, in declared order */")
        for sig in spec.signals:
            for node in plan[sig.name]:
                self._stateful(out, node)
            if f"sig__{sig.name}" in self.inline:
                w(f"/* signal {sig.name}, {self.cite(sig.loc)}: gs_sig_{sig.name}(), evaluated where machine {self.inline['sig__' + sig.name]} needs it */")
                continue
            w(f"const {self.ctype(sig.ty)} sig__{sig.name} = {self.expr(sig.expr)}; /* {self.cite(sig.loc)} */")
            self.locals.append(f"sig__{sig.name}")
        for m in spec.machines:
            self._machine(out, m)
        w("/* outputs, from the post-transition states */")
        for o in spec.outputs:
            self._output(out, o)
        w("s->started__ = true;")
        body = out.lines
        inv = self._invariants()
        unused = self._unused(body, inv)
        head = [
            f"void {n}_step({n}_state *s, const {n}_params *p, const {n}_inputs *in, {n}_outputs *out)",
            "{",
        ]
        tail = []
        if unused:
            tail.append("    /* computed for the spec's semantics (or its invariants) but not read by the step */")
            tail += [f"    (void){name};" for name in unused]
        return head + body + inv + tail + ["}"]

    def _unused(self, body: list[str], inv: list[str]) -> list[str]:
        """Locals the step never reads (outside the invariant monitor), for `(void)` lines."""
        text = "\n".join(body)
        out = []
        for name in self.locals:
            n = re.escape(name)
            uses = len(re.findall(rf"\b{n}\b", text))
            writes = len(re.findall(rf"\b{n}\s*=(?!=)", text))  # definitions and assignments
            bare = len(re.findall(rf"^\s*[a-z0-9_]+ {n};", text, flags=re.M))  # declared, assigned below
            if uses - writes - bare <= 0:
                out.append(name)
        for arg in ("p", "in"):
            if not re.search(rf"\b{arg}->", text + "\n".join(inv)):
                out.append(arg)
        return out

    def _valid_cond(self, i: ir.Input) -> str:
        age = f"in->{i.name}_age_ms <= {self.fresh_limit(i)}"
        if i.kind is Ty.BOOL:
            return age
        lo, hi = self.lit(i.lo or 0.0), self.lit(i.hi or 0.0)
        if i.size is None:
            return f"{age} && in->{i.name} >= {lo} && in->{i.name} <= {hi}"
        return f"{age} && {self.helper('all_in')}(in->{i.name}, {i.size}u, {lo}, {hi})"

    def _valid(self, out: _Out, i: ir.Input) -> None:
        if f"ok__{i.name}" in self.inline:
            return
        out.w(f"const bool ok__{i.name} = {self._valid_cond(i)}; /* {self.cite(i.loc)} */")
        self.locals.append(f"ok__{i.name}")

    def _stateful(self, out: _Out, node: ir.Expr) -> None:
        w = out.w
        if isinstance(node, ir.Prev):
            k, ty = node.slot, self.ctype(node.ty)
            w(f"const {ty} px__{k} = {self.expr(node.arg)}; /* prev(), {self.cite(node.loc)} */")
            w(f"const {ty} prev__{k} = first ? px__{k} : s->prev__{k};")
            w(f"s->prev__{k} = px__{k};")
            self.locals.append(f"prev__{k}")
        elif isinstance(node, ir.LowPass):
            k, R = node.slot, self.real
            tau = node.alpha.tau
            alpha = f"p->{tau.param.name}__alpha" if tau.param else self.lit(lowpass_alpha(tau.ms or 0.0, self.spec.rate_hz))
            zero = self.lit(0.0)
            w(f"const {R} lx__{k} = {self.expr(node.arg)}; /* lowpass(), {self.cite(node.loc)} */")
            w(f"const {R} ly__{k} = s->lp__[{k}];")
            w(f"const {R} lp__{k} = (first || !((ly__{k} - ly__{k}) == {zero})) ? lx__{k} : ly__{k} + {alpha} * (lx__{k} - ly__{k});")
            w(f"s->lp__[{k}] = lp__{k};")
            self.locals.append(f"lp__{k}")

    def _fallback(self, m: ir.Machine) -> int:
        """Where a corrupted state value goes: the machine's fault state, else its initial one."""
        for st in m.states:
            if st.name == "fault":
                return st.index
        return m.initial

    def _machine(self, out: _Out, m: ir.Machine) -> None:
        w = out.w
        w(f"/* machine {m.name}, {self.cite(m.loc)} */")
        w(f"uint8_t st__{m.name} = s->{m.name};")
        self.locals.append(f"st__{m.name}")
        w("{")
        out.ind += 1
        w(f"uint32_t t = s->{m.name}__ticks;")
        w("if (t < UINT32_MAX) {")
        w("    t++;")
        w("}")
        w(f"switch (st__{m.name}) {{")
        for st in m.states:
            w(f"case {self.state_const(m, st.index)}:")
            out.ind += 1
            for j, t in enumerate(m.outgoing(st.index)):
                cond = self.expr(t.guard)
                wait = self.duration(t.after) if t.after is not None else "0u"
                if wait != "0u":  # (t >= 0u is always true, and compilers say so)
                    cond = f"t >= {wait} && {cond}"
                w(f"{'if' if j == 0 else '} else if'} ({_unparen(cond)}) {{")
                w(f"    /* -> {m.states[t.dst].name}, {self.cite(t.loc)}: {_comment(t.text)} */")
                w(f"    st__{m.name} = {self.state_const(m, t.dst)};")
                w("    t = 0u;")
            if m.outgoing(st.index):
                w("}")
            w("break;")
            out.ind -= 1
        fb = self._fallback(m)
        w(f"default: /* defensive: not a state of {m.name}; enter {m.states[fb].name} */")
        w(f"    st__{m.name} = {self.state_const(m, fb)};")
        w("    t = 0u;")
        w("    break;")
        w("}")
        w(f"s->{m.name} = st__{m.name};")
        w(f"s->{m.name}__ticks = t;")
        out.ind -= 1
        w("}")
        self._state_outs(out, m)

    def _state_outs(self, out: _Out, m: ir.Machine) -> None:
        keys = list(m.out_units)
        if not keys:
            return
        w = out.w
        for key in keys:
            w(f"{self.real} so__{m.name}__{key};")
            self.locals.append(f"so__{m.name}__{key}")
        w(f"switch (st__{m.name}) {{ /* state outputs of {m.name} */")
        last = m.states[-1]
        for st in m.states:
            if st is last:
                w(f"default: /* {last.name}, and (unreachable) any other value: the switch above checked it */")
            else:
                w(f"case {self.state_const(m, st.index)}: /* {self.cite(st.loc)} */")
            for key in keys:
                w(f"    so__{m.name}__{key} = {self.expr(st.outs[key])};")
            w("    break;")
        w("}")

    def _output(self, out: _Out, o: ir.Output) -> None:
        w, R = out.w, self.real
        v = f"v__{o.name}"
        w(f"/* output {o.name}, {self.cite(o.loc)} */")
        w(f"{'const ' if o.ramp is None else ''}{R} {v} = {self.expr(o.expr)};")
        if o.ramp is not None:
            self._ramp(out, o, v)
        lo, hi, safe, zero = self.lit(o.lo), self.lit(o.hi), self.lit(o.safe), self.lit(0.0)
        w(f"/* not finite: the safe value; else saturated to [{o.lo:g}, {o.hi:g}] */")
        w(f"const {R} o__{o.name} = !(({v} - {v}) == {zero}) ? {safe} : ({v} < {lo} ? {lo} : ({v} > {hi} ? {hi} : {v}));")
        w(f"out->{o.name} = o__{o.name};")
        self.locals.append(f"o__{o.name}")

    def _ramp(self, out: _Out, o: ir.Output, v: str) -> None:
        w = out.w
        r, j = o.ramp, o.ramp_slot
        assert r is not None
        y, start, target, k, n = (f"s->ramp__{f}[{j}]" for f in ("y", "start", "target", "k", "n"))
        w(f"/* ramp, {self.cite(r.loc)}: a new target starts from the current value */")
        w("if (first) {")
        w(f"    {y} = {v};")
        w(f"    {start} = {v};")
        w(f"    {target} = {v};")
        w(f"}} else if ({v} != {target}) {{")
        w(f"    {start} = {y};")
        w(f"    {target} = {v};")
        w(f"    {k} = 0u;")
        members = shape_members(r)
        none_idx = [i for i, sh in enumerate(members) if sh == "none"]
        dur = f"({v} > {start} ? {self.duration(r.on)} : {self.duration(r.off)})"
        if none_idx and len(members) == 1:
            w(f"    {n} = 0u;")
        elif none_idx:
            assert r.shape_param is not None
            w(f"    {n} = (p->{r.shape_param.name} == {self.member_const(r.shape_param, none_idx[0])}) ? 0u : {dur};")
        else:
            w(f"    {n} = {dur};")
        w("}")
        w(f"if ({k} < {n}) {{")
        w(f"    {k}++;")
        w("}")
        w(f"if ({k} >= {n}) {{")
        w(f"    {y} = {v};")
        w("} else {")
        out.ind += 1
        R = self.real
        w(f"const {R} x = ({R}){k} / ({R}){n};")
        w(f"{R} sh;")
        self._shape_select(out, r, members)
        w(f"{y} = {start} + ({v} - {start}) * sh;")
        out.ind -= 1
        w("}")
        w(f"{v} = {y};")

    def _shape_select(self, out: _Out, r: ir.Ramp, members: list[str]) -> None:
        w = out.w

        def call(shape: str) -> str:
            if shape == "none":  # reached only if the shape is switched to none mid-ramp: jump
                return self.lit(1.0)
            return "x" if shape == "linear" else f"{self.helper(shape if shape in _POLY_SHAPES else 'cosine')}(x)"

        if r.shape_param is None:
            if members[0] == "none":
                w("(void)x; /* shape none: n is always 0, so this branch never runs */")
            w(f"sh = {call(members[0])};")
            return
        w(f"switch (p->{r.shape_param.name}) {{")
        for idx, shape in enumerate(members):
            if shape in _POLY_SHAPES or shape == "none":
                w(f"case {self.member_const(r.shape_param, idx)}:")
                w(f"    sh = {call(shape)};")
                w("    break;")
        w("default: /* cosine (and, as in the reference model, any other selector value) */")
        w(f"    sh = {call('cosine')};")
        w("    break;")
        w("}")

    def _invariants(self) -> list[str]:
        spec = self.spec
        if not spec.invariants:
            return []
        out = _Out()
        w = out.w
        out.ind = 1
        words = (len(spec.invariants) + 31) // 32
        for k in range(words):
            w(f"out->violated__[{k}] = 0u;")
        w(f"#if {self.P}_CHECK_INVARIANTS")
        for k, inv in enumerate(spec.invariants):
            w(f"if (!{self.expr(inv.expr)}) {{")
            w(f"    /* {inv.name}, {self.cite(inv.loc)}: {_comment(inv.text)} */")
            w(f"    out->violated__[{k // 32}] |= UINT32_C(1) << {k % 32};")
            w("}")
        w("#endif")
        return out.lines


# ---------------------------------------------------------------- lazy evaluation of pure locals

_TOP = ("top", "", -1)  # evaluated on every tick, at the top level of the step
_Ctx = tuple[str, str, int]  # (switch kind, machine, state) or _TOP


def _pure_refs(e: ir.Expr) -> list[ir.Expr]:
    """Signal and valid() references of an expression, not looking inside prev() / lowpass()
    (their arguments are computed where the stateful slot is advanced)."""
    out: list[ir.Expr] = []
    stack = [e]
    while stack:
        node = stack.pop()
        if isinstance(node, (ir.SignalRef, ir.Valid)):
            out.append(node)
        elif not isinstance(node, (ir.Prev, ir.LowPass)):
            stack.extend(ir.children(node))
    return out


def _use_sites(spec: ir.Spec) -> list[tuple[ir.Expr, _Ctx]]:
    sites: list[tuple[ir.Expr, _Ctx]] = []
    for node in stateful_nodes_of(spec):
        sites.append((node.arg, _TOP))  # type: ignore[attr-defined]
    for m in spec.machines:
        for st in m.states:
            for t in m.outgoing(st.index):
                sites.append((t.guard, ("case", m.name, st.index)))
            for e in st.outs.values():
                sites.append((e, ("out", m.name, st.index)))
    sites += [(o.expr, _TOP) for o in spec.outputs]
    sites += [(inv.expr, _TOP) for inv in spec.invariants]
    return sites


def _plan_inlining(spec: ir.Spec) -> dict[str, str]:
    """Pure locals (signals, valid()) to write out at their uses instead of computing up front.

    A local qualifies when all its uses sit in different cases of one machine's state switch:
    then each tick evaluates it at most once, and only in the state that needs it (the foot
    sensors are not summed in the actuators-velocity framework). Inlining one local moves its
    own uses into its sites, so the plan is iterated to a fixed point.
    """
    sig_by_name = {f"sig__{s.name}": s for s in spec.signals}
    inline: dict[str, str] = {}  # local -> the machine whose switch evaluates it
    while True:
        uses: dict[str, list[_Ctx]] = {}
        for name, sig in sig_by_name.items():
            if name not in inline:
                _visit(sig.expr, _TOP, inline, uses)
        for e, ctx in _use_sites(spec):
            _visit(e, ctx, inline, uses)
        grow = {name: ctxs[0][1] for name, ctxs in uses.items() if name not in inline and _exclusive(ctxs)}
        if not grow:
            return inline
        inline.update(grow)


def _visit(e: ir.Expr, ctx: _Ctx, inline: dict[str, str], uses: dict[str, list[_Ctx]]) -> None:
    """Record where `e` reads each pure local, looking through the ones already inlined."""
    for ref in _pure_refs(e):
        if isinstance(ref, ir.SignalRef):
            name = f"sig__{ref.signal.name}"
            if name in inline:
                _visit(ref.signal.expr, ctx, inline, uses)
                continue
        else:
            assert isinstance(ref, ir.Valid)
            name = f"ok__{ref.input.name}"
        uses.setdefault(name, []).append(ctx)


def _exclusive(ctxs: list[_Ctx]) -> bool:
    return (bool(ctxs) and _TOP not in ctxs and len({c[:2] for c in ctxs}) == 1
            and len(set(ctxs)) == len(ctxs))


def stateful_nodes_of(spec: ir.Spec) -> list[ir.Expr]:
    plan = signal_stateful(spec)
    return [node for sig in spec.signals for node in plan[sig.name]]


def generate_c(spec: ir.Spec, rel_file: str) -> dict[str, str]:
    """`{"<name>.h": ..., "<name>.c": ...}` for `spec`; `rel_file` is the spec path cited in comments."""
    return _CEmitter(spec, rel_file).files()


def write_c(spec: ir.Spec, out_dir: str | Path, rel_file: str | None = None) -> list[Path]:
    """Write the spec's `.h` and `.c` into `out_dir` (created if missing); returns the paths.

    `rel_file` is how the comments cite the spec (default: the spec's file name), so that
    committed output carries no machine path.
    """
    cite = rel_file if rel_file is not None else Path(spec.file).name
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in generate_c(spec, cite).items():
        path = out / name
        path.write_text(text, encoding="utf-8")
        paths.append(path)
    return paths
