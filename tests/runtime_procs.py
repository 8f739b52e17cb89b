"""Helpers of the runtime tests: compile C test programs with the runtime's flags, start a
process that prints `listening on WHERE`, and stop it with SIGTERM."""

from __future__ import annotations

import signal
import subprocess
from pathlib import Path

from gaitspec.backends.runtime_build import C_FLAGS, POSIX_FLAGS, RUNTIME_SRC

C_TESTS = Path(__file__).resolve().parent / "c"


def compile_with_linux_port(main: Path, out: Path) -> Path:
    """A program of the Linux port's transports and `main`, with the runtime's warnings."""
    linux = RUNTIME_SRC / "linux"
    srcs = [main, *(linux / n for n in ("gs_transport.c", "gs_socketcand.c", "gs_slcan.c", "gs_socketcan.c"))]
    cmd = ["cc", *C_FLAGS, *POSIX_FLAGS, f"-I{RUNTIME_SRC / 'core'}", f"-I{linux}", *map(str, srcs), "-o", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return out


class Proc:
    """A started process and where it listens (the rest of its `listening on` line)."""

    def __init__(self, argv: list[str]) -> None:
        self.p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert self.p.stdout is not None
        self.head: list[str] = []
        for line in self.p.stdout:
            self.head.append(line)
            if line.startswith("listening on "):
                self.where = line.split("listening on ", 1)[1].strip()
                return
        raise AssertionError(f"no `listening on` line: {self.head} {self.p.stderr.read() if self.p.stderr else ''}")

    @property
    def port(self) -> int:
        return int(self.where.rsplit(":", 1)[1])

    def stop(self, timeout: float = 10.0) -> tuple[int, str, str]:
        """SIGTERM, then (status, rest of stdout, stderr)."""
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGTERM)
        out, err = self.p.communicate(timeout=timeout)
        return self.p.returncode, out, err

    def kill(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
            self.p.communicate()
