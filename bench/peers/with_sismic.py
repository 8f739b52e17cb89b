"""The gait machines written for `sismic`: one YAML statechart per spec machine, each run by its
own Interpreter (the gait must see the legs' states after their transitions, which orthogonal
regions of one chart would not give: their guards are read before any region moves). Guards are
Python expressions over the interpreter's context; sismic refuses two enabled transitions of one
state (nondeterminism), so the spec's priorities are written out as exclusive guards."""

from __future__ import annotations

from sismic.interpreter import Interpreter
from sismic.io import import_from_yaml
from sismic.model import Event, Statechart

from .gait_logic import Consts, GaitPort, Row, allocation, next_ticks, signals

LEG = """
statechart:
  name: leg
  preamble: t = 0
  root state:
    name: leg
    initial: stance
    states:
    - name: stance
      transitions:
      - {target: swing, event: tick, guard: t >= n and unload, action: t = 0}
    - name: swing
      transitions:
      - {target: stance, event: tick, guard: t >= n and load, action: t = 0}
"""

_ENABLED = ("disabled", "double_stance", "single_stance_l", "single_stance_r")
_TO = {  # the priority-2 transitions: target -> (its guard, the sources)
    "double_stance": ("left == 'stance' and right == 'stance'", ("disabled", "single_stance_l", "single_stance_r")),
    "single_stance_l": ("left == 'stance' and right == 'swing'", ("disabled", "double_stance", "single_stance_r")),
    "single_stance_r": ("right == 'stance' and left == 'swing'", ("disabled", "double_stance", "single_stance_l")),
}


def _gait_yaml() -> str:
    lines = ["statechart:", "  name: gait", "  root state:", "    name: gait", "    initial: disabled", "    states:"]
    for st in _ENABLED:
        lines += [f"    - name: {st}", "      transitions:", "      - {target: fault, event: tick, guard: not ok}"]
        if st != "disabled":  # disabled -> disabled on `not enable` changes nothing: left out
            lines.append("      - {target: disabled, event: tick, guard: ok and not enable}")
        for target, (guard, sources) in _TO.items():
            if st in sources:
                lines.append(f'      - {{target: {target}, event: tick, guard: "ok and enable and {guard}"}}')
    lines += ["    - name: fault", "      transitions:", "      - {target: disabled, event: tick, guard: ok and not enable}"]
    return "\n".join(lines) + "\n"


def _chart(text: str) -> Statechart:
    chart: Statechart = import_from_yaml(text)
    return chart


class SismicPort(GaitPort):
    name = "sismic"

    def __init__(self, c: Consts) -> None:
        self.c = c
        leg = _chart(LEG)
        self.leg_l = Interpreter(leg, initial_context={"n": c.debounce_ticks, "load": False, "unload": False})
        self.leg_r = Interpreter(leg, initial_context={"n": c.debounce_ticks, "load": False, "unload": False})
        self.gait = Interpreter(_chart(_gait_yaml()), initial_context={"ok": False, "enable": False,
                                                                        "left": "stance", "right": "stance"})
        for it in (self.leg_l, self.leg_r, self.gait):
            it.execute_once()  # enter the initial states
        self._tick = Event("tick")

    @staticmethod
    def _state(it: Interpreter) -> str:
        return str(next(s for s in it.configuration if s not in ("leg", "gait")))

    def _leg(self, it: Interpreter, load: bool, unload: bool) -> str:
        ctx = it.context
        ctx["t"] = next_ticks(ctx["t"])
        ctx["load"], ctx["unload"] = load, unload
        it.queue(self._tick)
        it.execute_once()
        return self._state(it)

    def step(self, row: Row) -> tuple[str, str, str, float, float]:
        s = signals(row, self.c)
        left = self._leg(self.leg_l, s.load_l, s.unload_l)
        right = self._leg(self.leg_r, s.load_r, s.unload_r)
        ctx = self.gait.context
        ctx["ok"], ctx["enable"], ctx["left"], ctx["right"] = s.sensors_ok, s.enable, left, right
        self.gait.queue(self._tick)
        self.gait.execute_once()
        g = self._state(self.gait)
        return (left, right, g, *allocation(g, s.tau_exo, self.c))
