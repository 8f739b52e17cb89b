"""The supervisor of the C runtime's core (hw_runtime/core/gs_core.h), rule for rule, in Python:
what the lab host runtime runs around the compiled step and what the replay runs around the
Python model, so that both send the commands the C runtime sends.

One tick: queued parameter requests applied through the setter, each acknowledged with its
result code and the value in effect afterwards (while torque is enabled, the enable input fresh
and true in the inputs of the last step, a parameter the spec does not mark `live` is refused
with ELOCKED, never applied); the step; every output saturated to its spec range (NaN -> its safe value); a
latched fault clears when the enable input is seen released (fresh and false); faults raised
since the last tick (wrong DLC, overrun, lost transport) latch; while a fault is latched the
outputs are the safe values (zero torque), and after any fault (latched, or the step's own) they
stay safe once it has ended until the enable is pressed again (a ramp the fault cut off never runs
out as torque). The status carries the latched bits, STEP_FAULT when
the status machine is in its `fault` state and PARAM_REFUSED when a request was refused since
the last tick; the outputs the status reports are the step's, saturated, before the safe values
replace them. On shutdown: safe outputs and the SHUTDOWN bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

from gaitspec import ir
from gaitspec.can.codec import FAULT_BITS, PARAM_ELOCKED, PARAM_ERANGE, PARAM_EUNKNOWN, PARAM_OK

PARAM_QUEUE = 16  # requests kept between two ticks (GS_CORE_PARAM_QUEUE)
OK, EUNKNOWN, ERANGE, ELOCKED = PARAM_OK, PARAM_EUNKNOWN, PARAM_ERANGE, PARAM_ELOCKED


class Stepper(Protocol):
    """A controller the supervisor drives: the compiled C or the Python model."""

    def set_param(self, index: int, value: float) -> int: ...

    def param_value(self, index: int, otherwise: float) -> float: ...

    def snapshot(self) -> Any: ...

    def restore(self, snap: Any) -> None: ...

    def step(self, values: dict[str, Any], ages: dict[str, int]) -> tuple[dict[str, float], dict[str, int]]: ...


@dataclass
class FaultBits:
    """Bit values of the status fault field, from the binding's constants."""

    step_fault: int
    overrun: int
    transport: int
    bad_frame: int
    param_refused: int
    shutdown: int


@dataclass
class Counters:
    params_applied: int = 0
    params_refused: int = 0
    faults: int = 0
    overruns: int = 0
    ticks_safe: int = 0


@dataclass(frozen=True)
class Checkpoint:
    """The supervisor and its stepper between two ticks (Supervisor.checkpoint)."""

    tick: int
    latched: int
    pending: int
    seen: int
    refused_since_tick: bool
    enabled: bool
    rearm: bool
    queue: tuple[tuple[int, float], ...]
    last_states: dict[str, int]
    n: Counters
    stepper: Any
    last_outputs: dict[str, float] = field(default_factory=dict)


@dataclass
class TickResult:
    outputs: dict[str, float]
    states: dict[str, int]
    status: tuple[int, int, int]  # (gait state, fault bits, tick)
    acks: list[tuple[int, int, float]]  # (index, result code, value in effect) per request
    # the step's outputs saturated to their spec ranges, before a fault replaces them by the safe
    # values: what the status reports (the binding's `status.outputs`)
    reported: dict[str, float] = field(default_factory=dict)


@dataclass
class Supervisor:
    spec: ir.Spec
    stepper: Stepper
    bits: FaultBits
    status_machine: str = "gait"
    tick: int = 0
    latched: int = 0
    pending: int = 0
    seen: int = 0
    refused_since_tick: bool = False
    enabled: bool = False  # the enable input fresh and true in the inputs of the last step
    rearm: bool = False  # a fault ended, the enable not pressed since: outputs safe
    queue: list[tuple[int, float]] = field(default_factory=list)
    n: Counters = field(default_factory=Counters)
    last_states: dict[str, int] = field(default_factory=dict)
    last_outputs: dict[str, float] = field(default_factory=dict)  # the last TickResult.reported

    def raise_fault(self, bits: int) -> None:
        if bits & ~(self.pending | self.latched):
            self.n.faults += 1
        if bits & self.bits.overrun:
            self.n.overruns += 1
        self.pending |= bits
        self.seen |= bits

    def param_request(self, index: int, value: float) -> None:
        if len(self.queue) < PARAM_QUEUE:
            self.queue.append((index, value))
        else:
            self.n.params_refused += 1
            self.refused_since_tick = True

    def _enable_seen(self, values: dict[str, Any], ages: dict[str, int], held: bool) -> bool:
        """The enable input is fresh and held (or released, for held=False)."""
        en = next((i for i in self.spec.inputs if i.name == "enable" and i.kind is ir.Ty.BOOL), None)
        if en is None:
            return False
        v = values.get("enable")
        return v is not None and ages.get("enable", 1 << 32) <= en.fresh_ms and bool(v) == held

    def _locked(self, index: int) -> bool:
        """A parameter of the spec that is not live: refused while torque is enabled."""
        return self.enabled and 0 <= index < len(self.spec.params) and not self.spec.params[index].live

    def _step_fault(self, states: dict[str, int]) -> bool:
        m = next((m for m in self.spec.machines if m.name == self.status_machine), None)
        if m is None or self.status_machine not in states:
            return False
        names = [s.name for s in m.states]
        return "fault" in names and states[self.status_machine] == names.index("fault")

    def step(self, values: dict[str, Any], ages: dict[str, int]) -> TickResult:
        acks: list[tuple[int, int, float]] = []
        for index, value in self.queue:
            rc = ELOCKED if self._locked(index) else self.stepper.set_param(index, value)
            if rc == OK:
                self.n.params_applied += 1
            else:
                self.n.params_refused += 1
                self.refused_since_tick = True
            acks.append((index, rc, self.stepper.param_value(index, value)))
        self.queue.clear()
        raw, states = self.stepper.step(values, ages)
        self.enabled = self._enable_seen(values, ages, held=True)
        outputs = {o.name: _clamp(raw[o.name], o) for o in self.spec.outputs}
        reported = dict(outputs)
        if self.latched and self._enable_seen(values, ages, held=False):
            self.latched = 0
        self.latched |= self.pending
        self.pending = 0
        # after any fault, latched or the step's own, torque resumes only once the enable is pressed
        # again: the release that ends the fault must not let a ramp the fault cut off run out as torque
        step_fault = self._step_fault(states)
        if self.latched or step_fault:
            self.rearm = True
        elif self.enabled:
            self.rearm = False
        if self.latched:
            outputs = self.safe_outputs()
            self.n.ticks_safe += 1
        elif self.rearm and not step_fault:
            outputs = self.safe_outputs()
        bits = self.latched
        if self._step_fault(states):
            bits |= self.bits.step_fault
        if self.refused_since_tick:
            bits |= self.bits.param_refused
            self.refused_since_tick = False
        status = (states.get(self.status_machine, 0), bits, self.tick)
        self.tick += 1
        self.last_states = states
        self.last_outputs = reported
        return TickResult(outputs, states, status, acks, reported)

    def checkpoint(self) -> Checkpoint:
        """Everything a tick changes, to run it again (the replay does, when the runtime's port
        detected a fault the log cannot show)."""
        return Checkpoint(self.tick, self.latched, self.pending, self.seen, self.refused_since_tick, self.enabled,
                          self.rearm, tuple(self.queue), dict(self.last_states), replace(self.n),
                          self.stepper.snapshot(), dict(self.last_outputs))

    def restore(self, cp: Checkpoint) -> None:
        self.tick, self.latched, self.pending, self.seen = cp.tick, cp.latched, cp.pending, cp.seen
        self.refused_since_tick, self.enabled, self.rearm = cp.refused_since_tick, cp.enabled, cp.rearm
        self.queue, self.last_states, self.n = list(cp.queue), dict(cp.last_states), replace(cp.n)
        self.last_outputs = dict(cp.last_outputs)
        self.stepper.restore(cp.stepper)

    def safe_outputs(self) -> dict[str, float]:
        return {o.name: o.safe for o in self.spec.outputs}

    def shutdown(self) -> tuple[dict[str, float], tuple[int, int, int]]:
        """The safe state: safe outputs and the status with the SHUTDOWN bit."""
        self.latched |= self.bits.shutdown
        self.seen |= self.bits.shutdown
        bits = self.latched | (self.bits.step_fault if self._step_fault(self.last_states) else 0)
        return self.safe_outputs(), (self.last_states.get(self.status_machine, 0), bits, self.tick)


def _clamp(x: float, o: ir.Output) -> float:
    if not math.isfinite(x):
        return o.safe
    return min(max(x, o.lo), o.hi)


def fault_bits() -> FaultBits:
    """The status fault bits, by their position in the binding's list (bit 0 STEP_FAULT, ...)."""
    pos = {name: 1 << k for k, name in enumerate(FAULT_BITS)}
    return FaultBits(pos["STEP_FAULT"], pos["OVERRUN"], pos["TRANSPORT"], pos["BAD_FRAME"], pos["PARAM_REFUSED"],
                     pos["SHUTDOWN"])


def fault_names(bits: int) -> list[str]:
    return [name.lower() for k, name in enumerate(FAULT_BITS) if bits & (1 << k)]
