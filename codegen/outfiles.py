"""Output paths, checked before any work starts, and files written whole or not at all.

A bad output path (a missing folder, a folder where a file goes, a file where a folder goes, a
device that refuses writes such as /dev/full) is a UsageError naming the path, raised before
anything is computed or written. Regular files are written to a temporary sibling and renamed
into place, so a failure part-way (a full disk) leaves the old file, or none, never half a file.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path

from .errors import UsageError


def _why(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _nearest_existing(p: Path) -> Path:
    q = p.absolute()
    while not q.exists() and q != q.parent:
        q = q.parent
    return q


def check_output_dir(path: str | Path, what: str = "output folder") -> Path:
    """A folder that output will go into: an existing folder, or one that can be created
    (everything above it that exists is a writable folder). Nothing is created here."""
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise UsageError(f"{p}: not a folder (the {what} must be a folder)")
        if not os.access(p, os.W_OK | os.X_OK):
            raise UsageError(f"{p}: the {what} is not writable")
        return p
    base = _nearest_existing(p)
    if not base.is_dir():
        raise UsageError(f"{p}: cannot create the {what}: {base} is a file, not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise UsageError(f"{p}: cannot create the {what}: {base} is not writable")
    return p


def check_output_file(path: str | Path, what: str = "output file") -> Path:
    """A file that output will go to: its folder exists, it is not a folder, and it takes
    writes (a device such as /dev/full is tried with an empty write, which it refuses)."""
    p = Path(path)
    if p.is_dir():
        raise UsageError(f"{p}: is a folder (the {what} must be a file)")
    parent = p.parent
    if not parent.exists():
        raise UsageError(f"{p}: no such folder: {parent}")
    if not parent.is_dir():
        raise UsageError(f"{p}: {parent} is not a folder")
    if p.exists() and not stat.S_ISREG(p.stat().st_mode):
        try:
            fd = os.open(p, os.O_WRONLY | os.O_NONBLOCK)
            try:
                os.write(fd, b"")
            finally:
                os.close(fd)
        except OSError as exc:
            raise UsageError(f"{p}: cannot write the {what}: {_why(exc)}") from None
    elif not os.access(p if p.exists() else parent, os.W_OK):
        raise UsageError(f"{p}: the {what} is not writable")
    return p


@contextlib.contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """Yield the path to write instead of `path`; on success it becomes `path`, on failure it
    goes. A device or pipe (not a regular file) is written directly: it has no 'half a file'."""
    p = Path(path)
    if p.exists() and not stat.S_ISREG(p.stat().st_mode):
        try:
            yield p
        except OSError as exc:
            raise UsageError(f"{p}: cannot write: {_why(exc)}") from None
        return
    if p.is_symlink():
        p = p.resolve()  # write where the link points, and keep the link
    fd, tmp_name = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".part", dir=p.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        if p.exists():
            os.chmod(tmp, stat.S_IMODE(p.stat().st_mode))
        else:
            os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, p)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise UsageError(f"{p}: cannot write: {_why(exc)}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text(path: str | Path, text: str) -> Path:
    """Write one text file whole (UTF-8)."""
    with replacing(path) as tmp, open(tmp, "w", encoding="utf-8", newline="") as fh:
        fh.write(text)
        fh.flush()
        if stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
            os.fsync(fh.fileno())
    return Path(path)


def write_files(files: Mapping[Path, str]) -> list[Path]:
    """Write every file of `files` (path -> text), creating their folders; each file whole.

    Every folder is checked first and every text is already computed, so a bad path writes
    nothing; a write that fails part-way (a full disk) keeps the files it had not reached."""
    for p in files:
        check_output_dir(p.parent)
        if p.parent.exists():
            check_output_file(p)
    written: list[Path] = []
    for p, text in files.items():
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UsageError(f"{p.parent}: cannot create the folder: {_why(exc)}") from None
        written.append(write_text(p, text))
    return written
