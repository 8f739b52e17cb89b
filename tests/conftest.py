"""Shared test helpers: small specs from text, and running them on per-tick columns."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from gaitspec import ir
from gaitspec.frontend import parse_spec
from gaitspec.sim.traces.runner import run_python
from gaitspec.sim.traces.trace import RunResult, make_trace

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SPEC = ROOT / "spec" / "carry_assist.yaml"

settings.register_profile("ci", max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev"))


def spec_from(text: str, file: str = "t.yaml", **overrides: str) -> ir.Spec:
    return parse_spec(text, file, dict(overrides))


def run_columns(spec: ir.Spec, params: dict[str, Any] | None = None, **columns: Any) -> RunResult:
    return run_python(spec, make_trace(spec, {k: np.asarray(v) for k, v in columns.items()}), params)


@pytest.fixture(scope="session")
def default_spec() -> ir.Spec:
    from gaitspec.frontend import load_spec

    return load_spec(DEFAULT_SPEC)
