"""Output files: written whole or not at all, bad paths refused before anything is written."""

from __future__ import annotations

import errno
from pathlib import Path

import pytest

from gaitspec.errors import UsageError
from gaitspec.outfiles import check_output_dir, check_output_file, replacing, write_files, write_text


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    out = tmp_path / "run.csv"
    out.write_text("old\n")
    with pytest.raises(UsageError, match=r"run\.csv: cannot write: No space left on device"), replacing(out) as tmp:
        tmp.write_text("half of the ne")
        raise OSError(errno.ENOSPC, "No space left on device")
    assert out.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]


def test_an_interrupted_write_leaves_nothing(tmp_path: Path) -> None:
    with pytest.raises(KeyboardInterrupt), replacing(tmp_path / "new.csv") as tmp:
        tmp.write_text("part")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_a_link_is_written_through_and_kept(tmp_path: Path) -> None:
    target = tmp_path / "target.md"
    target.write_text("old\n")
    link = tmp_path / "link.md"
    link.symlink_to(target)
    write_text(link, "new\n")
    assert link.is_symlink() and target.read_text() == "new\n"


def test_write_files_checks_every_folder_before_the_first_write(tmp_path: Path) -> None:
    (tmp_path / "blocker").write_text("a file\n")
    files = {tmp_path / "good" / "a.h": "a\n", tmp_path / "blocker" / "b.py": "b\n"}
    with pytest.raises(UsageError, match="blocker: not a folder"):
        write_files(files)
    assert not (tmp_path / "good").exists()
    written = write_files({tmp_path / "x" / "y" / "a.h": "a\n", tmp_path / "x" / "b.c": "b\n"})
    assert [p.read_text() for p in written] == ["a\n", "b\n"]


def test_paths_refused_with_their_reason(tmp_path: Path) -> None:
    f = tmp_path / "f"
    f.write_text("")
    with pytest.raises(UsageError, match="not a folder"):
        check_output_dir(f)
    with pytest.raises(UsageError, match="is a file, not a folder"):
        check_output_dir(f / "sub" / "deeper")
    with pytest.raises(UsageError, match="is a folder"):
        check_output_file(tmp_path)
    with pytest.raises(UsageError, match="no such folder"):
        check_output_file(tmp_path / "missing" / "x.csv")
    with pytest.raises(UsageError, match="No space left on device"):
        check_output_file("/dev/full")
    assert check_output_file("/dev/null") == Path("/dev/null")  # a device that takes writes is fine
    assert check_output_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # checking creates nothing
