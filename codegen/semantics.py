"""The semantics every backend and the verifier share: tick rounding, low-pass coefficients, float
rounding, ramp-shape polynomials, constant naming, the stateful-node plan.

The arithmetic here is the single definition of how a duration in ms becomes a tick count and
how a time constant becomes a low-pass coefficient; the generated C mirrors it operation for
operation (in double precision) so that both agree bit for bit.
"""

from __future__ import annotations

import math
import struct

from . import ir


def ms_to_ticks(ms: float, rate_hz: float) -> int:
    """ceil(ms * rate / 1000) in double precision, saturated to uint32."""
    t = ms * rate_hz / 1000.0
    if not t > 0.0:
        return 0
    if t >= 4294967295.0:
        return 4294967295
    n = int(t)
    return n + 1 if float(n) < t else n


def lowpass_alpha(tau_ms: float, rate_hz: float) -> float:
    """dt / (tau + dt) in double precision; 1 (no filtering) for tau = 0."""
    dt_ms = 1000.0 / rate_hz
    return dt_ms / (tau_ms + dt_ms)


def round_real(value: float, real: str) -> float:
    """The value as the spec's real type holds it (float32 rounding, or unchanged)."""
    if real == "float32":
        return float(struct.unpack("<f", struct.pack("<f", value))[0])
    return float(value)


def real_repr(value: float, real: str) -> str:
    """Shortest decimal text that reads back as exactly this value of the real type.

    For float32 the text is checked to round to the same float32 when read as a double and
    then rounded (as `numpy.float32(text)` does) and when read directly (as C's `textf` does).
    """
    v = round_real(value, real)
    if math.isinf(v) or math.isnan(v):
        raise ValueError(f"non-finite constant {v}")
    if real == "float32":
        import numpy as np

        text = np.format_float_positional(np.float32(v), unique=True, trim="0")
        if len(text) > 12:
            text = np.format_float_scientific(np.float32(v), unique=True, trim="0")
        if round_real(float(text), real) != v:  # double rounding: fall back to the exact value
            text = repr(v)
    else:
        text = repr(v)
    if "." not in text and "e" not in text:
        text += ".0"
    return text


def const_name(value: float) -> str:
    """A readable identifier for a numeric literal: 0.5 -> C_0_5, -1 -> C_M1."""
    text = repr(float(value)).replace("-", "M").replace(".", "_").replace("+", "")
    text = text.replace("inf", "INF").replace("e", "E")
    if text.endswith("_0"):
        text = text[:-2]
    return "C_" + text


STATEFUL_NODES = (ir.Prev, ir.LowPass, ir.Held)


def slot_kind(node: ir.Expr) -> str:
    """'prev', 'lp' or 'held': which numbering a stateful node's slot belongs to."""
    if isinstance(node, ir.Prev):
        return "prev"
    if isinstance(node, ir.LowPass):
        return "lp"
    assert isinstance(node, ir.Held)
    return "held"


def signal_stateful(spec: ir.Spec) -> dict[str, list[ir.Expr]]:
    """For each signal, the prev(), lowpass() and held() nodes whose slots are first computed just
    before it.

    Each slot is computed once per tick, at its first use in signal order, even when that use
    sits in an untaken branch of an `if`: stateful calls advance every tick.
    """
    plan: dict[str, list[ir.Expr]] = {s.name: [] for s in spec.signals}
    seen: set[tuple[str, int]] = set()
    for sig in spec.signals:
        for node in ir.walk(sig.expr):
            if isinstance(node, STATEFUL_NODES):
                key = (slot_kind(node), node.slot)
                if key not in seen:
                    seen.add(key)
                    plan[sig.name].append(node)
    return plan


def stateful_nodes(spec: ir.Spec) -> list[ir.Expr]:
    """prev(), lowpass() and held() nodes in the order their slots are first computed in a tick."""
    return [node for nodes in signal_stateful(spec).values() for node in nodes]


def shape_members(ramp: ir.Ramp) -> list[str]:
    """The shape for each value of the ramp's selector (one entry for a literal shape)."""
    if ramp.shape_param is not None:
        return list(ramp.shape_param.members)
    assert ramp.shape is not None
    return [ramp.shape]


# Odd polynomial of sin(x) on [-pi/2, pi/2] (Taylor to x^11, |error| < 6e-8), evaluated in
# Horner form in x^2 so that C and Python round identically; used for the raised cosine
# (1 - cos(pi s)) / 2 = 1/2 + sin(pi (s - 1/2)) / 2 without a libm call.
SIN_COEFFS = (1.0, -1.0 / 6, 1.0 / 120, -1.0 / 5040, 1.0 / 362880, -1.0 / 39916800)
PI = 3.141592653589793


# ---------------------------------------------------------------- what a tick needs to compute


def _holds(e: ir.Expr) -> str | None:
    """A short name for what an expression holds, when it is a plain reference."""
    if isinstance(e, ir.SignalRef):
        return e.signal.name
    if isinstance(e, ir.InputElem):
        return e.input.name if e.elem is None else f"{e.input.name}_{e.elem}"
    if isinstance(e, ir.ParamRef):
        return e.param.name
    return None


def slot_names(spec: ir.Spec) -> tuple[list[str], list[str]]:
    """Readable names of the prev() and lowpass() slots, from what they hold.

    `prev(hv_r)` is `prev_hv_r`, `prev(prev(hv_l))` is `prev2_hv_l`, a signal that is a low-pass
    filter names its slot (`lp_hv_l`); anything else is named after the signal it sits in.
    Every name is unique, also against the machines and ramps kept beside them (a clash takes
    the slot number as a suffix).
    """
    prev, lp, _ = all_slot_names(spec)
    return prev, lp


def held_slot_names(spec: ir.Spec) -> list[str]:
    """Readable names of the held() slots: `held_<signal>` for a signal that is one held() call
    or whose condition is a plain reference (`held_<name>`), else after the signal it sits in;
    unique among all slot names as in `slot_names`."""
    return all_slot_names(spec)[2]


def all_slot_names(spec: ir.Spec) -> tuple[list[str], list[str], list[str]]:
    """The names of the prev(), lowpass() and held() slots (see `slot_names`)."""
    prev: dict[int, str] = {}
    lp: dict[int, str] = {}
    held: dict[int, str] = {}
    # the other fields of a backend's state: machines, their tick counters, ramps
    used: set[str] = {m.name for m in spec.machines} | {f"{m.name}__ticks" for m in spec.machines}
    used |= {f"ramp_{o.name}" for o in spec.outputs}

    def unique(name: str, slot: int) -> str:
        if name in used:
            name = f"{name}_{slot}"
        used.add(name)
        return name

    for sig in spec.signals:
        for node in ir.walk(sig.expr):  # post-order: an inner prev() is named before an outer one
            if isinstance(node, ir.Prev) and node.slot not in prev:
                base = _holds(node.arg)
                if isinstance(node.arg, ir.Prev) and node.arg.slot in prev:
                    inner = prev[node.arg.slot]
                    head, _, rest = inner.partition("_")
                    depth = int(head[4:] or "1") + 1
                    name = f"prev{depth}_{rest}"
                else:
                    name = f"prev_{base or sig.name}"
                prev[node.slot] = unique(name, node.slot)
            elif isinstance(node, ir.LowPass) and node.slot not in lp:
                base = sig.name if node is sig.expr else (_holds(node.arg) or sig.name)
                lp[node.slot] = unique(f"lp_{base}", node.slot)
            elif isinstance(node, ir.Held) and node.slot not in held:
                base = sig.name if node is sig.expr else (_holds(node.arg) or sig.name)
                held[node.slot] = unique(f"held_{base}", node.slot)
    prev_names = [prev.get(k, f"prev_{k}") for k in range(len(spec.prev_slots))]
    lp_names = [lp.get(k, f"lp_{k}") for k in range(spec.lowpass_slots)]
    held_names = [held.get(k, f"held_{k}") for k in range(spec.held_slots)]
    return prev_names, lp_names, held_names


def _root_exprs(spec: ir.Spec) -> list[ir.Expr]:
    roots: list[ir.Expr] = []
    for m in spec.machines:
        roots += [t.guard for t in m.transitions]
        roots += [e for st in m.states for e in st.outs.values()]
    roots += [o.expr for o in spec.outputs]
    roots += [inv.expr for inv in spec.invariants]
    return roots


def live_signals(spec: ir.Spec) -> set[str]:
    """Signals whose value a guard, a state output, an output or an invariant reads (directly or
    through other signals). The rest need not be computed: their prev(), lowpass() and held()
    slots are advanced only if a live expression reads them too."""
    by_name = {s.name: s for s in spec.signals}
    live: set[str] = set()
    todo = list(_root_exprs(spec))
    while todo:
        for node in ir.walk(todo.pop()):
            if isinstance(node, ir.SignalRef) and node.signal.name not in live:
                live.add(node.signal.name)
                todo.append(by_name[node.signal.name].expr)
    return live


def live_slots(spec: ir.Spec) -> tuple[set[int], set[int]]:
    """The prev() and lowpass() slots some live expression reads."""
    slots = live_slots_by_kind(spec)
    return slots["prev"], slots["lp"]


def live_held(spec: ir.Spec) -> set[int]:
    """The held() slots some live expression reads."""
    return live_slots_by_kind(spec)["held"]


def live_slots_by_kind(spec: ir.Spec) -> dict[str, set[int]]:
    """The slots some live expression reads, by `slot_kind`."""
    live = live_signals(spec)
    slots: dict[str, set[int]] = {"prev": set(), "lp": set(), "held": set()}
    exprs = _root_exprs(spec) + [s.expr for s in spec.signals if s.name in live]
    for e in exprs:
        for node in ir.walk(e):
            if isinstance(node, STATEFUL_NODES):
                slots[slot_kind(node)].add(node.slot)
    return slots


def timed(m: ir.Machine) -> bool:
    """Whether any transition of the machine waits (`after`): only then is its tick counter read."""
    return any(t.after is not None for t in m.transitions)
