"""C identifiers of a spec: constants, state slots, and the refusals that keep them distinct.

Spec names are already identifiers that are no C or Python keyword (the frontend checks that);
here the C backend refuses what only it can see: two spec names that become one C name, and a
spec name that would shadow a header the generated code includes or a module it imports.
"""

from __future__ import annotations

from ... import ir
from ...errors import Loc, SpecError
from ...semantics import all_slot_names
from ..reserved import check_spec_name

# Identifiers of C99 and its headers that a spec name may not take where it becomes a C name.
C_RESERVED = frozenset({
    "bool", "true", "false", "NULL", "int8_t", "int16_t", "int32_t", "int64_t", "uint8_t", "uint16_t", "uint32_t",
    "uint64_t", "size_t", "_Bool", "_Complex", "_Imaginary", "inline", "restrict",
})


def comment(text: str) -> str:
    """Text made safe inside a C block comment, on one line."""
    return " ".join(text.replace("*/", "* /").replace("/*", "/ *").split())


class Names:
    """The C names of one spec's entities."""

    def __init__(self, spec: ir.Spec) -> None:
        self.spec = spec
        self.n = spec.name
        self.P = spec.name.upper()
        self.prev, self.lp, self.held = all_slot_names(spec)

    def state_const(self, m: ir.Machine, index: int) -> str:
        return f"{self.P}_{m.name.upper()}_{m.states[index].name.upper()}"

    def member_const(self, p: ir.Param, index: int) -> str:
        return f"{self.P}_{p.name.upper()}_{p.members[index].upper()}"

    def param_const(self, p: ir.Param) -> str:
        return f"{self.P}_PARAM_{p.name.upper()}"

    def ramp_field(self, o: ir.Output) -> str:
        return f"ramp_{o.name}"

    def state_name_fn(self, m: ir.Machine) -> str:
        return f"{self.n}_{m.name}_state_name"

    def check(self) -> None:
        """Refuse specs whose names would make two C identifiers the same (`a`.`b_c` and `a_b`.`c`)."""
        check_spec_name(self.spec)
        spec = self.spec
        seen: dict[str, str] = {}

        def claim(ident: str, what: str, loc: Loc | None) -> None:
            if ident in seen and seen[ident] != what:
                raise SpecError(loc, f"{what} and {seen[ident]} both become the C name {ident}: rename one")
            seen[ident] = what

        for word in ("H", "GENERATOR_FORMAT", "SPEC_HASH", "SPEC_HASH32", "RATE_HZ", "N_INPUTS", "N_PARAMS",
                     "N_MACHINES", "N_OUTPUTS", "N_INVARIANTS", "CHECK_INVARIANTS", "OK", "EUNKNOWN", "ERANGE",
                     "ELOCKED", "PARAM_COUNT", "LIVE_PARAM"):
            claim(f"{self.P}_{word}", "a generated macro", None)
        for word in ("inputs", "params", "state", "outputs", "real", "param_id", "ramp", "params_init", "set_param",
                     "init", "step"):
            claim(f"{self.n}_{word}", "a generated type or function", None)
        for p in spec.params:
            claim(self.param_const(p), f"parameter {p.name}", p.loc)
            for k, member in enumerate(p.members):
                claim(self.member_const(p, k), f"enum member {p.name}.{member}", p.loc)
        for m in spec.machines:
            claim(self.state_name_fn(m), f"machine {m.name}'s state-name function", m.loc)
            for st in m.states:
                claim(self.state_const(m, st.index), f"state {m.name}.{st.name}", st.loc)
        fields: dict[str, str] = {}
        for i in spec.inputs:
            for f in (i.name, f"{i.name}_age_ms"):
                if f in fields:
                    raise SpecError(i.loc, f"input field {f} is both {fields[f]} and input {i.name}'s")
                fields[f] = f"input {i.name}'s"
        for o in spec.ramped():  # `ramp_a_b` of output a_b, or a machine named so
            clash = next((m for m in spec.machines if m.name == self.ramp_field(o)), None)
            if clash is not None:
                raise SpecError(o.loc, f"the ramp of output {o.name} and machine {clash.name} both become the state "
                                f"field {clash.name}: rename one")
        named: list[tuple[str, Loc]] = [(e.name, e.loc) for e in spec.inputs] + [(e.name, e.loc) for e in spec.params]
        named += [(e.name, e.loc) for e in spec.machines] + [(e.name, e.loc) for e in spec.outputs]
        for name, loc in named:
            if name in C_RESERVED:
                raise SpecError(loc, f"'{name}' is a C name the generated code uses: rename it")
