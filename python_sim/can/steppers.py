"""The two controllers the supervisor can drive: the compiled C (host runtime) and the Python
reference model (replay). Both take the inputs as the CAN side holds them (values by name,
ages in ms) and a parameter request as (spec index, value), answering with the setter's code; each
gives a parameter's value in effect, which the acknowledge carries."""

from __future__ import annotations

import copy
import types
from typing import Any

import numpy as np

from gaitspec import ir
from gaitspec.sim.can.cstep import CStep
from gaitspec.sim.can.supervisor import ERANGE, EUNKNOWN, OK
from gaitspec.sim.traces.runner import load_model


def _states(spec: ir.Spec, raw: Any) -> dict[str, int]:
    return {m.name: int(raw[j]) for j, m in enumerate(spec.machines)}


class CStepper:
    """The generated C step through cffi."""

    def __init__(self, spec: ir.Spec) -> None:
        self.spec = spec
        self.c = CStep(spec)
        self._cols: list[tuple[str, int, int]] = []  # input, first column, width
        col = 0
        for i in spec.inputs:
            self._cols.append((i.name, col, i.width))
            col += i.width

    def set_param(self, index: int, value: float) -> int:
        return self.c.set_param(index, value)

    def param_value(self, index: int, otherwise: float) -> float:
        return self.c.param_value(index, otherwise)

    def snapshot(self) -> Any:
        return bytes(self.c.ffi.buffer(self.c.block))

    def restore(self, snap: Any) -> None:
        self.c.ffi.memmove(self.c.block, snap, len(snap))

    def step(self, values: dict[str, Any], ages: dict[str, int]) -> tuple[dict[str, float], dict[str, int]]:
        c = self.c
        for j, (name, col, width) in enumerate(self._cols):
            v = values[name]
            if width == 1 and not isinstance(v, list):
                c.values[col] = v
            else:
                c.values[col:col + width] = v
            c.ages[j] = ages[name]
        c.step()
        return {o.name: float(c.outputs[j]) for j, o in enumerate(self.spec.outputs)}, _states(self.spec, c.states)


class ModelStepper:
    """The generated Python reference model, with the C setter's result codes."""

    def __init__(self, spec: ir.Spec, model: types.ModuleType | None = None) -> None:
        self.spec = spec
        self.mod = model or load_model(spec)
        self.p = self.mod.Params()
        self.s = self.mod.State()
        self.real = np.float32 if spec.real == "float32" else np.float64

    def snapshot(self) -> Any:
        return copy.deepcopy((self.p, self.s))

    def restore(self, snap: Any) -> None:
        self.p, self.s = copy.deepcopy(snap)

    def set_param(self, index: int, value: float) -> int:
        if not 0 <= index < len(self.spec.params):
            return EUNKNOWN
        p = self.spec.params[index]
        v: Any = value
        if p.kind is ir.Ty.ENUM:
            if not (value == value and float(value).is_integer()):
                return ERANGE
            v = int(value)
        elif p.kind is ir.Ty.BOOL:
            v = value != 0
        try:
            self.p.set(p.name, v)
        except ValueError:
            return ERANGE
        return OK

    def param_value(self, index: int, otherwise: float) -> float:
        if not 0 <= index < len(self.spec.params):
            return otherwise
        return float(getattr(self.p, self.spec.params[index].name))

    def step(self, values: dict[str, Any], ages: dict[str, int]) -> tuple[dict[str, float], dict[str, int]]:
        inp: dict[str, Any] = {}
        for i in self.spec.inputs:
            v = values[i.name]
            if i.kind is ir.Ty.BOOL:
                inp[i.name] = bool(v == v and v != 0)
            elif i.size is None:
                inp[i.name] = self.real(v)
            else:
                inp[i.name] = np.asarray(v, dtype=self.real)
            inp[i.name + "_age_ms"] = int(ages[i.name])
        with np.errstate(all="ignore"):
            r = self.mod.step(self.s, self.p, inp)
        return ({o.name: float(r[o.name]) for o in self.spec.outputs},
                {m.name: int(getattr(self.s, m.name)) for m in self.spec.machines})
