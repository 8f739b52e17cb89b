"""gaitspec.diagram: every machine, state and transition (with guard and priority) is drawn."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from gaitspec.diagram import diagram, render_diagram
from gaitspec.frontend import load_spec

from .conftest import DEFAULT_SPEC, spec_from

SMALL = """
gaitspec: 1
name: tiny
rate_hz: 100
inputs:
  x: {range: [0, 10], fresh_ms: 20}
machines:
  m:
    initial: a
    states:
      a: {out: {g: 1}, min_ms: 30}
      b: {out: {g: 0}}
    transitions:
      - {from: a, to: b, when: "x > 5"}
      - {from: b, to: a, priority: 0, when: "x < 2 or not valid(x)"}
outputs:
  y: {expr: "m.g", range: [0, 1]}
"""


def test_mermaid_has_every_state_and_labelled_edge() -> None:
    spec = spec_from(SMALL)
    text = diagram(spec, "mermaid")
    assert text.startswith("stateDiagram-v2\n")
    assert "state m {" in text and "[*] --> m__a" in text
    assert "m__a --> m__b : [p1.0] x #gt; 5 (after 30 ms)" in text
    assert "m__b --> m__a : [p0.1] x #lt; 2 or not valid(x)" in text
    assert "m__a : g = 1" in text and "m__a : min 30 ms" in text


def test_dot_has_clusters_and_guards() -> None:
    spec = spec_from(SMALL)
    text = render_diagram(spec, "dot")
    assert text.startswith('digraph "tiny" {')
    assert 'subgraph "cluster_m"' in text
    assert '"m.a" -> "m.b" [label="[p1.0] x > 5 (after 30 ms)"];' in text


def test_default_spec_diagrams_cover_all_transitions() -> None:
    spec = load_spec(DEFAULT_SPEC)
    for fmt in ("mermaid", "dot"):
        text = diagram(spec, fmt)
        edges = sum(1 for line in text.splitlines() if " --> " in line or " -> " in line)
        inits = len(spec.machines)
        assert edges == sum(len(m.transitions) for m in spec.machines) + inits, fmt


@pytest.mark.skipif(shutil.which("dot") is None, reason="graphviz is not installed")
def test_dot_output_is_accepted_by_graphviz() -> None:
    text = diagram(load_spec(DEFAULT_SPEC), "dot")
    proc = subprocess.run(["dot", "-Tsvg"], input=text, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "<svg" in proc.stdout


def test_unknown_format_is_refused() -> None:
    with pytest.raises(ValueError, match="mermaid"):
        diagram(spec_from(SMALL), "png")
