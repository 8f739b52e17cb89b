"""Machines: their states (first, so that any guard may name any machine's state), then the
per-state output keys and the transitions of each, then the step order their guards imply.

Each transition and each output key is checked on its own; one that fails marks its machine
incomplete, so that uses of a key whose definition failed stay silent."""

from __future__ import annotations

from .. import ir
from ..errors import Loc, SpecError
from ..units import DIMENSIONLESS, Unit, fmt
from ..yamlsrc import Map, Node, Scalar, Seq
from .checking import Typed
from .context import ALL, Context, Scope
from .declarations import duration
from .expressions import bool_expr, real_expr
from .nodes import check_keys, doc, flag, ident, number, text, want_map


def machines(ctx: Context, section: Map) -> None:
    # Pass 1: names and states, so that guards may refer to any machine.
    shells: list[tuple[ir.Machine, Map]] = []
    for i, (name, (k, v)) in enumerate(section.entries.items()):

        def shell(name: str = name, k: Scalar = k, v: Node = v, i: int = i) -> None:
            ident(name, k.loc, "machine")
            ctx.unique(name, k.loc)
            m = want_map(v, f"machine '{name}'", k.loc)
            check_keys(m, {"initial", "states", "transitions", "out", "doc"}, f"machine '{name}'")
            sts = states(name, m, k.loc)
            init_node = m.get("initial")
            if init_node is None:
                raise SpecError(k.loc, f"machine '{name}' has no 'initial' state")
            init = text(init_node, "initial", m.loc)
            names = [s.name for s in sts]
            if init not in names:
                raise SpecError(init_node.loc, f"initial state '{init}' is not one of the states of '{name}': {names}")
            ctx.machines[name] = ir.Machine(name, i, sts, names.index(init), [], {}, doc(m), k.loc)
            ctx.deps[name] = set()
            shells.append((ctx.machines[name], m))

        ctx.attempt(name, shell)
    # Pass 2: state outputs and transitions.
    for mach, m in shells:
        body(ctx, mach, m)


def states(machine: str, m: Map, loc: Loc) -> list[ir.State]:
    node = m.get("states")
    if node is None:
        raise SpecError(loc, f"machine '{machine}' has no 'states'")
    out: list[ir.State] = []
    seen: dict[str, Loc] = {}
    if isinstance(node, Seq):
        items = [(text(it, "state name", node.loc), it.loc) for it in node.items]
    elif isinstance(node, Map):
        items = [(n, k.loc) for n, (k, _) in node.entries.items()]
    else:
        raise SpecError(node.loc, "states must be a list of names or a mapping of name to details")
    for n, sloc in items:
        ident(n, sloc, "state")
        if n in seen:
            first = seen[n]
            at = f"column {first.col}" if first.line == sloc.line else f"line {first.line}"
            raise SpecError(sloc, f"duplicate state '{n}' (first at {at})")
        seen[n] = sloc
        out.append(ir.State(n, len(out), {}, None, "", sloc))
    if len(out) < 1:
        raise SpecError(node.loc, "a machine needs at least one state")
    return out


def _keyed(ctx: Context, mach: ir.Machine, om: Map, scope: Scope, into: dict[str, Typed], failed: set[str],
           where: dict[str, Loc]) -> None:
    """The output keys of one `out` mapping, each checked on its own."""
    for key, (k, v) in om.entries.items():
        where.setdefault(key, k.loc)

        def one(key: str = key, k: Scalar = k, v: Node = v) -> None:
            ident(key, k.loc, "output key")
            into[key] = real_expr(ctx, v, scope, k.loc)

        if not ctx.attempt(None, one):
            failed.add(key)
            ctx.incomplete.add(mach.name)


def body(ctx: Context, mach: ir.Machine, m: Map) -> None:
    details: dict[str, Node | None] = {s.name: None for s in mach.states}
    snode = m.get("states")
    if isinstance(snode, Map):
        details = {n: v for n, (_, v) in snode.entries.items()}
    scope = Scope("stateout", signals=ALL, outputs=0, machine=mach.name)
    defaults: dict[str, Typed] = {}
    failed: set[str] = set()  # keys whose definition failed somewhere
    where: dict[str, Loc] = {}  # where each key is first given
    unsure: set[str] = set()  # states whose keys are not all known: no completeness check
    onode = m.get("out")
    if onode is not None and not ctx.attempt(
            None, lambda: _keyed(ctx, mach, want_map(onode, "out", m.loc), scope, defaults, failed, where)):
        ctx.incomplete.add(mach.name)
        unsure |= {s.name for s in mach.states}
    keys: dict[str, Unit | None] = {k: u for k, (_, u) in defaults.items()}
    per_state: list[dict[str, Typed]] = []
    for st in mach.states:
        outs: dict[str, Typed] = {}
        per_state.append(outs)

        def state_details(st: ir.State = st, outs: dict[str, Typed] = outs) -> None:
            d = details.get(st.name)
            if d is None or (isinstance(d, Scalar) and d.value is None):
                return
            dm = want_map(d, f"state '{st.name}'", st.loc)
            check_keys(dm, {"out", "min_ms", "doc"}, f"state '{st.name}'")
            st.doc = doc(dm)
            if (so := dm.get("out")) is not None:
                sm = want_map(so, "out", dm.loc)
                for key in sm.entries:
                    keys.setdefault(key, None)
                _keyed(ctx, mach, sm, scope, outs, failed, where)
            if (mn := dm.get("min_ms")) is not None:
                st.min_ms = duration(ctx, mn, dm.loc)  # after 'out': its keys are known even if this fails

        if not ctx.attempt(None, state_details):
            ctx.incomplete.add(mach.name)
            unsure.add(st.name)
    # Every state defines every key, directly or through the machine's 'out' defaults. A key
    # that some states lack and that has no default is reported once, where it is first given.
    for key in keys:
        lacking = [st.name for st, outs in zip(mach.states, per_state, strict=True)
                   if key not in outs and st.name not in unsure]
        if lacking and key not in defaults and key not in failed and not (unsure and onode is not None):
            ctx.errors.append(SpecError(where[key], f"output key '{key}' has no default under 'out' of machine "
                                                    f"'{mach.name}', and state{'s' if len(lacking) > 1 else ''} "
                                                    f"{', '.join(lacking)} give{'' if len(lacking) > 1 else 's'} no value for it"))
            failed.add(key)
            ctx.incomplete.add(mach.name)
    for st, outs in zip(mach.states, per_state, strict=True):

        def complete(st: ir.State = st, outs: dict[str, Typed] = outs) -> None:
            for key in keys:
                if key not in outs and key not in failed and st.name not in unsure:
                    outs[key] = defaults[key]
            for key, (e, u) in outs.items():
                prior = keys.get(key)
                if u is not None and prior is not None and prior != u:
                    raise SpecError(e.loc, f"output key '{key}' is in {fmt(u)} here but {fmt(prior)} in another state")
                if u is not None:
                    keys[key] = u
            st.outs = {k: e for k, (e, _) in outs.items()}

        if not ctx.attempt(None, complete):
            ctx.incomplete.add(mach.name)
    mach.out_units = {k: (u if u is not None else DIMENSIONLESS) for k, u in keys.items()}
    if not ctx.attempt(None, lambda: transitions(ctx, mach, m)):
        ctx.incomplete.add(mach.name)


def transitions(ctx: Context, mach: ir.Machine, m: Map) -> None:
    node = m.get("transitions")
    if node is None:
        if len(mach.states) > 1:
            raise SpecError(m.loc, f"machine '{mach.name}' has several states but no 'transitions'")
        return
    if not isinstance(node, Seq):
        raise SpecError(node.loc, "transitions must be a list")
    order = [0]
    for item in node.items:
        if not ctx.attempt(None, lambda item=item: transition(ctx, mach, item, node, order)):  # type: ignore[misc]
            ctx.incomplete.add(mach.name)


def transition(ctx: Context, mach: ir.Machine, item: Node, node: Seq, order: list[int]) -> None:
    names = [s.name for s in mach.states]
    tm = want_map(item, "a transition", node.loc)
    check_keys(tm, {"from", "to", "when", "priority", "after_ms", "urgent", "except", "doc"}, "a transition")
    to_node = tm.get("to")
    if to_node is None:
        raise SpecError(tm.loc, "transition needs 'to'")
    dst = text(to_node, "to", tm.loc)
    if dst not in names:
        raise SpecError(to_node.loc, f"unknown state '{dst}' in machine '{mach.name}' (states: {', '.join(names)})")
    src_node = tm.get("from")
    if src_node is None:
        raise SpecError(tm.loc, "transition needs 'from' (a state, a list of states, or \"*\")")
    srcs = sources(src_node, tm, names, dst, mach.name)
    when = tm.get("when")
    if when is None:
        raise SpecError(tm.loc, "transition needs 'when' (its guard)")
    scope = Scope("guard", signals=ALL, outputs=0, machine=mach.name)
    guard = bool_expr(ctx, when, scope, tm.loc)
    guard_text = str(when.value) if isinstance(when, Scalar) else ""
    prio = 1
    if (p := tm.get("priority")) is not None:
        pv = number(p, "priority", tm.loc)
        if pv != int(pv) or not (0 <= pv <= 255):
            raise SpecError(p.loc, "priority must be an integer from 0 (first) to 255")
        prio = int(pv)
    after = duration(ctx, a, tm.loc) if (a := tm.get("after_ms")) is not None else None
    urgent = False
    if (u := tm.get("urgent")) is not None:
        urgent = flag(u, "urgent", tm.loc)
    for src in srcs:
        st = mach.states[src]
        wait = after
        if wait is None and st.min_ms is not None and not urgent:
            wait = st.min_ms
        mach.transitions.append(ir.Transition(src, names.index(dst), guard, prio, order[0], wait, guard_text, tm.loc))
        order[0] += 1


def sources(node: Node, tm: Map, names: list[str], dst: str, mname: str) -> list[int]:
    def one(n: Node) -> int:
        s = text(n, "state", tm.loc)
        if s not in names:
            raise SpecError(n.loc, f"unknown state '{s}' in machine '{mname}' (states: {', '.join(names)})")
        return names.index(s)

    excluded: set[int] = set()
    if (ex := tm.get("except")) is not None:
        items = ex.items if isinstance(ex, Seq) else [ex]
        excluded = {one(i) for i in items}
    if isinstance(node, Scalar) and node.value == "*":
        return [i for i, n in enumerate(names) if n != dst and i not in excluded]
    if tm.get("except") is not None:
        raise SpecError(tm.key_loc("except"), "'except' only goes with from: \"*\"")
    if isinstance(node, Seq):
        out = [one(i) for i in node.items]
        if len(set(out)) != len(out):
            raise SpecError(node.loc, "a state is listed twice in 'from'")
        return out
    return [one(node)]


def step_order(ctx: Context) -> list[ir.Machine]:
    """Machines in dependency order (a machine reads the states of those before it)."""
    decl = list(ctx.machines)
    done: list[str] = []
    visiting: list[str] = []
    stack: list[tuple[str, list[str]]] = []  # an explicit stack: no recursion over machines

    def enter(n: str) -> None:
        if n in visiting:
            cycle = [*visiting[visiting.index(n):], n]
            raise SpecError(ctx.machines[n].loc, "causality cycle between machines: " + " -> ".join(cycle))
        visiting.append(n)
        stack.append((n, sorted(ctx.deps[n], key=decl.index)))

    for root in decl:
        if root in done:
            continue
        enter(root)
        while stack:
            n, todo = stack[-1]
            while todo and todo[0] in done:
                todo.pop(0)
            if todo:
                enter(todo.pop(0))
                continue
            stack.pop()
            visiting.pop()
            done.append(n)
    ordered = [ctx.machines[n] for n in done]
    for i, mach in enumerate(ordered):
        mach.index = i
    return ordered
