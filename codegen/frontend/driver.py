"""The frontend's driver: reads the file, runs the passes in order and gathers their errors.

Header keys first (format, name, rate, arithmetic), then declarations (inputs, parameters,
overrides, signals), machines, outputs, invariants and safety. A declaration that fails is
poisoned: its own error is reported and uses of its name stay silent, so that one mistake
gives one message.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

from .. import ir
from ..errors import Loc, SpecError, SpecErrors, undecodable
from ..yamlsrc import Map, load_yaml
from .context import Context
from .declarations import apply_overrides, input_decl, param_decl, signal_decl
from .machines import machines, step_order
from .nodes import check_keys, doc, ident, number, text, want_map
from .outputs import invariants, output_decl
from .safety import Safety, safety

FORMAT = 1
TOP_KEYS = {
    "gaitspec", "name", "doc", "rate_hz", "real", "inputs", "params", "signals", "machines",
    "outputs", "invariants", "safety",
}
BOM = "\ufeff"


def _header(ctx: Context, top: Map) -> tuple[str, float]:
    check_keys(top, TOP_KEYS, "the spec")
    vnode = top.get("gaitspec")
    if vnode is None:
        raise SpecError(top.loc, "missing version key 'gaitspec: 1' at the top")
    version = number(vnode, "gaitspec version", top.loc)
    if version != FORMAT:
        raise SpecError(vnode.loc, f"unsupported spec format {version:g} (this gaitspec reads {FORMAT})")
    name_node = top.get("name")
    if name_node is None:
        raise SpecError(top.loc, "missing 'name'")
    name = ident(text(name_node, "name", top.loc), name_node.loc, "spec name")
    rate_node = top.get("rate_hz")
    if rate_node is None:
        raise SpecError(top.loc, "missing 'rate_hz'")
    rate = number(rate_node, "rate_hz", top.loc)
    # A floor, not just > 0: at 1e-320 Hz the tick lasts infinitely many ms and the backends overflow.
    if not (0.001 <= rate <= 100000) or not math.isfinite(rate):
        raise SpecError(rate_node.loc, "rate_hz must be in [0.001, 100000]")
    if (rnode := top.get("real")) is not None:
        ctx.real = text(rnode, "real", top.loc)
        if ctx.real not in ("float32", "float64"):
            raise SpecError(rnode.loc, f"real must be float32 or float64, not '{ctx.real}'")
    return name, rate


def _build(ctx: Context, overrides: dict[str, str]) -> ir.Spec:
    root = load_yaml(ctx.text, ctx.file)
    top = want_map(root, "the spec", Loc(ctx.file, 1, 1))
    name, rate = _header(ctx, top)

    ctx.collect(top, "inputs", lambda *a: input_decl(ctx, *a))
    ctx.inputs_failed = bool(ctx.errors)
    ctx.collect(top, "params", lambda *a: param_decl(ctx, *a))
    ctx.attempt(None, lambda: apply_overrides(ctx, overrides))
    # Signal and output names in declaration order: a use above the declaration is told so.
    for section in ("signals", "outputs"):
        if isinstance(sec := top.get(section), Map):
            for i, n in enumerate(sec.entries):
                ctx.declared.setdefault(n, (section[:-1], i))
    ctx.collect(top, "signals", lambda *a: signal_decl(ctx, *a))
    machines_node = top.get("machines")
    if machines_node is None:
        ctx.errors.append(SpecError(top.loc, "missing 'machines': a spec needs at least one state machine"))
    else:
        ctx.attempt(None, lambda: machines(ctx, want_map(machines_node, "machines", top.loc)))
    ctx.collect(top, "outputs", lambda *a: output_decl(ctx, *a))
    if top.get("outputs") is None:
        ctx.errors.append(SpecError(top.loc, "missing 'outputs': a spec needs at least one output"))
    invs = invariants(ctx, top.get("invariants"))
    safe: list[Safety] = []
    ctx.attempt(None, lambda: safe.append(safety(ctx, top.get("safety"), top.loc)))
    ordered: list[ir.Machine] = []
    if not ctx.errors:
        ctx.attempt(None, lambda: ordered.extend(step_order(ctx)))
    if ctx.errors:
        raise SpecErrors(ctx.errors)
    sf = safe[0]

    digest = hashlib.sha256(ctx.text.encode())
    for k in sorted(overrides):
        digest.update(f"\n--set {k}={overrides[k]}".encode())
    return ir.Spec(
        name=name,
        file=ctx.file,
        source_hash=digest.hexdigest(),
        rate_hz=rate,
        real=ctx.real,
        inputs=list(ctx.inputs.values()),
        params=list(ctx.params.values()),
        signals=list(ctx.signals.values()),
        machines=ordered,
        outputs=list(ctx.outputs.values()),
        invariants=invs,
        prev_slots=ctx.prev_types,
        lowpass_slots=len(ctx.lp_slots),
        held_slots=len(ctx.held_slots),
        doc=doc(top),
        fault_bound_ms=sf.fault_bound_ms,
        max_rate=sf.max_rate,
        max_rate_when=sf.max_rate_when,
        sources=tuple(sf.sources),
        name_loc=top.entries["name"][1].loc,
    )


def _with_source(errors: list[SpecError], text: str, file: str) -> list[SpecError]:
    """Give each error the source line it points at, for the caret display."""
    lines = text.split("\n")
    for e in errors:
        if e.loc is not None and e.loc.file == file and 1 <= e.loc.line <= len(lines) and e.line_text is None:
            e.line_text = lines[e.loc.line - 1].rstrip("\r")
    return errors


def parse_spec(text: str, file: str = "<spec>", overrides: dict[str, str] | None = None) -> ir.Spec:
    """Check a spec given as text. Raises SpecErrors (or SpecError for a bad override)."""
    if text.startswith(BOM):  # a UTF-8 byte order mark, as some editors write: accepted
        text = text[1:]
    ctx = Context(text, file)
    try:
        return _build(ctx, overrides or {})
    except SpecErrors as exc:
        raise SpecErrors(_with_source(exc.errors, text, file)) from None
    except SpecError as exc:
        raise SpecErrors(_with_source([exc], text, file)) from None


def load_spec(path: str | Path, overrides: dict[str, str] | None = None) -> ir.Spec:
    """Read and check a spec file. Raises SpecError or SpecErrors."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise SpecError(None, f"{path}: cannot read the spec: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise undecodable(data, str(path), exc, "the spec") from None
    # Line ends read as text files are (CRLF and CR as LF), so the spec hash does not depend on them.
    return parse_spec(text.replace("\r\n", "\n").replace("\r", "\n"), str(path), overrides)
