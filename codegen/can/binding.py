"""Loading a CAN binding (spec/bindings/can_*.yaml) and checking it against its DBC and spec.

Every problem is a located error (FILE:LINE:COL in the binding, or in the DBC for a fault of
the DBC itself); independent problems are reported together. The checks: unknown messages or
signals, a signal whose range cannot hold the input's declared range, a unit that does not
match (unless a conversion is declared), an input left unbound, two inputs on one signal, a
cycle time that is not a whole number of ticks or longer than the input's freshness, AK
messages that do not follow the drive's documented layout, status outputs that are not the
spec's or whose signal cannot hold their range, and a bus load above 80 %.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from gaitspec import ir
from gaitspec.errors import Loc, SpecError, SpecErrors, undecodable
from gaitspec.units import fmt, parse_unit
from gaitspec.yamlsrc import Map, Node, Scalar, Seq, load_yaml

from . import ak_mit
from .ak_mit import AkRanges
from .busload import LOAD_LIMIT, MessageLoad, load, max_rate_hz
from .codec import CanBinding
from .convert import conversion_factor, parse_conversion
from .dbc import Dbc, load_dbc, raw_limits, signal_range
from .model import PROTOCOLS, DriveBind, InputBind, RoleMessage

TOP_KEYS = {"can", "doc", "dbc", "bitrate", "sync", "inputs", "drives", "status", "heartbeat", "params"}
ROLES = {
    "status": ("message", ("gait_state", "fault_bits", "tick", "spec_hash"), ("machine", "outputs")),
    "heartbeat": ("message", ("state", "tick"), ()),
}
PARAM_ROLES = ("index", "value", "result")


class _Abort(Exception):
    """A section cannot be checked further; its error is already recorded."""


class _Loader:
    def __init__(self, spec: ir.Spec, file: str, root: Map) -> None:
        self.spec = spec
        self.file = file
        self.root = root
        self.errors: list[SpecError] = []
        self.warnings: list[str] = []
        self.dbc: Dbc | None = None
        self.claimed: dict[tuple[str, str, int | None], tuple[str, Loc]] = {}

    # ------------------------------------------------------------ small readers

    def fail(self, loc: Loc | None, message: str) -> _Abort:
        self.errors.append(SpecError(loc, message))
        return _Abort()

    def need(self, m: Map, key: str, what: str) -> Node:
        node = m.get(key)
        if node is None:
            raise self.fail(m.loc, f"{what}: missing '{key}'")
        return node

    def text(self, node: Node, what: str) -> str:
        if not isinstance(node, Scalar) or not isinstance(node.value, str) or not node.value:
            raise self.fail(node.loc, f"{what} must be a name")
        return node.value

    def number(self, node: Node, what: str) -> float:
        if not isinstance(node, Scalar) or isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise self.fail(node.loc, f"{what} must be a number")
        try:
            v = float(node.value)
        except OverflowError:  # an integer of more than 308 digits
            raise self.fail(node.loc, f"{what} is beyond the range of a 64-bit float") from None
        if not math.isfinite(v):
            raise self.fail(node.loc, f"{what} must be finite")
        return v

    def pair(self, node: Node, what: str) -> tuple[float, float]:
        if not isinstance(node, Seq) or len(node.items) != 2:
            raise self.fail(node.loc, f"{what} must be a list of two numbers [lo, hi]")
        lo, hi = self.number(node.items[0], what), self.number(node.items[1], what)
        if not lo < hi:
            raise self.fail(node.loc, f"{what}: the lower bound {lo:g} must be below the upper bound {hi:g}")
        return lo, hi

    def mapping(self, node: Node | None, what: str, loc: Loc) -> Map:
        if not isinstance(node, Map):
            raise self.fail(node.loc if node else loc, f"{what} must be a mapping")
        return node

    def keys(self, m: Map, allowed: set[str], what: str) -> None:
        for key, (k, _) in m.entries.items():
            if key not in allowed:
                self.errors.append(SpecError(k.loc, f"unknown key '{key}' in {what} (expected one of: {', '.join(sorted(allowed))})"))

    def message(self, node: Node, what: str) -> Any:
        name = self.text(node, what)
        assert self.dbc is not None
        msg = self.dbc.message(name)
        if msg is None:
            known = ", ".join(m.name for m in self.dbc.db.messages)
            raise self.fail(node.loc, f"{what}: no message '{name}' in {Path(self.dbc.file).name} (it has: {known})")
        if msg.is_extended_frame or getattr(msg, "is_fd", False):
            raise self.fail(node.loc, f"{what}: message '{name}' is not a classic CAN frame with an 11-bit id")
        return msg

    def signal(self, msg: Any, node: Node, what: str) -> Any:
        name = self.text(node, what)
        try:
            return msg.get_signal_by_name(name)
        except KeyError:
            known = ", ".join(s.name for s in msg.signals)
            raise self.fail(node.loc, f"{what}: message '{msg.name}' has no signal '{name}' (it has: {known})") from None

    def cycle(self, msg: Any, loc: Loc, what: str) -> float:
        assert self.dbc is not None
        if msg.cycle_time is None or msg.cycle_time <= 0:
            raise self.fail(self.dbc.message_loc(msg.name), f"message '{msg.name}' has no GenMsgCycleTime (needed by {what})")
        ticks = float(msg.cycle_time) * self.spec.rate_hz / 1000.0
        if abs(ticks - round(ticks)) > 1e-9 or round(ticks) < 1:
            raise self.fail(loc, f"{what}: message '{msg.name}' has a cycle of {msg.cycle_time} ms, not a whole number of "
                                 f"the spec's {1000.0 / self.spec.rate_hz:g} ms ticks")
        return float(msg.cycle_time)

    def claim(self, msg: Any, sig: Any, page: int | None, owner: str, loc: Loc) -> None:
        key = (msg.name, sig.name, page)
        if key in self.claimed:
            other, where = self.claimed[key]
            self.errors.append(SpecError(loc, f"signal {msg.name}.{sig.name} already carries {other} (line {where.line}): "
                                              "two values on one signal"))
        else:
            self.claimed[key] = (owner, loc)

    # ------------------------------------------------------------ sections

    def load_dbc(self) -> Dbc:
        node = self.root.get("dbc")
        if node is None:
            raise SpecError(self.root.loc, "a CAN binding names its DBC: 'dbc: FILE' (relative to the binding)")
        if not isinstance(node, Scalar) or not isinstance(node.value, str) or not node.value:
            raise SpecError(node.loc, "dbc must be a file name")
        name = node.value
        path = Path(self.file).parent / name
        if not path.is_file():
            raise SpecError(node.loc, f"no DBC file '{name}' next to the binding")
        return load_dbc(path)

    def bitrate(self) -> int:
        node = self.root.get("bitrate")
        if node is None:
            return 1_000_000
        v = self.number(node, "bitrate")
        if v <= 0 or v != int(v) or v > 1_000_000:
            raise self.fail(node.loc, f"bitrate must be a classic CAN bit rate in bit/s, at most 1000000, not {v:g}")
        return int(v)

    def input(self, name: str, key: Scalar, node: Node) -> InputBind:
        by_name = {i.name: i for i in self.spec.inputs}
        if name not in by_name:
            raise self.fail(key.loc, f"'{name}' is not an input of spec {self.spec.name} (inputs: {', '.join(by_name)})")
        inp = by_name[name]
        m = self.mapping(node, f"input '{name}'", key.loc)
        self.keys(m, {"message", "signal", "signals", "convert"}, f"input '{name}'")
        msg = self.message(self.need(m, "message", f"input '{name}'"), f"input '{name}'")
        if inp.size is None:
            if m.get("signals") is not None:
                raise self.fail(m.key_loc("signals"), f"input '{name}' is a scalar: give one 'signal'")
            sig_nodes = [self.need(m, "signal", f"input '{name}'")]
        else:
            if m.get("signal") is not None:
                raise self.fail(m.key_loc("signal"), f"input '{name}' has {inp.size} elements: give 'signals' (a list of {inp.size})")
            seq = self.need(m, "signals", f"input '{name}'")
            if not isinstance(seq, Seq) or len(seq.items) != inp.size:
                raise self.fail(seq.loc, f"input '{name}' has {inp.size} elements: 'signals' must list {inp.size} signals")
            sig_nodes = list(seq.items)
        sigs = [self.signal(msg, n, f"input '{name}'") for n in sig_nodes]
        factor = self.units(inp, m, msg, sigs[0], sig_nodes[0])
        pages: list[int | None] = []
        for sig, n in zip(sigs, sig_nodes, strict=True):
            page = self.page(msg, sig, n.loc)
            pages.append(page)
            self.claim(msg, sig, page, f"input {name}", n.loc)
            self.holds(inp, msg, sig, factor, n.loc)
        cycle = self.cycle(msg, m.key_loc("message"), f"input '{name}'")
        if cycle > inp.fresh_ms:
            self.errors.append(SpecError(m.key_loc("message"), f"input '{name}': message '{msg.name}' comes every {cycle:g} ms, "
                                                               f"but the input is stale after {inp.fresh_ms:g} ms"))
        return InputBind(inp, msg, [s.name for s in sigs], pages, factor, key.loc)

    def page(self, msg: Any, sig: Any, loc: Loc) -> int | None:
        if sig.is_multiplexer:
            raise self.fail(loc, f"{msg.name}.{sig.name} is the message's multiplexer, not a value")
        ids = sig.multiplexer_ids
        if not ids:
            return None
        if len(ids) != 1:
            raise self.fail(loc, f"{msg.name}.{sig.name} appears on several pages: bind a signal of one page")
        return int(ids[0])

    def units(self, inp: ir.Input, m: Map, msg: Any, sig: Any, sig_node: Node) -> float:
        try:
            dbc_unit = parse_unit(sig.unit or "")
        except ValueError as exc:
            assert self.dbc is not None
            raise self.fail(self.dbc.signal_loc(msg.name, sig.name), f"bad unit '{sig.unit}' of {msg.name}.{sig.name}: {exc}") from None
        conv = m.get("convert")
        if conv is None:
            if inp.kind != ir.Ty.BOOL and dbc_unit != inp.unit:
                raise self.fail(sig_node.loc, f"input '{inp.name}' is in {fmt(inp.unit)} but {msg.name}.{sig.name} is in "
                                              f"{fmt(dbc_unit)}: declare the conversion, e.g. convert: \"{fmt(dbc_unit)} -> {fmt(inp.unit)}\"")
            return 1.0
        text = self.text(conv, "convert")
        try:
            src, dst = parse_conversion(text)
            if parse_unit(src) != dbc_unit:
                raise ValueError(f"{msg.name}.{sig.name} is in {fmt(dbc_unit)}, not {src}")
            if parse_unit(dst) != inp.unit:
                raise ValueError(f"input '{inp.name}' is in {fmt(inp.unit)}, not {dst}")
            return conversion_factor(src, dst)
        except ValueError as exc:
            raise self.fail(conv.loc, f"convert: {exc}") from None

    def holds(self, inp: ir.Input, msg: Any, sig: Any, factor: float, loc: Loc) -> None:
        lo, hi = signal_range(sig)
        lo, hi = sorted((lo * factor, hi * factor))
        want = (0.0, 1.0) if inp.kind == ir.Ty.BOOL else (inp.lo, inp.hi)
        if want[0] is None or want[1] is None:
            return
        eps = 1e-9 * max(1.0, abs(want[0]), abs(want[1]))
        if lo > want[0] + eps or hi < want[1] - eps:
            self.errors.append(SpecError(loc, f"{msg.name}.{sig.name} holds [{lo:g}, {hi:g}] {fmt(inp.unit)}, which cannot hold "
                                              f"input '{inp.name}''s range [{want[0]:g}, {want[1]:g}]"))

    def drive(self, name: str, key: Scalar, node: Node, outputs_seen: dict[str, Loc]) -> DriveBind:
        m = self.mapping(node, f"drive '{name}'", key.loc)
        proto_node = self.need(m, "protocol", f"drive '{name}'")
        proto = self.text(proto_node, "protocol")
        if proto not in PROTOCOLS:
            raise self.fail(proto_node.loc, f"drive '{name}': protocol must be one of {', '.join(PROTOCOLS)}, not '{proto}'")
        common = {"protocol", "output", "command", "reply", "position"}
        extra = {"torque", "counter"} if proto == "gaitspec" else {"motor_id", "p_range", "v_range", "t_range"}
        self.keys(m, common | extra, f"drive '{name}' ({proto})")
        out_node = self.need(m, "output", f"drive '{name}'")
        out_name = self.text(out_node, "output")
        outs = {o.name: o for o in self.spec.outputs}
        if out_name not in outs:
            raise self.fail(out_node.loc, f"drive '{name}': '{out_name}' is not an output of spec {self.spec.name} "
                                          f"(outputs: {', '.join(outs)})")
        if out_name in outputs_seen:
            raise self.fail(out_node.loc, f"output '{out_name}' already commands another drive (line {outputs_seen[out_name].line})")
        outputs_seen[out_name] = out_node.loc
        output = outs[out_name]
        cmd = self.message(self.need(m, "command", f"drive '{name}'"), f"drive '{name}' command")
        reply = self.message(m.get("reply"), f"drive '{name}' reply") if m.get("reply") is not None else None  # type: ignore[arg-type]
        position = None
        if (pnode := m.get("position")) is not None:
            if reply is None:
                raise self.fail(pnode.loc, f"drive '{name}': a position signal needs the 'reply' message")
            position = self.signal(reply, pnode, f"drive '{name}' position").name
        self.cycle(cmd, m.key_loc("command"), f"drive '{name}'")
        if reply is not None:
            self.cycle(reply, m.key_loc("reply"), f"drive '{name}'")
        if proto == "gaitspec":
            tnode = self.need(m, "torque", f"drive '{name}'")
            tsig = self.signal(cmd, tnode, f"drive '{name}' torque")
            self.claim(cmd, tsig, None, f"drive {name}", tnode.loc)
            self.torque_unit(output, cmd, tsig, tnode.loc)
            counter = None
            if (cnode := m.get("counter")) is not None:
                counter = self.signal(cmd, cnode, f"drive '{name}' counter").name
            d = DriveBind(name, proto, output, cmd, tsig.name, counter, reply, position, None, None, key.loc)
        else:
            d = self.ak_drive(name, m, key, output, cmd, reply, position)
        tlo, thi = d.torque_range()
        if output.lo < tlo or output.hi > thi:
            self.warnings.append(f"{key.loc}: drive '{name}' takes [{tlo:g}, {thi:g}] Nm; output '{output.name}' "
                                 f"[{output.lo:g}, {output.hi:g}] is saturated to it")
        return d

    def torque_unit(self, output: ir.Output, msg: Any, sig: Any, loc: Loc) -> None:
        unit = parse_unit(sig.unit or "")
        if unit != output.unit:
            self.errors.append(SpecError(loc, f"output '{output.name}' is in {fmt(output.unit)} but {msg.name}.{sig.name} "
                                              f"is in {fmt(unit)}"))

    def ak_drive(self, name: str, m: Map, key: Scalar, output: ir.Output, cmd: Any, reply: Any | None,
                 position: str | None) -> DriveBind:
        id_node = self.need(m, "motor_id", f"drive '{name}'")
        mid = self.number(id_node, "motor_id")
        if mid != int(mid) or not 1 <= mid <= 127:
            raise self.fail(id_node.loc, f"drive '{name}': motor_id must be a whole number 1..127, not {mid:g}")
        motor_id = int(mid)
        ranges = AkRanges(*(self.pair(self.need(m, k, f"drive '{name}'"), k) for k in ("p_range", "v_range", "t_range")))
        if cmd.frame_id != motor_id:
            raise self.fail(m.key_loc("command"), f"drive '{name}': an AK drive takes commands on its motor id {motor_id}, "
                                                  f"but '{cmd.name}' has id {cmd.frame_id}")
        if cmd.length != 8:
            raise self.fail(m.key_loc("command"), f"drive '{name}': '{cmd.name}' must be 8 bytes long (AK MIT command)")
        assert self.dbc is not None
        for role, first, width in ak_mit.COMMAND_LAYOUT:
            sname = ak_mit.COMMAND_SIGNALS[role]
            try:
                sig = cmd.get_signal_by_name(sname)
            except KeyError:
                raise self.fail(self.dbc.message_loc(cmd.name), f"AK command '{cmd.name}' lacks signal '{sname}'") from None
            self.ak_signal(cmd, sig, first, width, ranges.of(role), m, f"{role}_range" if role in "pvt" else "command")
        if reply is not None:
            mux = [s for s in reply.signals if s.is_multiplexer]
            if not mux or motor_id not in {i for s in reply.signals for i in (s.multiplexer_ids or [])}:
                raise self.fail(m.key_loc("reply"), f"drive '{name}': '{reply.name}' must be multiplexed by the motor id "
                                                    f"and have a page {motor_id}")
            for s in reply.signals:
                if s.multiplexer_ids and motor_id in s.multiplexer_ids:
                    layout = {r: (f, w) for r, f, w in ak_mit.REPLY_LAYOUT}
                    role = s.name.split("_")[0].lower()
                    if role in ("p", "v", "t"):
                        self.ak_signal(reply, s, *layout[role], ranges.of(role), m, f"{role}_range")
        torque = cmd.get_signal_by_name("T_ff")
        self.claim(cmd, torque, None, f"drive {name}", m.key_loc("output"))
        self.torque_unit(output, cmd, torque, m.key_loc("output"))
        return DriveBind(name, "ak_mit", output, cmd, "T_ff", None, reply, position, motor_id, ranges, key.loc)

    def ak_signal(self, msg: Any, sig: Any, first: int, width: int, rng: tuple[float, float], m: Map, key: str) -> None:
        assert self.dbc is not None
        where = self.dbc.signal_loc(msg.name, sig.name)
        start_msb = (first // 8) * 8 + 7 - (first % 8)  # DBC big-endian start bit: the MSB's position
        if sig.byte_order != "big_endian" or sig.start != start_msb or sig.length != width or sig.is_signed:
            self.errors.append(SpecError(where, f"{msg.name}.{sig.name} must be unsigned big-endian, start bit {start_msb}, "
                                                f"{width} bits, as the AK MIT layout has it"))
            return
        scale = (rng[1] - rng[0]) / ((1 << width) - 1)
        if not (math.isclose(sig.scale, scale, rel_tol=1e-12) and math.isclose(sig.offset, rng[0], rel_tol=1e-12, abs_tol=1e-12)):
            loc = m.key_loc(key) if key in m.entries else where
            self.errors.append(SpecError(loc, f"{msg.name}.{sig.name} codes [{sig.offset:g}, {sig.offset + sig.scale * ((1 << width) - 1):g}] "
                                              f"(scale {sig.scale!r}), but the drive's range is [{rng[0]:g}, {rng[1]:g}]"))

    def roles(self, section: str, node: Node, roles: tuple[str, ...], extra: tuple[str, ...]) -> tuple[RoleMessage, Map]:
        m = self.mapping(node, section, self.root.key_loc(section))
        self.keys(m, {"message", *roles, *extra}, section)
        msg = self.message(self.need(m, "message", section), section)
        sigs: dict[str, str] = {}
        for role in roles:
            rnode = self.need(m, role, section)
            sigs[role] = self.signal(msg, rnode, f"{section} {role}").name
        self.cycle(msg, m.key_loc("message"), section)
        return RoleMessage(msg, sigs), m

    def params(self, node: Node) -> tuple[RoleMessage, RoleMessage]:
        m = self.mapping(node, "params", self.root.key_loc("params"))
        self.keys(m, {"set", "ack", *PARAM_ROLES}, "params")
        set_msg = self.message(self.need(m, "set", "params"), "params set")
        ack_msg = self.message(self.need(m, "ack", "params"), "params ack")
        names = {r: self.text(self.need(m, r, "params"), f"params {r}") for r in PARAM_ROLES}
        out = []
        for msg, roles in ((set_msg, ("index", "value")), (ack_msg, PARAM_ROLES)):
            sigs = {}
            for r in roles:
                try:
                    sigs[r] = msg.get_signal_by_name(names[r]).name
                except KeyError:
                    raise self.fail(m.get(r).loc if m.get(r) else m.loc,  # type: ignore[union-attr]
                                    f"params {r}: message '{msg.name}' has no signal '{names[r]}'") from None
            self.cycle(msg, m.key_loc("set" if msg is set_msg else "ack"), "params")
            out.append(RoleMessage(msg, sigs))
        value = set_msg.get_signal_by_name(names["value"])
        vlo, vhi = signal_range(value)
        _, idx_hi = signal_range(set_msg.get_signal_by_name(names["index"]))
        if idx_hi < len(self.spec.params) - 1:
            self.errors.append(SpecError(m.key_loc("index"), f"params index holds up to {idx_hi:g}, the spec has {len(self.spec.params)} parameters"))
        for p in self.spec.params:
            if p.lo < vlo or p.hi > vhi:
                self.errors.append(SpecError(m.key_loc("value"), f"params value holds [{vlo:g}, {vhi:g}], "
                                                                 f"which cannot hold parameter '{p.name}' [{p.lo:g}, {p.hi:g}]"))
        return out[0], out[1]

    def status_machine(self, m: Map, msg: RoleMessage) -> ir.Machine:
        machines = {mm.name: mm for mm in self.spec.machines}
        node = m.get("machine")
        if node is None:
            return self.spec.machines[-1]
        name = self.text(node, "status machine")
        if name not in machines:
            raise self.fail(node.loc, f"status: '{name}' is not a machine of spec {self.spec.name} (machines: {', '.join(machines)})")
        mach = machines[name]
        _, hi = signal_range(msg.message.get_signal_by_name(msg.signals["gait_state"]))
        if hi < len(mach.states) - 1:
            self.errors.append(SpecError(m.key_loc("gait_state"), f"status gait_state holds up to {hi:g}, machine '{name}' has {len(mach.states)} states"))
        return mach

    def status_outputs(self, m: Map, st: RoleMessage) -> None:
        """`status.outputs`: spec outputs reported in the status, each on a signal of the status
        message whose range holds the output's declared range, in the output's unit."""
        node = m.get("outputs")
        if node is None:
            return
        outs = self.mapping(node, "status outputs", m.key_loc("outputs"))
        by_name = {o.name: o for o in self.spec.outputs}
        roles = {sig: role for role, sig in st.signals.items()}
        for name, (k, v) in outs.entries.items():
            try:
                if name not in by_name:
                    raise self.fail(k.loc, f"status outputs: '{name}' is not an output of spec {self.spec.name} "
                                           f"(outputs: {', '.join(by_name)})")
                out = by_name[name]
                sig = self.signal(st.message, v, f"status output '{name}'")
                if sig.name in roles:
                    raise self.fail(v.loc, f"status output '{name}': {st.message.name}.{sig.name} already carries the "
                                           f"status {roles[sig.name]}")
                if sig.is_multiplexer or sig.multiplexer_ids:
                    raise self.fail(v.loc, f"status output '{name}': {st.message.name}.{sig.name} is on a page of a "
                                           "multiplexed message: report outputs on plain signals")
                self.claim(st.message, sig, None, f"status output {name}", v.loc)
                self.output_fits(out, st.message, sig, v.loc)
                st.outputs[name] = sig.name
            except _Abort:
                continue

    def output_fits(self, out: ir.Output, msg: Any, sig: Any, loc: Loc) -> None:
        """A reported output's unit is its signal's, and the signal's [min, max] holds its range
        (the controller saturates to that range, so every value the output takes is representable)."""
        try:
            unit = parse_unit(sig.unit or "")
        except ValueError as exc:
            assert self.dbc is not None
            raise self.fail(self.dbc.signal_loc(msg.name, sig.name), f"bad unit '{sig.unit}' of {msg.name}.{sig.name}: {exc}") from None
        if unit != out.unit:
            raise self.fail(loc, f"status output '{out.name}' is in {fmt(out.unit)} but {msg.name}.{sig.name} is in {fmt(unit)}")
        lo, hi = signal_range(sig)
        eps = 1e-9 * max(1.0, abs(out.lo), abs(out.hi))
        if lo > out.lo + eps or hi < out.hi - eps:
            raise self.fail(loc, f"{msg.name}.{sig.name} holds [{lo:g}, {hi:g}], which cannot hold output "
                                 f"'{out.name}''s range [{out.lo:g}, {out.hi:g}]")

    def check_messages(self, b: CanBinding) -> None:
        """The DBC's side of the bound set: classic frames, one message per id, and signals
        whose declared range is ordered and codable in their bits (so saturating to it is safe)."""
        assert self.dbc is not None
        by_id: dict[int, str] = {}
        for m in self.dbc.db.messages:
            if m.frame_id in by_id:
                self.errors.append(SpecError(self.dbc.message_loc(m.name), f"message '{m.name}' has the id 0x{m.frame_id:X} "
                                                                          f"of message '{by_id[m.frame_id]}'"))
            by_id.setdefault(m.frame_id, m.name)
        for m in b.messages():
            if m.length > 8:
                self.errors.append(SpecError(self.dbc.message_loc(m.name), f"message '{m.name}' has {m.length} bytes: "
                                                                          "a classic CAN frame carries 8 at most"))
            for sig in m.signals:
                where = self.dbc.signal_loc(m.name, sig.name)
                if sig.minimum is not None and sig.maximum is not None and sig.minimum > sig.maximum:
                    self.errors.append(SpecError(where, f"{m.name}.{sig.name}: minimum {sig.minimum:g} is above maximum {sig.maximum:g}"))
                    continue
                rlo, rhi = raw_limits(sig)
                dlo, dhi = signal_range(sig)
                tol = abs(sig.scale) * 1e-6
                if dlo < rlo - tol or dhi > rhi + tol:
                    self.errors.append(SpecError(where, f"{m.name}.{sig.name}: its {sig.length} bits code [{rlo:g}, {rhi:g}] only, "
                                                        f"less than its declared range [{dlo:g}, {dhi:g}]"))

    def bus_load(self, b: CanBinding) -> None:
        loads = message_loads(b)
        share = load(loads, self.spec.rate_hz, b.bitrate)
        if share > LOAD_LIMIT:
            loc = b.locs.get("bitrate", self.root.loc)
            self.errors.append(SpecError(loc, f"bus load {100 * share:.1f} % at {self.spec.rate_hz:g} Hz on {b.bitrate // 1000} kbit/s "
                                              f"is above {100 * LOAD_LIMIT:.0f} %: this message set supports at most "
                                              f"{max_rate_hz(loads, b.bitrate):.0f} Hz (use fewer or slower frames)"))

    # ------------------------------------------------------------ the whole

    def run(self) -> CanBinding:
        root = self.root
        self.keys(root, TOP_KEYS, "CAN binding")
        ver = root.get("can")
        if not isinstance(ver, Scalar) or ver.value != 1:
            raise SpecError(ver.loc if ver else root.loc, "a CAN binding starts with 'can: 1'")
        self.dbc = self.load_dbc()
        bitrate = self.safe(self.bitrate, 1_000_000)
        sync = self.safe(lambda: self.sync_message(), None)
        inputs: dict[str, InputBind] = {}
        inode = root.get("inputs")
        if not isinstance(inode, Map):
            self.errors.append(SpecError(inode.loc if inode else root.loc, "a CAN binding needs 'inputs' (a mapping)"))
            inode = Map(loc=root.loc)
        for name, (k, v) in inode.entries.items():
            got = self.safe(lambda name=name, k=k, v=v: self.input(name, k, v), None)  # type: ignore[misc]
            if got is not None:
                inputs[name] = got
        for i in self.spec.inputs:
            if i.name not in inode.entries:
                self.errors.append(SpecError(root.key_loc("inputs") if "inputs" in root.entries else root.loc,
                                             f"input '{i.name}' is not bound to a CAN signal"))
        drives: list[DriveBind] = []
        dnode = root.get("drives")
        outputs_seen: dict[str, Loc] = {}
        if not isinstance(dnode, Map) or not dnode.entries:
            self.errors.append(SpecError(dnode.loc if dnode else root.loc, "a CAN binding needs 'drives' (a mapping of drive names)"))
        else:
            for name, (k, v) in dnode.entries.items():
                got_d = self.safe(lambda name=name, k=k, v=v: self.drive(name, k, v, outputs_seen), None)  # type: ignore[misc]
                if got_d is not None:
                    drives.append(got_d)
        status = self.safe(lambda: self.roles("status", self.need(root, "status", "CAN binding"), *ROLES["status"][1:]), None)
        machine = self.safe(lambda: self.status_machine(status[1], status[0]), None) if status else None
        if status:
            self.safe(lambda: self.status_outputs(status[1], status[0]), None)
        heartbeat = self.safe(lambda: self.roles("heartbeat", self.need(root, "heartbeat", "CAN binding"), *ROLES["heartbeat"][1:]), None)
        params = self.safe(lambda: self.params(self.need(root, "params", "CAN binding")), None)
        if self.errors or sync is None or status is None or machine is None or heartbeat is None or params is None:
            raise SpecErrors(self.errors) if len(self.errors) > 1 else self.errors[0]
        locs = {key: k.loc for key, (k, _) in root.entries.items()}
        b = CanBinding(self.spec, self.file, self.dbc, bitrate, sync, inputs, drives, status[0], machine, heartbeat[0],
                       params[0], params[1], self.warnings, locs)
        self.check_messages(b)
        if not self.errors:
            self.bus_load(b)
        if self.errors:
            raise SpecErrors(self.errors) if len(self.errors) > 1 else self.errors[0]
        return b

    def sync_message(self) -> Any:
        node = self.need(self.root, "sync", "CAN binding")
        msg = self.message(node, "sync")
        period = 1000.0 / self.spec.rate_hz
        if msg.cycle_time is None or abs(float(msg.cycle_time) - period) > 1e-9:
            raise self.fail(node.loc, f"sync: message '{msg.name}' has a cycle of {msg.cycle_time} ms, but the spec's tick is {period:g} ms")
        return msg

    def safe(self, fn: Any, default: Any) -> Any:
        try:
            return fn()
        except _Abort:
            return default


def message_loads(b: CanBinding) -> list[MessageLoad]:
    """The bound message set as the bus-load count sees it."""
    out = []
    for msg in b.messages():
        per_cycle = len(b.pages(msg))
        out.append(MessageLoad(msg.name, int(msg.frame_id), int(msg.length), bool(msg.is_extended_frame),
                               float(msg.cycle_time), per_cycle, b.cycle_ticks(msg) == 1))
    return out


def load_can_binding(spec: ir.Spec, path: str | Path) -> CanBinding:
    """Load and check a CAN binding for `spec`; raises SpecError / SpecErrors (located)."""
    file = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise SpecError(Loc(file, 1, 1), f"cannot read the CAN binding: {exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise undecodable(data, file, exc, "the CAN binding") from None
    root = load_yaml(text, file)
    if not isinstance(root, Map):
        raise SpecError(root.loc, "a CAN binding must be a mapping")
    return _Loader(spec, file, root).run()


