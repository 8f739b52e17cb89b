"""The frames playback sends in SYNC mode, tick by tick, computed offline (no bus).

Playback sends, at tick k, the sensor frames of the inputs with a new sample (`frames_due`) at
their cycle times, then any injected frames, then the SYNC. An AK drive replies to each MIT
command of tick k-1 (and once when the bus comes up, and to the enter-motor-mode frame the
controller sends at start) with the trace's hip velocity and angle of tick k, before the SYNC of
tick k: in SYNC mode the controller commands every drive at every tick, so the replies are
known in advance. `SyncSchedule.tick(k)` is the whole list of frames that reach the controller
between SYNC k-1 and SYNC k, in the order playback sends them; `Playback` builds its frames
with the same methods, so there is one source for both.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

from gaitspec import ir
from gaitspec.sim.can.frames_due import new_samples, tick_values
from gaitspec.sim.traces.trace import Trace

Frame = tuple[int, bytes]


class SyncSchedule:
    def __init__(self, spec: ir.Spec, binding: Any, trace: Trace) -> None:
        self.spec, self.binding, self.trace = spec, binding, trace
        self.new = new_samples(spec, trace)
        self.ak = [d for d in binding.drives if d.protocol == "ak_mit"]
        self.ak_reply_ids = {int(d.reply.frame_id) for d in self.ak if d.reply is not None}

    # ------------------------------------------------------------ what playback sends

    def sensor_frames(self, k: int) -> list[Frame]:
        """Tick k's sensor frames, without the AK replies (those answer commands). A NaN cannot
        travel in an integer signal: an input with one is not sent that tick (it ages)."""
        values = {name: v for name, v in tick_values(self.spec, self.trace, k, self.new).items()
                  if not any(math.isnan(x) for x in (v if isinstance(v, list) else [v]))}
        return [(fid, data) for fid, data in self.binding.encode_inputs(values, k) if fid not in self.ak_reply_ids]

    def _reply_input(self, drive: Any) -> str | None:
        """The input an AK drive's reply carries (its page is the motor id)."""
        for b in self.binding.inputs.values():
            if drive.reply is not None and b.message.name == drive.reply.name and b.pages[0] == drive.motor_id:
                return str(b.input.name)
        return None

    def hip_angle_rad(self, drive: Any, k: int) -> float:
        """The trace's hip angle of the drive's side when it has one (a synthetic walk), else 0."""
        side = "l" if drive.output.name.endswith("_l") or drive.name == "left" else "r"
        angle = self.trace.reference.get(f"hip_angle_{side}_deg")
        if angle is None or angle[k] != angle[k]:
            return 0.0
        return math.radians(float(angle[k]))

    def drive_reply(self, drive: Any, k: int) -> Frame | None:
        """An AK drive's reply with the trace's hip velocity and angle at tick k (clamped to the
        trace); None when the trace has no new sample there (a dropout: the drive stays silent)."""
        name = self._reply_input(drive)
        if name is None:
            return None
        k = min(max(k, 0), self.trace.ticks - 1)
        v = float(self.trace.values[name][k])
        if math.isnan(v) or not self.new[name][k]:
            return None
        return self.binding.encode_drive_reply(drive.name, v, position=self.hip_angle_rad(drive, k))  # type: ignore[no-any-return]

    # ------------------------------------------------------------ SYNC mode, offline

    def replies_before(self, k: int) -> list[Frame]:
        """The AK replies that reach the controller before SYNC k: at tick 0 each drive's report
        when the bus comes up and its answer to enter-motor-mode, later its answer to the
        command of tick k-1."""
        out: list[Frame] = []
        for drive in self.ak:
            for _ in range(2 if k == 0 else 1):
                f = self.drive_reply(drive, k)
                if f is not None:
                    out.append(f)
        return out

    def tick(self, k: int, inject: Sequence[Frame] = ()) -> list[Frame]:
        """Every frame that reaches the controller between SYNC k-1 and SYNC k, SYNC k last."""
        return [*self.replies_before(k), *self.sensor_frames(k), *inject, self.binding.encode_sync()]

    def ticks(self, n: int | None = None, inject: Mapping[int, Sequence[Frame]] | None = None) -> Iterator[list[Frame]]:
        """The frames of ticks 0..n-1 (default: the whole trace)."""
        for k in range(self.trace.ticks if n is None else n):
            yield self.tick(k, (inject or {}).get(k, ()))
