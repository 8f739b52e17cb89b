"""The gait logic as a person would write it without a library: if-chains on strings."""

from __future__ import annotations

from .gait_logic import Consts, GaitPort, Row, allocation, next_ticks, signals


class PlainPort(GaitPort):
    name = "plain Python"

    def __init__(self, c: Consts) -> None:
        self.c = c
        self.leg = {"l": "stance", "r": "stance"}
        self.ticks = {"l": 0, "r": 0}
        self.gait = "disabled"

    def _leg(self, side: str, load: bool, unload: bool) -> str:
        t = next_ticks(self.ticks[side])
        st = self.leg[side]
        if t >= self.c.debounce_ticks and ((st == "swing" and load) or (st == "stance" and unload)):
            st, t = ("stance" if st == "swing" else "swing"), 0
        self.leg[side], self.ticks[side] = st, t
        return st

    def step(self, row: Row) -> tuple[str, str, str, float, float]:
        s = signals(row, self.c)
        left = self._leg("l", s.load_l, s.unload_l)
        right = self._leg("r", s.load_r, s.unload_r)
        g = self.gait
        if g == "fault":
            if s.sensors_ok and not s.enable:
                g = "disabled"
        elif not s.sensors_ok:
            g = "fault"
        elif not s.enable:
            g = "disabled"
        elif left == "stance" and right == "stance":
            g = "double_stance"
        elif left == "stance" and right == "swing":
            g = "single_stance_l"
        elif right == "stance" and left == "swing":
            g = "single_stance_r"
        # (an enabled state with both legs in swing keeps its state, as the spec's guards do)
        self.gait = g
        return (left, right, g, *allocation(g, s.tau_exo, self.c))
