"""Rendering speed: frames per second at 640x480 for a run's best, headless.

python -m benchmarks.render RUN_DIR [--width 640 --height 480 --frames 60]
"""

import argparse
import sys
import time
from pathlib import Path

from vsr_mj import render
from vsr_mj.system import gl
from vsr_mj.views import replay


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run", type=Path)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--frames", type=int, default=60)
    a = ap.parse_args(argv)
    rep = replay.replay(a.run)
    fr = render.FrameRenderer(rep, a.width, a.height)
    fr.frame(0)
    ks = [int(k) for k in range(0, len(rep.sides), max(1, len(rep.sides) // a.frames))][: a.frames]
    t = time.perf_counter()
    for k in ks:
        fr.frame(k)
    dt = time.perf_counter() - t
    fr.close()
    print(f"MUJOCO_GL={gl.BACKEND}: {len(ks) / dt:.1f} frames/s at {a.width}x{a.height} (with overlay)")


if __name__ == "__main__":
    sys.exit(main())
