"""Located diagnostics: every spec error names FILE:LINE:COL, its severity and what is wrong.

A diagnostic prints as a compiler's does (clang, rustc): the header line
`FILE:LINE:COL: error: message`, then the source line and a caret under the column.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

ERROR, WARNING = "error", "warning"


@dataclass(frozen=True)
class Loc:
    """A position in a spec file (1-based line and column)."""

    file: str
    line: int
    col: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"

    def shifted(self, offset: int) -> Loc:
        """The location `offset` characters further on the same line."""
        return Loc(self.file, self.line, self.col + offset)


def source_line(file: str, line: int) -> str | None:
    """Line `line` (1-based) of a text file, or None when it cannot be read."""
    try:
        with Path(file).open(encoding="utf-8", errors="replace", newline="") as f:
            for number, text in enumerate(f, start=1):
                if number == line:
                    return text.rstrip("\r\n")
    except OSError:
        return None
    return None


def render(loc: Loc | None, severity: str, message: str, line_text: str | None = None) -> str:
    """`FILE:LINE:COL: severity: message`, with the source line and a caret when known."""
    # one line each: a newline (or another control character) quoted from the input is escaped
    message = "".join(c if c.isprintable() or c == "\t" else repr(c)[1:-1] for c in message)
    if loc is None:
        return f"{severity}: {message}"
    head = f"{loc}: {severity}: {message}"
    if line_text is None or loc.line < 1:
        return head
    # The caret line repeats the tabs of the source so that it stays under the column.
    lead = "".join(ch if ch == "\t" else " " for ch in line_text[: max(loc.col - 1, 0)])
    return f"{head}\n  {line_text}\n  {lead}^"


class SpecError(Exception):
    """A malformed spec. `str()` is `FILE:LINE:COL: message`; the CLI prints `render()`
    (with the severity, the source line and a caret) and exits with 2."""

    severity = ERROR

    def __init__(self, loc: Loc | None, message: str, line_text: str | None = None) -> None:
        super().__init__(message)
        self.loc = loc
        self.message = message
        self.line_text = line_text  # the source line, when the reader already holds it

    def __str__(self) -> str:
        return f"{self.loc}: {self.message}" if self.loc else self.message

    def render(self) -> str:
        text = self.line_text
        if text is None and self.loc is not None:
            text = source_line(self.loc.file, self.loc.line)
        return render(self.loc, self.severity, self.message, text)


class SpecErrors(Exception):
    """Several independent spec errors, reported together."""

    def __init__(self, errors: list[SpecError]) -> None:
        super().__init__("\n".join(str(e) for e in errors))
        self.errors = errors

    def render(self) -> str:
        return "\n".join(e.render() for e in self.errors)


class UsageError(Exception):
    """A bad command-line value or data file (not a spec error); exit status 2."""


def undecodable(data: bytes, path: str, exc: UnicodeDecodeError, what: str) -> SpecError:
    """The error for the first byte of `data` that is not UTF-8, at its line and column."""
    line_start = data.rfind(b"\n", 0, exc.start) + 1
    line = data.count(b"\n", 0, exc.start) + 1
    col = len(data[line_start:exc.start].decode("utf-8", errors="replace")) + 1
    shown = data[line_start:data.find(b"\n", exc.start) if b"\n" in data[exc.start:] else len(data)]
    return SpecError(Loc(path, line, col),
                     f"{what} is not UTF-8: byte 0x{data[exc.start]:02X} cannot be decoded (save the file as UTF-8)",
                     shown.decode("utf-8", errors="replace"))
