"""The README shows what the tools produce today."""

from __future__ import annotations

from pathlib import Path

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


def _layout_rows() -> list[tuple[str, str]]:
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Layout\n", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0].startswith("`"):
            rows.append((cells[0].strip("`"), cells[1].strip("`")))
    return rows


def test_readme_layout_table_shows_the_real_tree() -> None:
    import importlib.util

    rows = _layout_rows()
    listed = {path.rstrip("/") for path, _ in rows}
    for path, name in rows:
        assert (ROOT / path).exists(), f"README layout names {path}, which does not exist"
        if name:
            found = importlib.util.find_spec(name)
            assert found is not None and found.origin is not None, name
            where = Path(found.origin)
            where = where.parent if where.name == "__init__.py" else where
            assert where.resolve() == (ROOT / path).resolve(), f"{name} is {where}, not {path}"
    # Every top-level folder, and every subpackage of the two Python trees, has its row.
    folders = {p.name for p in ROOT.iterdir() if p.is_dir() and not p.name.startswith((".", "_"))
               and not p.name.endswith(".egg-info")}
    assert folders <= listed, sorted(folders - listed)
    packages = {f"{top}/{p.name}" for top in ("codegen", "python_sim") for p in (ROOT / top).iterdir()
                if (p / "__init__.py").exists()}
    assert packages <= listed, sorted(packages - listed)


def test_readme_layers_follow_the_import_contract() -> None:
    """The layer list under the table names the contract's layers, in the contract's order."""
    readme = (ROOT / "README.md").read_text()
    shown = readme.split("## Layout\n", 1)[1].split("```\n", 1)[1].split("```", 1)[0]
    contract = (ROOT / ".importlinter").read_text().split("[importlinter:contract:layers]", 1)[1].split("\n[", 1)[0]
    layers = [line.strip() for line in contract.split("layers =", 1)[1].splitlines() if line.strip()]
    firsts = [layer.split(":")[0].split("|")[0].strip().strip("()") for layer in layers]
    at = [shown.find(name) for name in firsts]
    assert -1 not in at and at == sorted(at), list(zip(firsts, at, strict=True))
