"""The typed intermediate representation that every backend reads.

The frontend builds it from a spec file; the Python model, the C generator, the verifier and
the diagram writer only ever read it. Every node that a user wrote keeps its source location,
so that generated code and diagnostics can cite the spec line.

Expressions are fully resolved: names are bound to inputs, parameters, signals, states or
outputs, array sums are unrolled left to right, sugar such as `crosses_up` or `peak` is
expanded into `prev`, and each stateful call (`prev`, `lowpass`, `held`) owns a numbered slot.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

from .errors import Loc
from .units import Unit


class Ty(Enum):
    REAL = "real"
    BOOL = "bool"
    ENUM = "enum"


# ---------------------------------------------------------------- declarations


@dataclass(frozen=True)
class Input:
    name: str
    index: int
    kind: Ty  # REAL or BOOL
    size: int | None  # None for a scalar, else the array length
    unit: Unit
    lo: float | None
    hi: float | None
    fresh_ms: float
    doc: str
    loc: Loc

    @property
    def width(self) -> int:
        return self.size or 1


@dataclass(frozen=True)
class Param:
    name: str
    index: int
    kind: Ty  # REAL, BOOL or ENUM
    default: float  # enum: member index; bool: 0 or 1
    lo: float
    hi: float
    unit: Unit
    members: tuple[str, ...]  # enum members, else ()
    doc: str
    loc: Loc
    live: bool = False  # may change while torque is enabled (the others only while it is disabled)


@dataclass(frozen=True)
class Duration:
    """A time given in ms, either a literal or a real parameter, used as a tick count."""

    ms: float | None  # literal value
    param: Param | None
    loc: Loc

    @property
    def key(self) -> str:
        return self.param.name if self.param else f"{self.ms:g}ms"


@dataclass(frozen=True)
class Alpha:
    """A first-order low-pass coefficient dt/(tau+dt) for a time constant in ms."""

    tau: Duration


# ---------------------------------------------------------------- expressions


@dataclass(frozen=True)
class Expr:
    ty: Ty
    loc: Loc = field(compare=False)  # structurally equal expressions share prev() slots


@dataclass(frozen=True)
class Const(Expr):
    value: float  # bools as 0/1


@dataclass(frozen=True)
class InputElem(Expr):
    input: Input
    elem: int | None  # None for a scalar input


@dataclass(frozen=True)
class ParamRef(Expr):
    param: Param


@dataclass(frozen=True)
class EnumIs(Expr):
    """`param == member` for an enum parameter (BOOL)."""

    param: Param
    member: int


@dataclass(frozen=True)
class SignalRef(Expr):
    signal: Signal


@dataclass(frozen=True)
class InState(Expr):
    machine: Machine
    state: int


@dataclass(frozen=True)
class StateOut(Expr):
    """The value of a per-state output key of a machine in its current state."""

    machine: Machine
    key: str


@dataclass(frozen=True)
class OutputRef(Expr):
    output: Output


@dataclass(frozen=True)
class Settled(Expr):
    """True when the ramp of a ramped output has reached its target."""

    output: Output


@dataclass(frozen=True)
class Valid(Expr):
    """The input is fresh, finite and within its declared range this tick."""

    input: Input


@dataclass(frozen=True)
class Unary(Expr):
    op: str  # 'neg', 'not', 'abs'
    arg: Expr


@dataclass(frozen=True)
class Binary(Expr):
    op: str  # '+', '-', '*', '/', 'min', 'max', 'and', 'or', '<', '<=', '>', '>=', '==', '!='
    left: Expr
    right: Expr


@dataclass(frozen=True)
class Cond(Expr):
    cond: Expr
    then: Expr
    other: Expr


@dataclass(frozen=True)
class Clamp(Expr):
    arg: Expr
    lo: Expr
    hi: Expr


@dataclass(frozen=True)
class Prev(Expr):
    """The argument's value in the previous tick; in the first tick, its current value."""

    slot: int
    arg: Expr


@dataclass(frozen=True)
class LowPass(Expr):
    """y += alpha * (x - y); y starts at x, and restarts at x after a non-finite value."""

    slot: int
    arg: Expr
    alpha: Alpha


@dataclass(frozen=True)
class Held(Expr):
    """Whether the condition `arg` has been true for longer than `duration`: a counter c of the
    consecutive ticks on which it is true, ending with this one (0 after a false tick, saturating
    at 2^32 - 1), and the value `c > ticks(duration)`. The slot stands for (arg, duration key), so
    the duration's location takes no part in equality."""

    slot: int
    arg: Expr
    duration: Duration = field(compare=False)


# ---------------------------------------------------------------- structure


@dataclass(eq=False)
class Signal:
    name: str
    index: int
    ty: Ty
    unit: Unit
    expr: Expr
    doc: str
    loc: Loc


@dataclass(eq=False)
class State:
    name: str
    index: int
    outs: dict[str, Expr]
    min_ms: Duration | None
    doc: str
    loc: Loc


@dataclass(eq=False)
class Transition:
    src: int
    dst: int
    guard: Expr
    priority: int
    order: int  # declaration order, the tie-break between equal priorities
    after: Duration | None  # fires only once the machine has been this long in `src`
    text: str  # the guard as written, for comments and diagrams
    loc: Loc


@dataclass(eq=False)
class Machine:
    name: str
    index: int  # position in the step order
    states: list[State]
    initial: int
    transitions: list[Transition]
    out_units: dict[str, Unit]
    doc: str
    loc: Loc

    def outgoing(self, state: int) -> list[Transition]:
        """Transitions leaving `state`, in the order they are tried."""
        ts = [t for t in self.transitions if t.src == state]
        return sorted(ts, key=lambda t: (t.priority, t.order))

    def state_index(self, name: str) -> int:
        for s in self.states:
            if s.name == name:
                return s.index
        raise KeyError(name)


@dataclass(frozen=True)
class Ramp:
    """Ramped transitions of an output: a new target starts from the current value."""

    shape: str | None  # a literal shape name, or None when chosen by `shape_param`
    shape_param: Param | None
    on: Duration  # used when the new target is above the current value
    off: Duration  # used when it is below
    loc: Loc


@dataclass(eq=False)
class Output:
    name: str
    index: int
    expr: Expr
    unit: Unit
    lo: float
    hi: float
    safe: float  # value sent when the computed value is not finite
    ramp: Ramp | None
    ramp_slot: int  # index among ramped outputs, -1 when not ramped
    doc: str
    loc: Loc


@dataclass(frozen=True)
class Invariant:
    name: str
    expr: Expr
    text: str
    loc: Loc


@dataclass(frozen=True)
class SourceGroup:
    """Redundant detection sources (`safety.sources`): each alternative is a set of inputs
    that can carry the same decision; the spec stays safe while one alternative is valid."""

    name: str
    alternatives: tuple[tuple[Input, ...], ...]
    loc: Loc


@dataclass
class Spec:
    name: str
    file: str
    source_hash: str  # sha256 hex of the spec text plus any parameter overrides
    rate_hz: float
    real: str  # 'float32' or 'float64'
    inputs: list[Input]
    params: list[Param]
    signals: list[Signal]
    machines: list[Machine]  # in step order
    outputs: list[Output]
    invariants: list[Invariant]
    prev_slots: list[Ty]  # type of each prev() slot
    lowpass_slots: int
    held_slots: int = 0  # counters of held() slots
    doc: str = ""
    fault_bound_ms: float | None = None
    max_rate: dict[str, float] = field(default_factory=dict)  # output -> max |d/dt| per s
    # output -> the configurations its max_rate holds in (a bool over enum and bool parameters)
    max_rate_when: dict[str, Expr] = field(default_factory=dict)
    sources: tuple[SourceGroup, ...] = ()
    name_loc: Loc | None = field(default=None, compare=False)  # where `name:` is written

    def __repr__(self) -> str:  # short: test tools print examples that hold a Spec
        return f"Spec({self.name!r}, {self.file!r}, {self.real}, {self.rate_hz:g} Hz)"

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz

    def durations(self) -> list[Duration]:
        """Every distinct tick-count quantity, in first-use order (for derived parameters)."""
        seen: dict[str, Duration] = {}
        for m in self.machines:
            for s in m.states:
                if s.min_ms:
                    seen.setdefault(s.min_ms.key, s.min_ms)
            for t in m.transitions:
                if t.after:
                    seen.setdefault(t.after.key, t.after)
        for o in self.outputs:
            if o.ramp:
                seen.setdefault(o.ramp.on.key, o.ramp.on)
                seen.setdefault(o.ramp.off.key, o.ramp.off)
        for e in walk_all(self):
            if isinstance(e, Held):
                seen.setdefault(e.duration.key, e.duration)
        return list(seen.values())

    def alphas(self) -> list[Alpha]:
        seen: dict[str, Alpha] = {}
        for e in walk_all(self):
            if isinstance(e, LowPass):
                seen.setdefault(e.alpha.tau.key, e.alpha)
        return list(seen.values())

    def ramped(self) -> list[Output]:
        return [o for o in self.outputs if o.ramp]


def children(e: Expr) -> tuple[Expr, ...]:
    if isinstance(e, (Unary, Prev, LowPass, Held)):
        return (e.arg,)
    if isinstance(e, Binary):
        return (e.left, e.right)
    if isinstance(e, Cond):
        return (e.cond, e.then, e.other)
    if isinstance(e, Clamp):
        return (e.arg, e.lo, e.hi)
    return ()


def walk(e: Expr) -> list[Expr]:
    """Post-order list of the nodes of an expression."""
    out: list[Expr] = []
    stack: list[tuple[Expr, bool]] = [(e, False)]
    while stack:
        node, done = stack.pop()
        if done:
            out.append(node)
            continue
        stack.append((node, True))
        for c in reversed(children(node)):
            stack.append((c, False))
    return out


def walk_all(spec: Spec) -> list[Expr]:
    out: list[Expr] = []
    for s in spec.signals:
        out += walk(s.expr)
    for m in spec.machines:
        for st in m.states:
            for e in st.outs.values():
                out += walk(e)
        for t in m.transitions:
            out += walk(t.guard)
    for o in spec.outputs:
        out += walk(o.expr)
    for inv in spec.invariants:
        out += walk(inv.expr)
    return out


SHAPES = ("none", "linear", "smoothstep", "minjerk", "cosine")
