"""The gait machines written for `transitions` (pytransitions): one Machine per spec machine,
one `tick` trigger whose transitions are tried in the spec's priority order, guards as
conditions on the model, the leg's time in state reset by an `after` callback."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from transitions import Machine

from .gait_logic import GAIT_STATES, LEG_STATES, Consts, GaitPort, Row, Signals, allocation, next_ticks, signals


class _Leg:
    state: str  # set by the Machine
    tick: Callable[[], bool]  # the Machine's trigger

    def __init__(self, c: Consts) -> None:
        self.c = c
        self.t = 0
        self.load = self.unload = False
        self.machine = Machine(model=self, states=list(LEG_STATES), initial="stance", auto_transitions=False,
                               ignore_invalid_triggers=True, transitions=[
                                   {"trigger": "tick", "source": "swing", "dest": "stance",
                                    "conditions": ["settled", "is_loaded"], "after": "restart"},
                                   {"trigger": "tick", "source": "stance", "dest": "swing",
                                    "conditions": ["settled", "is_unloaded"], "after": "restart"},
                               ])

    def settled(self) -> bool:
        return self.t >= self.c.debounce_ticks

    def is_loaded(self) -> bool:
        return self.load

    def is_unloaded(self) -> bool:
        return self.unload

    def restart(self) -> None:
        self.t = 0


class _Gait:
    state: str  # set by the Machine
    tick: Callable[[], bool]  # the Machine's trigger

    def __init__(self) -> None:
        self.s: Signals | None = None
        self.left = self.right = "stance"
        enabled = ["disabled", "double_stance", "single_stance_l", "single_stance_r"]
        self.machine = Machine(model=self, states=list(GAIT_STATES), initial="disabled", auto_transitions=False,
                               ignore_invalid_triggers=True, transitions=[
                                   {"trigger": "tick", "source": enabled, "dest": "fault", "unless": "ok"},
                                   {"trigger": "tick", "source": "fault", "dest": "disabled",
                                    "conditions": "ok", "unless": "enabled"},
                                   {"trigger": "tick", "source": enabled, "dest": "disabled", "unless": "enabled"},
                                   {"trigger": "tick", "source": ["disabled", "single_stance_l", "single_stance_r"],
                                    "dest": "double_stance", "conditions": ["enabled", "both_stance"]},
                                   {"trigger": "tick", "source": ["disabled", "double_stance", "single_stance_r"],
                                    "dest": "single_stance_l", "conditions": ["enabled", "left_stance_right_swing"]},
                                   {"trigger": "tick", "source": ["disabled", "double_stance", "single_stance_l"],
                                    "dest": "single_stance_r", "conditions": ["enabled", "right_stance_left_swing"]},
                               ])

    def ok(self) -> bool:
        assert self.s is not None
        return self.s.sensors_ok

    def enabled(self) -> bool:
        assert self.s is not None
        return self.s.enable

    def both_stance(self) -> bool:
        return self.left == "stance" and self.right == "stance"

    def left_stance_right_swing(self) -> bool:
        return self.left == "stance" and self.right == "swing"

    def right_stance_left_swing(self) -> bool:
        return self.right == "stance" and self.left == "swing"


class TransitionsPort(GaitPort):
    name = "transitions"

    def __init__(self, c: Consts) -> None:
        self.c = c
        self.leg_l, self.leg_r, self.gait = _Leg(c), _Leg(c), _Gait()

    def _leg(self, leg: _Leg, load: bool, unload: bool) -> str:
        leg.t = next_ticks(leg.t)
        leg.load, leg.unload = load, unload
        leg.tick()
        return leg.state

    def step(self, row: Row) -> tuple[str, str, str, float, float]:
        s = signals(row, self.c)
        g: Any = self.gait
        g.s = s
        g.left = self._leg(self.leg_l, s.load_l, s.unload_l)
        g.right = self._leg(self.leg_r, s.load_r, s.unload_r)
        g.tick()
        return (g.left, g.right, g.state, *allocation(g.state, s.tau_exo, self.c))
