"""Located diagnostics: every spec error names FILE:LINE:COL and what is wrong."""

from __future__ import annotations

from dataclasses import dataclass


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


class SpecError(Exception):
    """A malformed spec. The CLI prints it as `FILE:LINE:COL: message` and exits with 2."""

    def __init__(self, loc: Loc | None, message: str) -> None:
        super().__init__(message)
        self.loc = loc
        self.message = message

    def __str__(self) -> str:
        return f"{self.loc}: {self.message}" if self.loc else self.message


class SpecErrors(Exception):
    """Several independent spec errors, reported together."""

    def __init__(self, errors: list[SpecError]) -> None:
        super().__init__("\n".join(str(e) for e in errors))
        self.errors = errors


class UsageError(Exception):
    """A bad command-line value or data file (not a spec error); exit status 2."""
