"""Render speed of the simulated camera: median frame time vs the 5 ms target.

Run: .venv/bin/python benchmarks/bench_render.py [--frames 300]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from empirobot.sim import SimCell

TARGET_MS = 5.0


def bench(frames: int) -> dict[str, float]:
    cell = SimCell(seed=0, with_c=True)
    results = {}
    for label in ("arm at home", "arm over A"):
        if label == "arm over A":
            cell.arm.move(cell.teacher.grasp_joints("A"))
        for _ in range(10):
            cell.camera.capture()
        times = []
        for _ in range(frames):
            t0 = time.perf_counter()
            cell.camera.capture()
            times.append(time.perf_counter() - t0)
        results[label] = float(np.median(times) * 1e3)
    return results


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=300)
    args = ap.parse_args()
    for label, ms in bench(args.frames).items():
        verdict = "OK" if ms <= TARGET_MS else "SLOWER than target"
        print(
            f"render 640x480, parts A+B+C, {label}: median {ms:.2f} ms "
            f"({verdict}, target {TARGET_MS} ms)"
        )


if __name__ == "__main__":
    main()
