"""The gait machines written for `python-statemachine`: one StateMachine class per spec machine,
one `tick` event whose transitions are tried in the spec's priority order, guards as `cond`."""

from __future__ import annotations

from statemachine import State, StateMachine

from .gait_logic import Consts, GaitPort, Row, allocation, next_ticks, signals


class LegMachine(StateMachine):  # type: ignore[misc]
    allow_event_without_transition = True
    stance = State(initial=True)
    swing = State()
    tick = swing.to(stance, cond="loaded") | stance.to(swing, cond="unloaded")

    def __init__(self, debounce_ticks: int) -> None:
        self.n = debounce_ticks
        self.t = 0
        self.load = self.unload = False
        super().__init__()

    def loaded(self) -> bool:
        return self.t >= self.n and self.load

    def unloaded(self) -> bool:
        return self.t >= self.n and self.unload

    def after_transition(self) -> None:
        self.t = 0


class GaitMachine(StateMachine):  # type: ignore[misc]
    allow_event_without_transition = True
    disabled = State(initial=True)
    double_stance = State()
    single_stance_l = State()
    single_stance_r = State()
    fault = State()
    tick = (
        disabled.to(fault, unless="ok") | double_stance.to(fault, unless="ok")
        | single_stance_l.to(fault, unless="ok") | single_stance_r.to(fault, unless="ok")
        | fault.to(disabled, cond="ok", unless="enabled")
        | double_stance.to(disabled, unless="enabled") | single_stance_l.to(disabled, unless="enabled")
        | single_stance_r.to(disabled, unless="enabled")
        | disabled.to.itself(unless="enabled")  # type: ignore[no-untyped-call]
        | disabled.to(double_stance, cond=["enabled", "both_stance"])
        | single_stance_l.to(double_stance, cond=["enabled", "both_stance"])
        | single_stance_r.to(double_stance, cond=["enabled", "both_stance"])
        | disabled.to(single_stance_l, cond=["enabled", "left_only"])
        | double_stance.to(single_stance_l, cond=["enabled", "left_only"])
        | single_stance_r.to(single_stance_l, cond=["enabled", "left_only"])
        | disabled.to(single_stance_r, cond=["enabled", "right_only"])
        | double_stance.to(single_stance_r, cond=["enabled", "right_only"])
        | single_stance_l.to(single_stance_r, cond=["enabled", "right_only"])
    )

    def __init__(self) -> None:
        self.sensors_ok = self.enable = False
        self.left = self.right = "stance"
        super().__init__()

    def ok(self) -> bool:
        return self.sensors_ok

    def enabled(self) -> bool:
        return self.enable

    def both_stance(self) -> bool:
        return self.left == "stance" and self.right == "stance"

    def left_only(self) -> bool:
        return self.left == "stance" and self.right == "swing"

    def right_only(self) -> bool:
        return self.right == "stance" and self.left == "swing"


class StatemachinePort(GaitPort):
    name = "python-statemachine"

    def __init__(self, c: Consts) -> None:
        self.c = c
        self.leg_l, self.leg_r = LegMachine(c.debounce_ticks), LegMachine(c.debounce_ticks)
        self.gait = GaitMachine()

    def _leg(self, leg: LegMachine, load: bool, unload: bool) -> str:
        leg.t = next_ticks(leg.t)
        leg.load, leg.unload = load, unload
        leg.tick()
        return str(leg.current_state_value)

    def step(self, row: Row) -> tuple[str, str, str, float, float]:
        s = signals(row, self.c)
        g = self.gait
        g.sensors_ok, g.enable = s.sensors_ok, s.enable
        g.left = self._leg(self.leg_l, s.load_l, s.unload_l)
        g.right = self._leg(self.leg_r, s.load_r, s.unload_r)
        g.tick()
        state = str(g.current_state_value)
        return (g.left, g.right, state, *allocation(state, s.tau_exo, self.c))
