"""Verdicts of `gaitspec verify`, as text for people and JSON for tools."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

from .cex import Witness

# proved: holds for every run (and every parameter value in range);
# violated: a counterexample exists (replayed in the reference model unless said otherwise);
# bounded: no counterexample within the stated depth, but no proof either;
# unknown: the tool could not decide (timeout, unsupported feature), never a pass;
# n/a: the property does not apply to this spec.
VERDICTS = ("proved", "violated", "bounded", "unknown", "n/a")


@dataclass
class PropertyResult:
    prop: str  # determinism, reachability, invariant, fault_safety, fault_recovery, torque_rate
    name: str
    verdict: str
    method: str  # how the verdict was obtained, with k or depth
    arithmetic: str  # 'IEEE float32', 'real', 'double (CasADi)', or 'none (control only)'
    detail: str = ""
    depth: int | None = None
    k: int | None = None
    witness: Witness | None = None  # the counterexample (or, for reachability, the witness run)
    replayed: str = ""  # what replaying the counterexample in the reference model (and C) showed
    trace: str = ""  # where the counterexample CSV was written
    data: dict[str, Any] = field(default_factory=dict)
    witnesses: dict[str, Witness] = field(default_factory=dict)  # positive evidence (reachability)
    seconds: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "property": self.prop, "name": self.name, "verdict": self.verdict, "method": self.method,
            "arithmetic": self.arithmetic, "detail": self.detail, "seconds": round(self.seconds, 3),
        }
        if self.depth is not None:
            d["depth"] = self.depth
        if self.k is not None:
            d["k"] = self.k
        if self.witness is not None:
            d["ticks"] = self.witness.ticks
            d["set"] = self.witness.set_args()
            if self.witness.notes:
                d["notes"] = self.witness.notes
        if self.replayed:
            d["replayed"] = self.replayed
        if self.trace:
            d["trace"] = self.trace
        if self.data:
            d["data"] = self.data
        return d


@dataclass
class Report:
    spec: str
    results: list[PropertyResult]
    seconds: float = 0.0
    strict: bool = False  # when True a 'bounded' verdict fails too

    def failed(self) -> list[PropertyResult]:
        bad = {"violated", "unknown"} | ({"bounded"} if self.strict else set())
        return [r for r in self.results if r.verdict in bad]

    @property
    def status(self) -> int:
        return 1 if self.failed() else 0

    def to_json(self) -> str:
        return json.dumps({
            "spec": self.spec, "status": self.status, "seconds": round(self.seconds, 2),
            "results": [r.as_dict() for r in self.results],
        }, indent=2)

    def to_text(self) -> str:
        lines = [f"verify {self.spec}: {len(self.results)} properties, {len(self.failed())} failed, {self.seconds:.1f} s"]
        for r in self.results:
            lines.append(f"  [{r.verdict.upper():8}] {r.name}: {r.method}; {r.arithmetic}")
            for text in filter(None, r.detail.splitlines()):
                lines.append(f"             {text}")
            if r.witness is not None and r.verdict == "violated":
                lines.append(f"             counterexample: {r.witness.ticks} ticks" + (f", {r.trace}" if r.trace else ""))
                lines.append("             replay: gaitspec simulate SPEC --trace CEX.csv " + " ".join(f"--set {a}" for a in r.witness.set_args()))
            if r.replayed:
                lines.append(f"             replayed: {r.replayed}")
        lines.append("status: " + ("all properties hold" if self.status == 0 else "FAILED"))
        return "\n".join(lines)
