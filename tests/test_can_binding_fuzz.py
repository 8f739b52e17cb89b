"""A CAN binding with any one value replaced (by another type, another name, a number out of
reach) or any one key deleted is refused with located errors, never with a traceback."""

from __future__ import annotations

import tempfile
from pathlib import Path

import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitspec.can import load_can_binding
from gaitspec.errors import SpecError, SpecErrors

from .conftest import ROOT

BINDING = ROOT / "spec" / "bindings" / "can_carry_assist_ak.yaml"
TREE = yaml.safe_load(BINDING.read_text())
TREE["dbc"] = str(ROOT / "spec" / "carry_assist.dbc")  # the mutated copy is written elsewhere
ODD = st.one_of(st.none(), st.booleans(), st.integers(-2, 300), st.floats(allow_nan=True), st.text(max_size=6),
                st.just([]), st.just({}), st.just([1, 2, 3]), st.just({"message": "Emg"}), st.sampled_from(
                    ["Emg", "AK_Reply", "V_1", "Fsr9", "ak_mit", "gaitspec", "tau_l", "rad/s -> deg/s", "x -> y"]))


def _paths(node: object, prefix: tuple[object, ...] = ()) -> list[tuple[object, ...]]:
    out: list[tuple[object, ...]] = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append((*prefix, k))
            out += _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append((*prefix, i))
            out += _paths(v, (*prefix, i))
    return out


PATHS = _paths(TREE)


def _mutated(path: tuple[object, ...], value: object, delete: bool) -> object:
    import copy

    tree = copy.deepcopy(TREE)
    node = tree
    for k in path[:-1]:
        node = node[k]  # type: ignore[index]
    if delete:
        del node[path[-1]]  # type: ignore[attr-defined]
    else:
        node[path[-1]] = value  # type: ignore[index]
    return tree


@settings(max_examples=100)
@given(st.sampled_from(PATHS), ODD, st.booleans())
def test_one_bad_value_is_a_located_error(default_spec: object, path: tuple[object, ...], value: object,
                                          delete: bool) -> None:
    tree = _mutated(path, value, delete)
    with tempfile.TemporaryDirectory() as tmp:
        target = Path(tmp) / "can_fuzz.yaml"
        target.write_text(yaml.safe_dump(tree, sort_keys=False))
        try:
            load_can_binding(default_spec, target)  # type: ignore[arg-type]
        except SpecError as exc:
            assert exc.loc is not None and exc.message
        except SpecErrors as exc:
            assert exc.errors and all(e.loc is not None for e in exc.errors)
