"""The generated header: build guards, the format lock, enums, the four structs and the API."""

from __future__ import annotations

from dataclasses import dataclass

from ... import GENERATOR_FORMAT, ir
from ...ir import Ty
from ...semantics import live_held, live_slots, timed
from ...units import fmt
from .layout import Out
from .names import Names, comment

_SIZE = {"double": 8, "float": 4, "uint32_t": 4, "uint8_t": 1, "bool": 1}


@dataclass(frozen=True)
class Field:
    ctype: str
    name: str
    count: int | None  # array length, None for a scalar
    note: str
    layout: tuple[int, int] | None = None  # (size, alignment) of a struct type

    @property
    def size(self) -> int:
        return (self.layout[0] if self.layout else _SIZE[self.ctype]) * (self.count or 1)

    @property
    def align(self) -> int:
        return self.layout[1] if self.layout else _SIZE[self.ctype]

    def decl(self) -> str:
        arr = f"[{self.count}]" if self.count is not None else ""
        return f"{self.ctype} {self.name}{arr};" + (f" /* {self.note} */" if self.note else "")


def packed(fields: list[Field]) -> list[Field]:
    """Fields in decreasing alignment (stable): no padding between them on any usual ABI."""
    return sorted(fields, key=lambda f: -f.align)


def build_guards(P: str) -> list[str]:
    """Refuse, where the preprocessor can tell, the builds that break the generated numerics."""
    return [
        "/* The step needs IEEE semantics as written: -ffast-math and -ffinite-math-only let the compiler assume",
        " * no NaN, so a NaN sensor value would pass its range check and reach the torque; GNU C mode",
        " * (gcc -std=gnu99, the default) fuses a*b+c into FMA and the output differs from the reference model's.",
        " * Build with -std=c99 -ffp-contract=off (docs/semantics.md). */",
        "#if defined(__FAST_MATH__)",
        f'#error "{P}: built with -ffast-math; the step needs NaN checks and exact rounding"',
        "#endif",
        "#if defined(__FINITE_MATH_ONLY__) && __FINITE_MATH_ONLY__",
        f'#error "{P}: built with -ffinite-math-only; the step needs its NaN checks"',
        "#endif",
        "#if defined(__GNUC__) && !defined(__clang__) && !defined(__STRICT_ANSI__)",
        f'#error "{P}: gcc in GNU C mode contracts into FMA; build with -std=c99 -ffp-contract=off"',
        "#endif",
    ]


class Header:
    def __init__(self, spec: ir.Spec, names: Names, cite: str, lit: object) -> None:
        self.spec = spec
        self.names = names
        self.file = cite
        self.real = "float" if spec.real == "float32" else "double"
        self.live_prev, self.live_lp = live_slots(spec)
        self.live_held = live_held(spec)

    def cite(self, loc: object) -> str:
        return f"{self.file}:{getattr(loc, 'line', 0)}"

    # ------------------------------------------------------------- struct contents

    def input_fields(self) -> list[Field]:
        fields: list[Field] = []
        for i in self.spec.inputs:
            rng = f", [{i.lo:g}, {i.hi:g}]" if i.lo is not None and i.hi is not None else ""
            doc = f": {comment(i.doc)}" if i.doc else ""
            truth = "nonzero is true, " if i.kind is Ty.BOOL else ""
            ty = "uint8_t" if i.kind is Ty.BOOL else self.real
            note = f"{truth}{fmt(i.unit)}{rng}, fresh {i.fresh_ms:g} ms, {self.cite(i.loc)}{doc}"
            fields.append(Field(ty, i.name, i.size, note))
            fields.append(Field("uint32_t", f"{i.name}_age_ms", None, ""))
        if not fields:
            fields.append(Field("uint8_t", "unused__", None, "the spec has no inputs"))
        return packed(fields)

    def derived(self) -> tuple[list[ir.Param], list[ir.Param]]:
        ticks = [d.param for d in self.spec.durations() if d.param is not None]
        alphas = [a.tau.param for a in self.spec.alphas() if a.tau.param is not None]
        return ticks, alphas

    def param_fields(self) -> list[Field]:
        fields: list[Field] = []
        for p in self.spec.params:
            if p.kind is Ty.ENUM:
                fields.append(Field("uint8_t", p.name, None, f"enum {', '.join(p.members)}, {self.cite(p.loc)}"))
            elif p.kind is Ty.BOOL:
                fields.append(Field("bool", p.name, None, self.cite(p.loc)))
            else:
                fields.append(Field(self.real, p.name, None, f"[{p.lo:g}, {p.hi:g}], {self.cite(p.loc)}"))
        ticks, alphas = self.derived()
        for p in ticks:
            fields.append(Field("uint32_t", f"{p.name}__ticks", None, f"derived: ceil({p.name} * rate / 1000)"))
        for p in alphas:
            fields.append(Field(self.real, f"{p.name}__alpha", None,
                                f"derived: low-pass coefficient dt / ({p.name} + dt)"))
        if not fields:
            fields.append(Field("uint8_t", "unused__", None, "the spec has no parameters"))
        return packed(fields)

    def state_fields(self) -> list[Field]:
        spec, names = self.spec, self.names
        fields: list[Field] = []
        for m in spec.machines:
            fields.append(Field("uint8_t", m.name, None, f"state of machine {m.name} ({names.P}_{m.name.upper()}_*)"))
            if timed(m):
                fields.append(Field("uint32_t", f"{m.name}__ticks", None, "ticks since it entered that state, saturating"))
        for k, ty in enumerate(spec.prev_slots):
            if k in self.live_prev:
                fields.append(Field("bool" if ty is Ty.BOOL else self.real, names.prev[k], None, "last tick's value"))
        for k in range(spec.lowpass_slots):
            if k in self.live_lp:
                fields.append(Field(self.real, names.lp[k], None, "low-pass filter output"))
        for k in range(spec.held_slots):
            if k in self.live_held:
                fields.append(Field("uint32_t", names.held[k], None, "ticks its held() condition has been true in a row"))
        for o in spec.ramped():
            r = _SIZE[self.real]
            fields.append(Field(f"{names.n}_ramp", names.ramp_field(o), None, f"ramp of output {o.name}", (3 * r + 8, r)))
        fields.append(Field("bool", "started__", None, "false until the first tick"))
        return packed(fields)

    def output_fields(self) -> list[Field]:
        fields: list[Field] = []
        for o in self.spec.outputs:
            doc = f": {comment(o.doc)}" if o.doc else ""
            fields.append(Field(self.real, o.name, None, f"[{o.lo:g}, {o.hi:g}], safe {o.safe:g}, {self.cite(o.loc)}{doc}"))
        if self.spec.invariants:
            words = (len(self.spec.invariants) + 31) // 32
            fields.append(Field("uint32_t", "violated__", words, "bit k: invariant k does not hold after this tick"))
        return packed(fields)

    def structs(self) -> dict[str, list[Field]]:
        n = self.names.n
        return {f"{n}_inputs": self.input_fields(), f"{n}_params": self.param_fields(),
                f"{n}_state": self.state_fields(), f"{n}_outputs": self.output_fields()}

    # ------------------------------------------------------------- text

    def text(self, banner: list[str]) -> str:
        spec, names, n, R = self.spec, self.names, self.names.n, self.real
        P = names.P
        out = Out()
        w = out.w
        out.lines += banner
        w(f"#ifndef {P}_H")
        w(f"#define {P}_H")
        w()
        w("#include <stdbool.h>")
        w("#include <stdint.h>")
        w()
        out.lines += build_guards(P)
        w()
        w("/* Generator and runtime are locked by format: gaitspec_runtime.h checks GAITSPEC_GENERATED_FORMAT,")
        w(" * and this header checks GAITSPEC_RUNTIME_FORMAT when the runtime header came first. */")
        w(f"#define {P}_GENERATOR_FORMAT {GENERATOR_FORMAT}")
        w(f"#define GAITSPEC_GENERATED_FORMAT {GENERATOR_FORMAT}")
        w(f"#if defined(GAITSPEC_RUNTIME_FORMAT) && (GAITSPEC_RUNTIME_FORMAT != {P}_GENERATOR_FORMAT)")
        w(f'#error "{n}.h: generated for another gaitspec format than this runtime; regenerate it"')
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
        w(f"#define {P}_ELOCKED (-3) /* not `live` and torque enabled: refused by the runtime, never the setter */")
        self._enums(out)
        if spec.ramped():
            w("/* A ramped output: a new target starts from the current value and is reached in n ticks. */")
            w("typedef struct {")
            w(f"    {R} y; /* ramped value */")
            w(f"    {R} start; /* value when the current target was set */")
            w(f"    {R} target;")
            w("    uint32_t k; /* ticks into the ramp */")
            w("    uint32_t n; /* ramp length in ticks (0: instant) */")
            w(f"}} {n}_ramp;")
            w()
        docs = {
            f"{n}_inputs": ["/* Sampled once a tick. An input is valid when its age is within fresh_ms and its value is",
                            " * finite and within range; `<input>_age_ms` is how old the sample is (UINT32_MAX: none).",
                            " * A bool input is a uint8_t: any nonzero byte is true, so no byte a runtime writes is",
                            " * undefined behaviour. */"],
            f"{n}_params": ["/* Parameters, set with the setter so that derived fields stay consistent. */"],
            f"{n}_state": ["/* Everything kept between ticks. */"],
            f"{n}_outputs": ["/* Computed each tick from the post-transition states; always finite and within range. */"],
        }
        for name, fields in self.structs().items():
            out.lines += docs[name]
            w("typedef struct {")
            for f in fields:
                w(f"    {f.decl()}")
            w(f"}} {name};")
            w()
        w("/* Fill `p` with the spec's defaults (and their derived tick counts and coefficients). */")
        w(f"void {n}_params_init({n}_params *p);")
        w()
        w("/* Set one parameter (an enum by member index, a bool as value != 0) and refresh what is")
        w(f" * derived from it. Returns {P}_OK, or {P}_ERANGE / {P}_EUNKNOWN and leaves `p` unchanged.")
        w(" * Call it between steps, never concurrently with a step that reads the same `p`. */")
        w(f"int {n}_set_param({n}_params *p, {n}_param_id id, double value);")
        w()
        w(f"/* {n}_set_param for a float value, without double arithmetic where the rate allows it (a")
        w(" * single-precision FPU then needs no soft-double helpers): for every float v, the same result code")
        w(f" * and the same bytes in `p` as {n}_set_param(p, id, (double)v). Same calling rules. */")
        w(f"int {n}_set_param_f({n}_params *p, {n}_param_id id, float value);")
        w()
        w("/* Put every machine in its initial state; the next step is the first tick. */")
        w(f"void {n}_init({n}_state *s);")
        w()
        w("/* One tick: inputs are sampled, signals computed, each machine takes at most one transition")
        w(" * (in step order), then outputs are computed from the post-transition states.")
        w(" * Reentrant: it touches only its arguments, which must not overlap. */")
        w(f"void {n}_step({n}_state *s, const {n}_params *p, const {n}_inputs *in, {n}_outputs *out);")
        for m in spec.machines:
            w()
            w(f"/* The name of a state of machine {m.name} (\"?\" for a value that is none). Reentrant. */")
            w(f"const char *{names.state_name_fn(m)}(uint8_t state);")
        w()
        w(f"#endif /* {P}_H */")
        return out.text()

    def _enums(self, out: Out) -> None:
        w, names = out.w, self.names
        for p in self.spec.params:
            if p.kind is Ty.ENUM:
                w()
                w(f"/* parameter {p.name}, {self.cite(p.loc)} */")
                w("enum {")
                for k in range(len(p.members)):
                    w(f"    {names.member_const(p, k)} = {k}{',' if k + 1 < len(p.members) else ''}")
                w("};")
        for m in self.spec.machines:
            w()
            w(f"/* states of machine {m.name}, {self.cite(m.loc)}; held in a uint8_t */")
            w("enum {")
            for st in m.states:
                w(f"    {names.state_const(m, st.index)} = {st.index}{',' if st.index + 1 < len(m.states) else ''}")
            w("};")
        w()
        w("typedef enum {")
        for p in self.spec.params:
            w(f"    {names.param_const(p)} = {p.index},")
        w(f"    {names.P}_PARAM_COUNT = {len(self.spec.params)}")
        w(f"}} {names.n}_param_id;")
        w()
        live = [f"(unsigned)(id) == (unsigned){names.param_const(p)}" for p in self.spec.params if p.live]
        w("/* Whether parameter `id` may change while torque is enabled (`live: true` in the spec). The others")
        w(f" * change only while it is disabled; a runtime refuses them while enabled with {names.P}_ELOCKED. */")
        w(f"#define {names.P}_LIVE_PARAM(id) ({' || '.join(live) if live else '(void)(id), 0'})")
        w()
