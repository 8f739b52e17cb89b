"""Torque-rate bound: the peak |d out/dt| of every ramped transition within `safety.max_rate`.

For an output with a declared maximum rate L: if it is ramped, a step of dT (the span of the
values its target can take, within its declared range) over T seconds peaks at
c_shape * dT / T (ramp_bounds.peak_rates, CasADi). An output that is a ramped output times a
bounded factor (tau = k_l * tau_exo) inherits the ramp's rate times the factor's bound, with the
factor held constant over the ramp; a switch to a constant branch (the zero of a fault) is a
safety stop, allowed to be immediate. Every shape the ramp can take and both directions are
checked at the shortest duration the declared ranges allow (tick-rounded: n = ceil(ms * rate /
1000) ticks, T = n / rate). A configuration over the limit is reported with its numbers, the
shortest admissible duration, and a run that triggers it.

A bound declared with `when` (`max_rate: {out: {limit, when}}`, a condition over enum and bool
parameters) is checked only for the shapes the condition admits: a shape is excluded when the
condition is false for every value of the other parameters it reads, and the report names the
shapes excluded. The bound is on the ramp, so it covers every change of the ramp's target,
whatever causes it: a switch between redundant sources (`safety.sources`) moves the target
through the ramp like any phase change; only the fault's constant branch is immediate.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass
from typing import Any

import z3

from .. import ir
from ..semantics import ms_to_ticks, round_real, shape_members
from .arith import make_arith
from .cex import Witness, extract
from .deps import DepAnalysis
from .encode import Frame
from .engine import Budget, find
from .intervals import bound
from .ramp_bounds import min_duration_s, peak_rates, shape_factors
from .report import PropertyResult


@dataclass
class Config:
    shape: str
    direction: str  # 'on' (rising) or 'off' (falling)
    duration: ir.Duration
    ms: float  # the shortest duration in range
    ticks: int
    peak: float  # peak |d out/dt| (inf for an instant switch)
    discrete: float  # largest step between two ticks, per second
    second: float


def _ramp_source(o: ir.Output) -> tuple[ir.Output, float, str] | None:
    """(ramped output, gain bound, note) for a ramped output or ramped * bounded factor."""
    if o.ramp is not None:
        return o, 1.0, ""
    e = o.expr
    note = ""
    if isinstance(e, ir.Cond):
        if isinstance(e.then, ir.Const):
            e, note = e.other, "the switch to the constant branch (safety stop) is immediate by design"
        elif isinstance(e.other, ir.Const):
            e, note = e.then, "the switch to the constant branch (safety stop) is immediate by design"
    if isinstance(e, ir.Binary) and e.op == "*":
        for r, f in ((e.left, e.right), (e.right, e.left)):
            if isinstance(r, ir.OutputRef) and r.output.ramp is not None:
                lo, hi = bound(f)
                return r.output, max(abs(lo), abs(hi)), note
    return None


def _ticks_range(spec: ir.Spec, d: ir.Duration) -> tuple[float, int]:
    if d.param is None:
        ms = d.ms or 0.0
        return ms, ms_to_ticks(ms, spec.rate_hz)
    lo = d.param.lo
    return lo, ms_to_ticks(round_real(lo, spec.real), spec.rate_hz)


def _when_text(when: ir.Expr) -> str:
    """The condition as the spec reads it (its line is in the spec; the IR keeps no text)."""
    def go(e: ir.Expr) -> str:
        if isinstance(e, ir.EnumIs):
            return f"{e.param.name} == {e.param.members[e.member]}"
        if isinstance(e, ir.ParamRef):
            return e.param.name
        if isinstance(e, ir.Const):
            return "true" if e.value else "false"
        if isinstance(e, ir.Unary):
            if isinstance(e.arg, ir.EnumIs):
                return f"{e.arg.param.name} != {e.arg.param.members[e.arg.member]}"
            return f"not ({go(e.arg)})"
        if isinstance(e, ir.Binary):
            return f"({go(e.left)} {e.op} {go(e.right)})"
        if isinstance(e, ir.Cond):
            return f"(if {go(e.cond)} then {go(e.then)} else {go(e.other)})"
        return "?"

    return go(when)


def _discrete_peak(shape: str, n: int, dT: float) -> float:
    """Largest change between consecutive ticks of a dT ramp of n ticks (exact shapes)."""
    if n <= 0 or shape == "none":
        return abs(dT)
    from .ramp_bounds import _derivs

    fn = _derivs(shape)
    ys = [float(fn(k / n)[0]) for k in range(n + 1)]
    return max(abs(ys[k + 1] - ys[k]) for k in range(n)) * abs(dT)


def check_all(spec: ir.Spec, depth: int, budget: Budget, deadline: float) -> list[PropertyResult]:
    if not spec.max_rate:
        return [PropertyResult(prop="torque_rate", name="torque rate", verdict="n/a", method="not checked",
                               arithmetic="none", detail="the spec declares no safety.max_rate")]
    return [_check_output(spec, spec.outputs[[o.name for o in spec.outputs].index(n)], lim, depth, budget, deadline)
            for n, lim in spec.max_rate.items()]


def _when_params(when: ir.Expr) -> list[ir.Param]:
    seen: dict[str, ir.Param] = {}
    for e in ir.walk(when):
        if isinstance(e, ir.EnumIs) or (isinstance(e, ir.ParamRef) and e.param.kind is ir.Ty.BOOL):
            seen.setdefault(e.param.name, e.param)
    return list(seen.values())


def admitted_shapes(spec: ir.Spec, ramp: ir.Ramp, when: ir.Expr | None) -> dict[str, dict[str, int] | None]:
    """Each shape of `ramp` that `when` admits, with a configuration of the parameters `when`
    reads in which it holds (None: `when` is absent or reads nothing); excluded shapes are absent."""
    members = shape_members(ramp)
    if when is None:
        return dict.fromkeys(members)
    ps = _when_params(when)
    sel = ramp.shape_param
    if sel is not None and sel.name not in {p.name for p in ps}:
        ps.append(sel)
    sizes = [len(p.members) if p.kind is ir.Ty.ENUM else 2 for p in ps]
    out: dict[str, dict[str, int] | None] = {}
    for combo in itertools.product(*[range(n) for n in sizes]):
        env = dict(zip([p.name for p in ps], combo, strict=True))
        shape = members[env[sel.name]] if sel is not None else members[0]
        if shape not in out and DepAnalysis(spec, env).of(when).const is not False:
            out[shape] = env  # a condition that is not a constant here cannot exclude the shape
    return {sh: out[sh] for sh in dict.fromkeys(members) if sh in out}


def _check_output(spec: ir.Spec, o: ir.Output, limit: float, depth: int, budget: Budget, deadline: float) -> PropertyResult:
    t0 = time.monotonic()
    base: dict[str, Any] = dict(prop="torque_rate", name=f"torque rate {o.name}", arithmetic="double (CasADi exact derivatives)")
    src = _ramp_source(o)
    if src is None:
        return PropertyResult(**base, verdict="unknown", method="not encodable",
                              detail=f"{o.name} is neither ramped nor a ramped output times a bounded factor: its rate follows its inputs, which have no rate bound",
                              seconds=time.monotonic() - t0)
    r, gain, note = src
    assert r.ramp is not None
    when = spec.max_rate_when.get(o.name)
    admitted = admitted_shapes(spec, r.ramp, when)
    excluded = [sh for sh in dict.fromkeys(shape_members(r.ramp)) if sh not in admitted]
    when_lines: list[str] = []
    if when is not None:
        when_lines.append(f"checked where {_when_text(when)} holds"
                          + (f"; shapes excluded by it: {', '.join(excluded)}" if excluded else "; it excludes no shape"))
    if spec.sources:
        when_lines.append("the bound is on the ramp, so it covers every change of its target, a switch between sources "
                          "included: such a switch does not pass through the fault (the only immediate path)")
    if not admitted:
        return PropertyResult(**base, verdict="n/a", method="not checked",
                              detail="\n".join([*when_lines, "the condition admits no shape of the ramp"]),
                              data={"output": o.name, "limit": limit, "excluded": excluded}, seconds=time.monotonic() - t0)
    lo, hi = bound(r.expr)
    span_lo, span_hi = max(lo, r.lo), min(hi, r.hi)
    dT = max(span_hi - span_lo, 0.0) * gain
    configs: list[Config] = []
    for shape in admitted:
        for direction, d in (("on", r.ramp.on), ("off", r.ramp.off)):
            ms, n = _ticks_range(spec, d)
            if shape == "none":
                n = 0
            T = n / spec.rate_hz
            peak, second = peak_rates(shape, dT, T)
            configs.append(Config(shape, direction, d, ms, n, peak, _discrete_peak(shape, n, dT) * spec.rate_hz, second))
    over = [c for c in configs if c.peak > limit * (1 + 1e-12)]
    lines = [f"step dT = {dT:g} ({r.name} spans [{span_lo:g}, {span_hi:g}]" + (f", times a factor bounded by {gain:g}" if o is not r else "") + f"); limit {limit:g}/s"]
    if note:
        lines.append(note)
    lines += when_lines
    table = []
    for c in configs:
        need = min_duration_s(c.shape, dT, limit)
        need_txt = "never" if math.isinf(need) else f"{need * 1000:.4g} ms"
        where = c.duration.key if c.duration.param is None else f"{c.duration.param.name} >= {c.ms:g} ms"
        table.append({"shape": c.shape, "direction": c.direction, "duration": where, "ticks": c.ticks,
                      "peak_rate": c.peak, "peak_second_derivative": c.second, "discrete_rate": c.discrete,
                      "min_duration_s": need})
        flag = "OVER" if c in over else "ok"
        lines.append(f"{flag:4} {c.shape:10} {c.direction:3} {where}: {c.ticks} ticks, peak {c.peak:.4g}/s "
                     f"(per tick {c.discrete:.4g}/s), needs >= {need_txt}")
    data: dict[str, Any] = {"output": o.name, "limit": limit, "dT": dT, "configs": table}
    if when is not None:
        data["when"] = _when_text(when)
        data["excluded"] = excluded
    if not over:
        return PropertyResult(**base, verdict="proved", method="peak of the exact derivative, every shape and direction at the shortest duration",
                              detail="\n".join(lines), data=data, seconds=time.monotonic() - t0)
    worst = max(over, key=lambda c: c.peak)
    w = _witness(spec, r, worst, limit, gain, depth, budget, deadline, admitted[worst.shape])
    if w is None:
        lines.append("no run triggering the worst configuration was found within the search depth")
    data["worst"] = {"shape": worst.shape, "direction": worst.direction, "ticks": worst.ticks, "peak_rate": worst.peak}
    return PropertyResult(**base, verdict="violated", method="peak of the exact derivative at the shortest duration in range",
                          detail="\n".join(lines), data=data, witness=w, seconds=time.monotonic() - t0)


def _witness(spec: ir.Spec, r: ir.Output, c: Config, limit: float, gain: float, depth: int, budget: Budget,
             deadline: float, env: dict[str, int] | None) -> Witness | None:
    """A run with the worst configuration in which the ramp of `r` starts a step large enough
    to exceed the limit, followed by enough unchanged ticks for the ramp to finish; `env`
    fixes the parameters a `when` reads to values where it holds."""
    assert r.ramp is not None
    fixed: dict[str, float] = {k: float(v) for k, v in (env or {}).items()}
    if r.ramp.shape_param is not None:
        fixed[r.ramp.shape_param.name] = float(r.ramp.shape_param.members.index(c.shape))
    if c.duration.param is not None:
        fixed[c.duration.param.name] = c.duration.param.lo
    other = r.ramp.off if c.direction == "on" else r.ramp.on
    if other.param is not None and other.param.name not in fixed:
        fixed[other.param.name] = other.param.hi
    factor = shape_factors(c.shape)[0] if c.shape != "none" and c.ticks > 0 else math.inf
    T = c.ticks / spec.rate_hz
    need = 0.0 if math.isinf(factor) else limit * T / (factor * max(gain, 1e-300))
    j = r.ramp_slot

    def goal(fr: Frame) -> object:
        a = fr.sys.a
        rs = fr.ramp(j)
        v = fr.e(r.expr)
        step = a.sub(v, rs.start) if c.direction == "on" else a.sub(rs.start, v)
        return z3.And(rs.restart, a.gt(step, a.const(need)))

    res = find(spec, make_arith("float", spec.real), goal, depth, budget, fixed=fixed, deadline=deadline)
    if res.status != "violated":
        return None
    w = extract(res.system, res.model, res.depth)
    cols = {k: list(v) for k, v in w.columns.items()}
    for _ in range(c.ticks + 2):  # hold the last inputs while the ramp runs
        for k in cols:
            cols[k].append(cols[k][-1])
        cols["time_s"][-1] = (len(cols["time_s"]) - 1) / spec.rate_hz
    return Witness(spec, cols, w.params, [*w.notes, f"last {c.ticks + 2} ticks repeat the inputs of tick {res.depth - 1}"])
