"""All benchmarks, one table each: `python bench`.

- step cost: callgrind instructions per tick, generated C step against a hand-written one;
- M4F cost: QEMU instructions per tick of the generated step on a Cortex-M4F, and its size;
- CAN codec size: the cantools pack/unpack and the CAN glue, x86-64 and Cortex-M4F objects;
- detection accuracy of the three frameworks on the bundled recordings;
- C runtime: frame loss and latency of each transport over loopback, SYNC and timer ticks.

Instruction counts and ratios measured in the same run are the figures to quote; wall-clock
times on a shared machine are not.
"""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

status = 0
for script in ("step_cost.py", "m4f_cost.py", "can_codec_size.py", "accuracy.py", "runtime_latency.py"):
    print(f"## {script.removesuffix('.py').replace('_', ' ')}\n", flush=True)
    sys.argv = [str(HERE / script)]
    status |= runpy.run_path(str(HERE / script), run_name="bench")["main"]()
    print(flush=True)
sys.exit(status)
