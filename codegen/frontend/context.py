"""What the passes share: the declarations checked so far, the names whose declaration
failed (poisoned, so that their uses stay silent), the scope of an expression, the slots of
stateful calls and the collected errors."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from .. import ir
from ..errors import Loc, SpecError
from ..ir import Ty
from ..yamlsrc import Map, Node, Scalar
from .limits import LIMITS, Limits
from .nodes import ident, want_map

ALL = math.inf  # a scope that sees every declaration of a section


class Poisoned(Exception):
    """A use of a name whose declaration already failed: its error is reported, this is not
    (rustc's ErrorGuaranteed, clang's invalid declarations)."""


@dataclass
class Scope:
    """What an expression may refer to, by where it appears."""

    where: str  # 'signal', 'guard', 'stateout', 'output', 'invariant'
    signals: float  # signals declared before this position (by declaration index) are visible
    outputs: float  # likewise for outputs (output and invariant scopes)
    machine: str | None = None  # the machine whose guard or state output this is
    stateful: bool = False  # prev/lowpass/held allowed


@dataclass
class Context:
    text: str
    file: str
    real: str = "float32"
    limits: Limits = LIMITS
    inputs: dict[str, ir.Input] = field(default_factory=dict)
    params: dict[str, ir.Param] = field(default_factory=dict)
    signals: dict[str, ir.Signal] = field(default_factory=dict)
    machines: dict[str, ir.Machine] = field(default_factory=dict)
    outputs: dict[str, ir.Output] = field(default_factory=dict)
    # signal and output names in declaration order: name -> (section, declaration index)
    declared: dict[str, tuple[str, int]] = field(default_factory=dict)
    poisoned: set[str] = field(default_factory=set)  # declarations that failed
    inputs_failed: bool = False  # some input declaration failed: `inputs_valid` is not known
    incomplete: set[str] = field(default_factory=set)  # machines whose body (keys, guards) failed
    deps: dict[str, set[str]] = field(default_factory=dict)  # machine -> machines its guards read
    prev_slots: dict[ir.Expr, int] = field(default_factory=dict)
    prev_types: list[Ty] = field(default_factory=list)
    lp_slots: dict[tuple[ir.Expr, str], int] = field(default_factory=dict)
    held_slots: dict[tuple[ir.Expr, str], int] = field(default_factory=dict)
    errors: list[SpecError] = field(default_factory=list)

    def attempt(self, name: str | None, fn: Callable[[], None]) -> bool:
        """Run one declaration's check; on failure record its error (if any) and poison `name`."""
        try:
            fn()
            return True
        except SpecError as exc:
            self.errors.append(exc)
        except Poisoned:
            pass
        if name is not None and not self.defined(name):  # a duplicate leaves the first one standing
            self.poisoned.add(name)
        return False

    def defined(self, name: str) -> bool:
        return any(name in t for t in (self.inputs, self.params, self.signals, self.machines, self.outputs))

    def unique(self, name: str, loc: Loc) -> None:
        for kind, table in (
            ("an input", self.inputs), ("a parameter", self.params), ("a signal", self.signals),
            ("a machine", self.machines), ("an output", self.outputs),
        ):
            if name in table:
                first = table[name].loc  # type: ignore[attr-defined]
                raise SpecError(loc, f"'{name}' is already defined as {kind} at line {first.line}")

    def collect(self, top: Map, key: str, fn: Callable[[str, Scalar, Node, int], None]) -> None:
        """Check each entry of section `key` on its own; a failed entry poisons its name."""
        node = top.get(key)
        if node is None:
            return
        try:
            section = want_map(node, key, top.loc)
        except SpecError as exc:
            self.errors.append(exc)
            return
        for i, (name, (k, v)) in enumerate(section.entries.items()):

            def one(name: str = name, k: Scalar = k, v: Node = v, i: int = i) -> None:
                ident(name, k.loc, key.rstrip("s"))
                self.unique(name, k.loc)
                fn(name, k, v, i)

            self.attempt(name, one)
