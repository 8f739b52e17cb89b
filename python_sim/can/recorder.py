"""Every frame on the bus, sent and received, into a python-can log (.blf, .log, .asc, ...).

Frames are stamped with this node's monotonic clock (seconds since the run started) and keep
their direction (`is_rx`), so a log reads back in the order the node saw the bus.
"""

from __future__ import annotations

from pathlib import Path
from types import TracebackType

import can

from gaitspec.errors import UsageError
from gaitspec.sim.can.bus import stamped

LOG_SUFFIXES = (".blf", ".log", ".asc", ".csv", ".trc")


class Recorder:
    """`record(msg, rx=...)` for each frame; a context manager that closes the log file."""

    def __init__(self, path: str | Path | None, t0_ns: int = 0) -> None:
        self.t0_ns = t0_ns
        self.count = 0
        self._logger: can.Listener | None = None
        if path is not None:
            p = Path(path)
            if p.suffix.lower() not in LOG_SUFFIXES:
                raise UsageError(f"{p}: a bus log must end in one of {', '.join(LOG_SUFFIXES)}")
            try:
                self._logger = can.Logger(str(p))
            except OSError as exc:
                raise UsageError(f"{p}: cannot write the bus log: {exc}") from None

    def record(self, msg: can.Message, *, rx: bool) -> None:
        if self._logger is not None:
            self._logger.on_message_received(stamped(msg, self.t0_ns, rx=rx))
            self.count += 1

    def close(self) -> None:
        if self._logger is not None:
            self._logger.stop()
            self._logger = None

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def read_log(path: str | Path) -> list[can.Message]:
    """The frames of a python-can log, in file order."""
    p = Path(path)
    if not p.exists():
        raise UsageError(f"{p}: no such bus log")
    try:
        return list(can.LogReader(str(p)))
    except (ValueError, OSError, can.CanError) as exc:
        raise UsageError(f"{p}: cannot read the bus log: {exc}") from None
