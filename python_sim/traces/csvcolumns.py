"""Streaming CSV reading into numeric column blocks, with located errors.

A trace can hold millions of rows: the file is read in chunks of rows and only the columns a
run needs are kept, each group of columns (an input's elements) as one array of its own type
(float32 for a float32 spec). A chunk of plain numbers is parsed by numpy in C; a chunk with
empty cells, quotes or a bad cell is parsed row by row, which is also what locates an error.

Rows are numbered as the file's lines: data row r (0-based) is line r + 2. Empty lines are
accepted at the end of the file only, so that this numbering holds.
"""

from __future__ import annotations

import csv
import io
import itertools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaitspec.errors import WARNING, Loc, SpecError, UsageError, render

CHUNK_ROWS = 1 << 16
_BOM = b"\xef\xbb\xbf"


def located(path: Path, line: int, col: int, message: str, line_text: str | None = None) -> SpecError:
    """A located error in a trace (FILE:LINE:COL, shown with the line and a caret)."""
    return SpecError(Loc(str(path), line, col), message, line_text)


def warning(path: Path, line: int, col: int, message: str) -> str:
    return render(Loc(str(path), line, col), WARNING, message)


@dataclass(frozen=True)
class Group:
    """Columns read together into one (rows, len(columns)) array."""

    columns: tuple[str, ...]
    dtype: type[np.floating]
    scale: float = 1.0


@dataclass
class Block:
    """A group's values; `present[r]` is False when a cell of row r is empty (None: all present)."""

    values: np.ndarray  # (rows, width)
    present: np.ndarray | None


class CsvColumns:
    """A CSV trace: its header at once, the columns on `read`."""

    def __init__(self, path: Path, warn: Callable[[str], None]) -> None:
        self.path = path
        try:
            with path.open("rb") as fh:
                first = fh.readline()
                self._lines = 1  # lines in the file, the header included: a bound on the rows
                last = b"\n"
                for buf in iter(lambda: fh.read(1 << 22), b""):
                    self._lines += buf.count(b"\n")
                    last = buf[-1:]
                self._lines += last != b"\n"
        except OSError as exc:
            raise UsageError(f"{path}: cannot read the trace: {exc.strerror or exc}") from None
        if first.startswith(_BOM):
            warn(warning(path, 1, 1, "the file starts with a UTF-8 byte order mark (BOM); it is skipped"))
            first = first[len(_BOM):]
        text = self._decode(first, 1).rstrip("\r\n")
        if not text.strip():
            raise located(path, 1, 1, "the trace is empty (the first line must be the header)")
        self.header = [h.strip() for h in self._cells(text, 1)]
        self._check_header(text)

    def _decode(self, raw: bytes, line: int) -> str:
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            col = len(raw[: exc.start].decode("utf-8", errors="replace")) + 1
            raise located(self.path, line, col, f"byte 0x{raw[exc.start]:02x} is not UTF-8 text "
                             "(save the trace as UTF-8)") from None

    def _check_header(self, text: str) -> None:
        if len(self.header) == 1:
            for sep, name in ((";", "semicolons (';')"), ("\t", "tabs")):
                if sep in text:
                    raise located(self.path, 1, text.index(sep) + 1, f"the header is separated by {name}: "
                                     "a trace is comma-separated, with a decimal point (export it with ',' "
                                     "as the separator)")
        seen: dict[str, int] = {}
        for c, name in enumerate(self.header):
            if name == "":
                raise located(self.path, 1, self._col(self.header, c), f"column {c + 1} has no name")
            if name in seen:
                raise located(self.path, 1, self._col(self.header, c), f"column '{name}' appears twice "
                                 f"in the header (columns {seen[name] + 1} and {c + 1})")
            seen[name] = c

    def _cells(self, line: str, lineno: int) -> list[str]:
        """The cells of one line (its line end removed)."""
        if "\r" in line:  # a bare CR would end the line for some readers and not for others
            raise located(self.path, lineno, line.index("\r") + 1, "a carriage return (CR) without a line feed: "
                             "a trace's lines end in LF or CR LF (convert the file's line ends)")
        try:
            return next(csv.reader([line]))
        except csv.Error as exc:  # a cell beyond the csv module's field limit
            raise located(self.path, lineno, 1, f"not a CSV line: {exc}") from None

    @staticmethod
    def _col(cells: list[str], c: int) -> int:
        """The 1-based character column of cell `c` in a line without quotes."""
        return 1 + sum(len(x) + 1 for x in cells[:c])

    # ------------------------------------------------------------ rows

    def read(self, groups: dict[str, Group]) -> tuple[int, dict[str, Block]]:
        """All data rows; the values of each group (scaled, then in its type)."""
        index = {h: c for c, h in enumerate(self.header)}
        picks = {g: [index[c] for c in grp.columns] for g, grp in groups.items()}
        capacity = max(self._lines - 1, 0)
        out = {g: np.empty((capacity, len(grp.columns)), dtype=grp.dtype) for g, grp in groups.items()}
        present: dict[str, np.ndarray] = {}
        rows = 0
        self._blank: int | None = None  # line of the first empty line after the last row
        with self.path.open("rb") as fh:
            fh.readline()  # the header
            while True:
                raw = list(itertools.islice(fh, CHUNK_ROWS))
                if not raw:
                    break
                chunk, ok = self._parse(raw, rows + 2)
                n = chunk.shape[0]
                for g, grp in groups.items():
                    block = chunk[:, picks[g]]
                    # a value beyond the type (1e39 in float32, or once scaled) is an infinite sample
                    with np.errstate(over="ignore", invalid="ignore"):
                        if grp.scale != 1.0:
                            block = block * grp.scale
                        out[g][rows:rows + n] = block
                    if ok is not None:
                        good = ok[:, picks[g]].all(axis=1)
                        if not good.all() or g in present:
                            if g not in present:
                                present[g] = np.ones(capacity, dtype=bool)
                            present[g][rows:rows + n] = good
                rows += n
        return rows, {g: Block(out[g][:rows], present[g][:rows] if g in present else None) for g in groups}

    def _parse(self, raw: list[bytes], first_line: int) -> tuple[np.ndarray, np.ndarray | None]:
        """A chunk of lines as (values, present); present is None when every cell has a value."""
        data = b"".join(raw)
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            for j, line in enumerate(raw):
                self._decode(line, first_line + j)
            raise
        # a bare CR (not before LF) goes row by row, which refuses it at its line; so do empty
        # lines only (numpy would warn that they hold no data)
        if (self._blank is None and '"' not in text and text.count("\r") == text.count("\r\n")
                and not text.isspace()):
            try:
                fast = np.loadtxt(io.StringIO(text), delimiter=",", dtype=np.float64, comments=None, ndmin=2)
            except ValueError:
                pass
            else:
                # numpy skips empty lines: a short result sends the chunk to the row-by-row reader
                if fast.shape == (len(raw), len(self.header)):
                    return fast, None
        return self._parse_rows([line.rstrip("\r") for line in text.split("\n")[:len(raw)]], first_line)

    def _parse_rows(self, lines: list[str], first_line: int) -> tuple[np.ndarray, np.ndarray]:
        width = len(self.header)
        vals = np.full((len(lines), width), np.nan)
        ok = np.zeros((len(lines), width), dtype=bool)
        n = 0
        for j, line in enumerate(lines):
            lineno = first_line + j
            if not line.strip():
                if self._blank is None:
                    self._blank = lineno
                continue
            if self._blank is not None:
                raise located(self.path, self._blank, 1, "an empty line among the rows "
                                 "(empty lines are accepted at the end of the file only)")
            cells = self._cells(line, lineno)
            if len(cells) != width:
                sep = " (the rows look separated by semicolons)" if len(cells) == 1 and ";" in line else ""
                raise located(self.path, lineno, 1, f"{len(cells)} cells, but the header has {width}{sep}")
            for c, cell in enumerate(cells):
                text = cell.strip()
                if text == "":
                    continue
                try:
                    vals[n, c] = float(text)
                except ValueError:
                    raise located(self.path, lineno, self._col(cells, c), f"column '{self.header[c]}': "
                                     f"'{text}' is not a number") from None
                ok[n, c] = True
            n += 1
        return vals[:n], ok[:n]
