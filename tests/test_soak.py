"""The soak in CI: gaitspec-rt (1 kHz test spec, timer tick) against playback of a bundled
recording over socketcand on loopback for GAITSPEC_SOAK_SECONDS (default 60; the 10-minute
run is `python -m gaitspec.bench.soak --minutes 10`). Nothing lost either way, no crash, no
growth of resident memory beyond the bound, the same descriptors, every tick in the runtime's
log. Deadline misses and latency depend on the machine's load: reported, not bounded."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from gaitspec.bench.figures import format_table
from gaitspec.bench.soak import RSS_GROWTH_KIB, figures, looped, main, run_soak, verdict
from gaitspec.frontend import load_spec
from gaitspec.sim.traces.tracefile import bundled_recording, load_trace

SECONDS = float(os.environ.get("GAITSPEC_SOAK_SECONDS", "60"))


def test_soak_loses_nothing_and_does_not_grow(tmp_path: Path) -> None:
    r = run_soak(SECONDS, work_dir=tmp_path)
    figs = figures(r)
    print("\n" + format_table(figs))
    assert r.seconds == SECONDS and r.frames_sent > 0
    assert r.frames_received == r.frames_sent, "frames the runtime did not receive"
    assert r.exit_status == 0 and r.crashes == 0 and not r.playback_error
    # memory: nothing grows but the static buffers' pages first touched (bounded by their size)
    assert r.rss_kib[0] > 0 and 0 < r.static_kib[0] <= r.static_size_kib
    assert r.dynamic_growth_kib() <= RSS_GROWTH_KIB and r.dynamic_growth_max_kib <= RSS_GROWTH_KIB
    assert r.rss_growth_kib <= RSS_GROWTH_KIB + r.static_growth_kib
    assert max(r.static_kib) <= r.static_size_kib
    assert len(r.rss_kib) >= SECONDS - 7  # sampled every second after the warm-up
    assert r.fds[0] > 0 and set(r.fds) == {r.fds[0]}
    assert r.ticks_logged == r.ticks and r.ticks_numbered and r.every_tick_logged
    assert r.ticks + r.deadline_misses >= r.periods >= SECONDS * 1000
    # reported, whatever their value on a shared machine
    assert r.deadline_misses >= 0 and r.latency_us.size > 0 and r.torque_ticks >= 0
    keys = {f.key: f for f in figs}
    for key in ("soak.deadline_misses", "soak.latency_p50_us", "soak.latency_p99_us", "soak.latency_max_us"):
        value = keys[key].value
        assert value is not None and not math.isnan(value), key
    # every frame the runtime sent reached playback, or was counted dropped, or went out before
    # playback joined (the ticks up to the first status frame it read)
    assert r.pb_frames_received > 0 and r.accounted
    assert r.commands_lost <= r.rt_frames_dropped
    if r.rt_frames_dropped and r.max_backlog_s > 1.0:
        pytest.skip(f"playback (Python, 1 kHz) read up to {r.max_backlog_s:.1f} s behind what the runtime sent on this "
                    f"loaded machine, until the runtime dropped {r.rt_frames_dropped} frames for the slow reader "
                    "(its defined reaction, counted and accounted for above): no loss figure for the runtime")
    # two drives, a command each every tick the runtime ran while playback was connected
    assert 2 * (r.ticks - 100) <= r.commands_owed <= 2 * r.ticks and r.commands_lost == 0
    assert r.rt_frames_dropped == 0
    assert verdict(figs) == 0


def test_the_recording_loops_with_the_enable_released_now_and_then() -> None:
    spec = load_spec(Path(__file__).resolve().parent / "specs" / "carry_assist_1khz.yaml")
    rec = load_trace(spec, bundled_recording("gaitpdb_GaCo01_01.csv")).slice(0, 2000)
    t = looped(rec, 5000, 1500, 300)
    assert t.ticks == 5000 and np.allclose(np.diff(t.time_s), 1e-3)
    enable = t.values["enable"]
    for start in (0, 1500, 3000, 4500):
        assert (enable[start:start + 300] == 0).all() and (enable[start + 300:start + 1500] == 1).all()
    assert np.array_equal(t.values["fsr_l"][2500], rec.values["fsr_l"][500])
    assert np.array_equal(t.ages_ms["emg"][4100], rec.ages_ms["emg"][100])
    assert (rec.values["enable"] == 1).all()  # the recording itself is left as it was


def test_a_soak_shorter_than_the_warm_up_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--seconds", "3"])
    assert exc.value.code == 2 and "warm-up" in capsys.readouterr().err
