"""The JSON Schema for editors accepts the specs gaitspec accepts and rejects wrong shapes."""

from __future__ import annotations

import json

import jsonschema
import pytest
import yaml

from .conftest import DEFAULT_SPEC, ROOT
from .test_spec_errors import BASE

SCHEMA = json.loads((ROOT / "spec" / "gaitspec.schema.json").read_text())


def test_schema_is_valid() -> None:
    jsonschema.Draft202012Validator.check_schema(SCHEMA)


SAFETY = BASE + 'safety:\n  sources:\n    g: [x, [v, f]]\n  max_rate:\n    y: {limit: 5, when: "mode != one"}\n'


@pytest.mark.parametrize("text", [DEFAULT_SPEC.read_text(), BASE, SAFETY], ids=["default", "base", "safety"])
def test_accepted_specs_conform(text: str) -> None:
    jsonschema.validate(yaml.safe_load(text), SCHEMA)


@pytest.mark.parametrize("bad", [
    BASE + "extras: 1\n",
    BASE.replace("gaitspec: 1", "gaitspec: 2"),
    BASE.replace("fresh_ms: 20}", "}", 1),
    BASE.replace("{from: a, to: b, when", "{from: a, to: b, priority: -1, when"),
    BASE.replace("range: [0, 1]}", "range: [0, 1], ramp: {shape: linear}}"),
    BASE + "safety:\n  sources:\n    g: [x]\n",
    BASE + "safety:\n  max_rate:\n    y: {when: \"mode == two\"}\n",
])
def test_wrong_shapes_are_rejected(bad: str) -> None:
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(yaml.safe_load(bad), SCHEMA)
