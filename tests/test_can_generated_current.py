"""The committed CAN glue and cantools codec are what the committed spec, binding and DBC
generate today; the cantools command line gives the same codec; `gaitspec generate --can`
writes all four files."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from gaitspec.backends.c_can import generate_can_outputs
from gaitspec.backends.c_dbc import stable_stamp
from gaitspec.can import load_can_binding
from gaitspec.cli import main
from gaitspec.frontend import load_spec

from .conftest import DEFAULT_SPEC, ROOT

BINDING = "spec/bindings/can_carry_assist.yaml"
REGEN = "gaitspec generate spec/carry_assist.yaml --can spec/bindings/can_carry_assist.yaml --c-dir generated_c"


def test_committed_glue_and_codec_are_current() -> None:
    b = load_can_binding(load_spec(DEFAULT_SPEC), ROOT / BINDING)
    files = generate_can_outputs(b, "spec/carry_assist.yaml", BINDING)
    assert sorted(files) == ["carry_assist_can.c", "carry_assist_can.h", "carry_assist_dbc.c", "carry_assist_dbc.h"]
    for name, text in files.items():
        assert (ROOT / "generated_c" / name).read_text() == text, f"generated_c/{name} is stale: run `{REGEN}`"


def test_cantools_command_line_gives_the_committed_codec(tmp_path: Path) -> None:
    res = subprocess.run([sys.executable, "-m", "cantools", "generate_c_source", "--use-round", "--database-name",
                          "carry_assist_dbc", "-o", str(tmp_path), str(ROOT / "spec" / "carry_assist.dbc")],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    for name in ("carry_assist_dbc.h", "carry_assist_dbc.c"):
        fresh = stable_stamp((tmp_path / name).read_text(), "carry_assist.dbc")
        assert fresh == (ROOT / "generated_c" / name).read_text()


def test_generate_with_can_writes_glue_beside_the_step(tmp_path: Path, capsys: object) -> None:
    assert main(["generate", str(DEFAULT_SPEC), "--can", str(ROOT / BINDING), "--c-dir", str(tmp_path)]) == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["carry_assist.c", "carry_assist.h", "carry_assist_can.c", "carry_assist_can.h",
                     "carry_assist_dbc.c", "carry_assist_dbc.h"]
    assert '#include "carry_assist.h"' in (tmp_path / "carry_assist_can.h").read_text()
