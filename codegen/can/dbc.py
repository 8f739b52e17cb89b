"""Loading a DBC with cantools, and the source location of each message and signal in it.

cantools keeps no line numbers, so the DBC text is scanned once for the `BO_` and `SG_`
lines: a check that finds fault with a message or signal can then name FILE:LINE:COL in the
DBC itself. A DBC that cantools cannot parse is a located error, never a traceback.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cantools

from gaitspec.errors import Loc, SpecError

_BO = re.compile(r"^BO_\s+(\d+)\s+(\w+)\s*:")
_SG = re.compile(r"^(\s*)SG_\s+(\w+)")
_SYNTAX = re.compile(r"line (\d+), column (\d+)")


@dataclass
class Dbc:
    """A parsed DBC: the cantools database and where each message and signal is written."""

    db: Any  # cantools.database.can.Database
    file: str
    message_locs: dict[str, Loc] = field(default_factory=dict)
    signal_locs: dict[tuple[str, str], Loc] = field(default_factory=dict)

    def message_loc(self, message: str) -> Loc:
        return self.message_locs.get(message, Loc(self.file, 1, 1))

    def signal_loc(self, message: str, signal: str) -> Loc:
        return self.signal_locs.get((message, signal), self.message_loc(message))

    def message(self, name: str) -> Any | None:
        try:
            return self.db.get_message_by_name(name)
        except KeyError:
            return None


def _scan(text: str, file: str) -> tuple[dict[str, Loc], dict[tuple[str, str], Loc]]:
    messages: dict[str, Loc] = {}
    signals: dict[tuple[str, str], Loc] = {}
    current: str | None = None
    for number, line in enumerate(text.splitlines(), start=1):
        if m := _BO.match(line):
            current = m.group(2)
            messages[current] = Loc(file, number, line.index(current) + 1)
        elif (s := _SG.match(line)) and current is not None:
            signals[(current, s.group(2))] = Loc(file, number, line.index(s.group(2), len(s.group(1))) + 1)
        elif line and not line[0].isspace():
            current = None  # a signal line belongs to the message block above it
    return messages, signals


def load_dbc(path: str | Path) -> Dbc:
    """Parse a DBC file; a file that cannot be read or parsed raises a located SpecError."""
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(Loc(file, 1, 1), f"cannot read the DBC: {exc}") from None
    try:
        db = cantools.database.load_string(text, database_format="dbc")
    except Exception as exc:  # cantools raises its own errors and, on odd input, plain ones
        found = _SYNTAX.search(str(exc))
        loc = Loc(file, int(found.group(1)), int(found.group(2))) if found else Loc(file, 1, 1)
        raise SpecError(loc, f"the DBC does not parse: {str(exc).splitlines()[0]}") from None
    messages, signals = _scan(text, file)
    return Dbc(db, file, messages, signals)


def raw_limits(sig: Any) -> tuple[float, float]:
    """The physical values the signal's raw bits can code (ignoring its declared [min, max])."""
    if sig.is_float:
        lim = 3.4028234663852886e38 if sig.length == 32 else 1.7976931348623157e308
        return -lim, lim
    if sig.is_signed:
        lo_raw, hi_raw = -(1 << (sig.length - 1)), (1 << (sig.length - 1)) - 1
    else:
        lo_raw, hi_raw = 0, (1 << sig.length) - 1
    a, b = lo_raw * sig.scale + sig.offset, hi_raw * sig.scale + sig.offset
    return min(a, b), max(a, b)


def signal_range(sig: Any) -> tuple[float, float]:
    """The signal's declared [min, max], or what its raw bits code when the DBC gives none."""
    lo, hi = raw_limits(sig)
    return (float(sig.minimum) if sig.minimum is not None else lo, float(sig.maximum) if sig.maximum is not None else hi)
