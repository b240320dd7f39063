"""From a camera frame to the joint command: perceive, identify (ART-1), choose (rule 1
over the nets and the memory), against a 30 fps camera's frame period and against the
geometric baseline (eq. 10-11) on the same frames.

Run: .venv/bin/python benchmarks/bench_loop.py [--frames 200] [--seed 0]
Target (issue 6): median <= 3 ms on a 2-core machine.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from empirobot.learning.experiment import UNSEEN, Experiment, ExperimentSettings, scene_seed

TARGET_MS = 3.0
FRAME_PERIOD_MS = 1000.0 / 30.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=100, help="autonomous episodes first")
    args = ap.parse_args()

    exp = Experiment(ExperimentSettings(seed=args.seed, n_autonomous=args.episodes))
    exp.teach()
    exp.train()
    exp.autonomous()  # so rule 1 searches a memory of a realistic size
    robot = exp.robot
    frames = []
    for i in range(args.frames):
        exp.cell.reset(scene_seed(args.seed, UNSEEN, i))
        frames.append(exp.cell.camera.capture())
    geo = exp.controllers()["geometric_true"]

    def learned(frame: np.ndarray) -> None:
        robot.choose(robot.see(frame))

    def geometric(frame: np.ndarray) -> None:
        geo(robot.see(frame))

    def see_only(frame: np.ndarray) -> None:
        robot.see(frame)

    results = {}
    for name, fn in (("perceive + identify", see_only), ("learned robot", learned),
                     ("geometric baseline", geometric)):  # fmt: skip
        for f in frames[:10]:
            fn(f)  # warm up
        times = []
        for f in frames:
            t0 = time.perf_counter()
            fn(f)
            times.append((time.perf_counter() - t0) * 1000)
        results[name] = np.array(times)

    print(f"frame -> joint command, {len(frames)} frames, memory of {len(robot.memory)} outputs")
    print(f"{'':24s}{'median ms':>11s}{'p95 ms':>9s}")
    for name, t in results.items():
        print(f"{name:24s}{np.median(t):11.3f}{np.percentile(t, 95):9.3f}")
    med = float(np.median(results["learned robot"]))
    geo_med = float(np.median(results["geometric baseline"]))
    print(f"30 fps frame period      {FRAME_PERIOD_MS:11.3f}")
    print(
        f"learned robot: {med:.3f} ms median, target <= {TARGET_MS} ms:"
        f" {'met' if med <= TARGET_MS else 'NOT met'};"
        f" {FRAME_PERIOD_MS / med:.0f}x inside a 30 fps frame;"
        f" the geometric baseline takes {geo_med / med:.2f}x as long"
    )


if __name__ == "__main__":
    main()
