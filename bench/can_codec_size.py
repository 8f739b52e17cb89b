"""Size of the generated CAN codecs: the cantools pack/unpack (<spec>_dbc.c) and the glue
(<spec>_can.c) of the committed default binding, compiled for x86-64 and for the Cortex-M4F.

Bytes are the objects' text + data + bss (GNU size); the cantools codec covers every message of
the DBC, the glue only the bound ones. Run: `python bench/can_codec_size.py`.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GEN = ROOT / "generated_c"
CORE = ROOT / "hw_runtime" / "core"
TARGETS = {
    "x86-64 -O2": (["gcc"], ["-O2"], "size"),
    "x86-64 -Os": (["gcc"], ["-Os"], "size"),
    "Cortex-M4F -O2": (["arm-none-eabi-gcc"], ["-O2", "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"],
                       "arm-none-eabi-size"),
    "Cortex-M4F -Os": (["arm-none-eabi-gcc"], ["-Os", "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"],
                       "arm-none-eabi-size"),
}
SOURCES = ("carry_assist_dbc.c", "carry_assist_can.c")


def _size(tool: str, obj: Path) -> tuple[int, int, int]:
    out = subprocess.run([tool, str(obj)], capture_output=True, text=True, check=True).stdout.splitlines()[1].split()
    return int(out[0]), int(out[1]), int(out[2])


def main(argv: list[str] | None = None) -> int:
    del argv
    print(f"{'target':16s} {'object':22s} {'text':>7s} {'data':>5s} {'bss':>5s} {'lines':>6s}")
    with tempfile.TemporaryDirectory() as tmp:
        for target, (cc, flags, size_tool) in TARGETS.items():
            if shutil.which(cc[0]) is None:
                print(f"{target:16s} skipped: {cc[0]} not installed")
                continue
            for src in SOURCES:
                obj = Path(tmp) / (src[:-2] + ".o")
                subprocess.run([*cc, "-std=c99", "-ffp-contract=off", *flags, "-I", str(GEN), "-I", str(CORE), "-c",
                                str(GEN / src), "-o", str(obj)], check=True)
                text, data, bss = _size(size_tool, obj)
                lines = len((GEN / src).read_text().splitlines())
                print(f"{target:16s} {src:22s} {text:7d} {data:5d} {bss:5d} {lines:6d}")
    print("bytes of each object (text, data, bss); lines of the generated C")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
