"""Spec names a backend cannot take: the generated files are <spec name>.h / .c / .py, so a
spec named like a standard header (or the runtime's) would shadow it for every `#include <...>`
of that build, and one named like a module would shadow the import for anyone running the
model from its folder. Refused with a located error (exit status 2)."""

from __future__ import annotations

import re
import sys
from pathlib import Path

from .. import ir
from ..errors import Loc, SpecError

# The generated files are <spec name>.h / .c / .py: a name that is also a standard header (or
# the runtime's) would shadow it for every `#include <...>` of that build, and a module name
# would shadow the import for anyone running the model from its folder.
C_HEADERS = frozenset({
    "assert", "complex", "ctype", "errno", "fenv", "float", "inttypes", "iso646", "limits", "locale", "math",
    "setjmp", "signal", "stdalign", "stdarg", "stdatomic", "stdbool", "stddef", "stdint", "stdio", "stdlib",
    "stdnoreturn", "string", "tgmath", "threads", "time", "uchar", "wchar", "wctype", "gaitspec_runtime",
})
PY_MODULES = frozenset({*sys.stdlib_module_names, "numpy", "gaitspec", "cffi"})


def _name_loc(spec: ir.Spec) -> Loc | None:
    """Where the spec's `name:` is written (read again for an IR built without the location)."""
    if spec.name_loc is not None:
        return spec.name_loc
    try:
        lines = Path(spec.file).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError):
        return None
    for k, line in enumerate(lines):
        m = re.match(r"name:\s*", line)
        if m:
            return Loc(spec.file, k + 1, m.end() + 1)
    return None


def check_spec_name(spec: ir.Spec) -> None:
    """Refuse a spec name whose generated files would shadow a header or module (status 2)."""
    if spec.name in C_HEADERS:
        raise SpecError(_name_loc(spec), f"spec name '{spec.name}' would generate {spec.name}.h, which shadows "
                        f"the C header <{spec.name}.h>: rename the spec")
    if spec.name in PY_MODULES:
        raise SpecError(_name_loc(spec), f"spec name '{spec.name}' would generate {spec.name}.py, which shadows "
                        f"the Python module '{spec.name}': rename the spec")


def check_python_names(spec: ir.Spec) -> None:
    """Refuse what would shadow the reference model's own API: a parameter named `set` would hide
    `Params.set()` (the model keeps its other state under names no spec name can take)."""
    check_spec_name(spec)
    for p in spec.params:
        if p.name == "set":
            raise SpecError(p.loc, "parameter 'set' would hide the reference model's Params.set(): rename it")
