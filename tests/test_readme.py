"""The README shows what the tools produce today."""

from __future__ import annotations

from gaitspec import ir
from gaitspec.diagram import render_diagram

from .conftest import ROOT


def test_readme_diagram_is_current(default_spec: ir.Spec) -> None:
    readme = (ROOT / "README.md").read_text()
    block = readme.split("```mermaid\n", 1)[1].split("```", 1)[0]
    assert block == render_diagram(default_spec, "mermaid").rstrip("\n") + "\n"


def test_readme_names_its_test_command_and_ci_runs_it() -> None:
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    assert "python3 -m pytest" in readme and "\npython3 -m pytest" in ci


def test_readme_c_example_compiles(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import subprocess

    readme = (ROOT / "README.md").read_text()
    code = readme.split("```c\n", 1)[1].split("```", 1)[0]
    src = tmp_path / "example.c"
    src.write_text(code)
    proc = subprocess.run(
        ["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion", "-ffp-contract=off",
         "-Wno-unused-function", f"-I{ROOT / 'generated_c'}", f"-I{ROOT / 'hw_runtime'}", "-c", str(src),
         "-o", str(tmp_path / "example.o")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
