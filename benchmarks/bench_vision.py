"""Speed of the vision front end on a 640 x 480 frame with two parts (issue 2).

Side by side, in one run: `perceive` (grey, binary, blobs, eq. (1)-(6), 80 x 80 patterns),
a bare OpenCV chain on the same frame (cvtColor + threshold + connectedComponentsWithStats
+ moments of each component), and the paper-style per-pixel double loop (all of eq. (1)-(6)
in pure Python). Targets: perceive <= 0.8 ms median, <= 0.75 x the bare chain, and >= 30 x
faster than the per-pixel loop. The loop's features are also checked against perceive's.

Run: .venv/bin/python benchmarks/bench_vision.py [--repeat 1000] [--frame PATH]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable
from importlib.resources import files
from pathlib import Path

import cv2
import numpy as np

from empirobot.vision import perceive, read_image

TARGET_MS = 0.8
TARGET_VS_BARE = 0.75
TARGET_VS_LOOP = 30.0
MIN_AREA = 20


def median_ms(fn: Callable[[], object], repeat: int, warmup: int = 20) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def bare_opencv_chain(frame: np.ndarray) -> list[dict[str, float]]:
    """cvtColor + threshold + connectedComponentsWithStats + moments of each component."""
    gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    _, binary = cv2.threshold(gray, 127, 1, cv2.THRESH_BINARY_INV)  # dark parts: grey < 128
    n, labels, stats, _ = cv2.connectedComponentsWithStats(binary, connectivity=8)
    out = []
    for k in range(1, n):
        x, y, w, h, area = stats[k]
        if area >= MIN_AREA:
            crop = (labels[y : y + h, x : x + w] == k).view(np.uint8)
            out.append(cv2.moments(crop, binaryImage=True))
    return out


def bare_steps_ms(frame: np.ndarray, repeat: int) -> float:
    """The bare chain's steps timed one at a time (warm inputs and outputs), summed."""
    gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    _, binary = cv2.threshold(gray, 127, 1, cv2.THRESH_BINARY_INV)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(binary, connectivity=8)

    def moments() -> None:
        for k in range(1, n):
            x, y, w, h, area = stats[k]
            if area >= MIN_AREA:
                cv2.moments((labels[y : y + h, x : x + w] == k).view(np.uint8), binaryImage=True)

    return (
        median_ms(lambda: cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY), repeat)
        + median_ms(lambda: cv2.threshold(gray, 127, 1, cv2.THRESH_BINARY_INV), repeat)
        + median_ms(lambda: cv2.connectedComponentsWithStats(binary, connectivity=8), repeat)
        + median_ms(moments, repeat)
    )


def paper_loop(frame: np.ndarray) -> list[dict[str, float]]:
    """The paper's per-pixel double loop in pure Python: BT.601 grey and the binary rule
    pixel by pixel (parts are grey < 128), 8-connected labels from OpenCV, then eq. (1)-(6)
    summed pixel by pixel for every part."""
    rows = frame.tolist()
    binary = [
        [round(0.114 * p[0] + 0.587 * p[1] + 0.299 * p[2]) < 128 for p in row] for row in rows
    ]
    n, labels = cv2.connectedComponents(np.array(binary, np.uint8), connectivity=8)
    lab = labels.tolist()
    A = [0] * n
    sx = [0] * n
    sy = [0] * n
    for y, row in enumerate(lab):
        for x, k in enumerate(row):
            if k:
                A[k] += 1
                sx[k] += x
                sy[k] += y
    kx = [sx[k] / A[k] if A[k] else 0.0 for k in range(n)]
    ky = [sy[k] / A[k] if A[k] else 0.0 for k in range(n)]
    Ix = [0.0] * n
    Iy = [0.0] * n
    Ixy = [0.0] * n
    for y, row in enumerate(lab):
        for x, k in enumerate(row):
            if k:
                dx, dy = x - kx[k], y - ky[k]
                Ix[k] += dy * dy
                Iy[k] += dx * dx
                Ixy[k] += dx * dy
    out = []
    for k in range(1, n):
        if A[k] >= MIN_AREA:
            ix, iy, ixy = Ix[k] / A[k], Iy[k] / A[k], Ixy[k] / A[k]
            theta = math.degrees(0.5 * math.atan2(2 * ixy, iy - ix))
            out.append(
                {
                    "area": A[k],
                    "kx": kx[k],
                    "ky": ky[k],
                    "ix": ix,
                    "iy": iy,
                    "ixy": ixy,
                    "theta_deg": theta,
                }
            )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1000, help="timed runs of the fast paths")
    parser.add_argument("--loop-repeat", type=int, default=3, help="timed runs of the loop")
    parser.add_argument("--frame", type=Path, default=None, help="a 640 x 480 BGR image")
    args = parser.parse_args()
    path = args.frame or Path(str(files("empirobot") / "data" / "sample_frame.png"))
    frame = read_image(path)

    p = perceive(frame, min_area=MIN_AREA)
    loop = sorted(paper_loop(frame), key=lambda f: -f["area"])
    worst = 0.0
    for blob, ref in zip(p.blobs, loop, strict=True):
        for key in ("kx", "ky", "ix", "iy", "ixy"):
            worst = max(worst, abs(getattr(blob, key) - ref[key]) / max(1.0, abs(ref[key])))
    same_area = [b.area for b in p.blobs] == [f["area"] for f in loop]

    t_perceive = median_ms(lambda: perceive(frame, min_area=MIN_AREA), args.repeat)
    t_rot = median_ms(
        lambda: perceive(frame, min_area=MIN_AREA, normalize_rotation=True), args.repeat
    )
    t_bare = median_ms(lambda: bare_opencv_chain(frame), args.repeat)
    t_bare_steps = bare_steps_ms(frame, args.repeat)
    t_loop = median_ms(lambda: paper_loop(frame), args.loop_repeat, warmup=0)

    h, w = frame.shape[:2]
    print(
        f"vision front end on {path.name} ({w} x {h}, {len(p.blobs)} parts), "
        f"cv2 {cv2.__version__}, {cv2.getNumThreads()} OpenCV threads"
    )
    print(f"{'':38} {'median ms':>10} {'vs perceive':>12}")
    rows = [
        ("perceive (80x80 patterns)", t_perceive),
        ("perceive, normalize_rotation=True", t_rot),
        ("bare OpenCV chain", t_bare),
        ("  its steps timed one by one (sum)", t_bare_steps),
        ("paper per-pixel loop (Python)", t_loop),
    ]
    for name, t in rows:
        print(f"{name:38} {t:10.3f} {t / t_perceive:11.2f}x")
    print("(the whole chain also pays page faults for its fresh frame-sized arrays; its steps")
    print(" timed one by one re-use warm memory. OpenCV's threaded calls slow down when the")
    print(" other core is busy: run on a quiet machine.)")
    print()
    checks = [
        (f"perceive median <= {TARGET_MS} ms", t_perceive, t_perceive <= TARGET_MS),
        (
            f"perceive / bare chain <= {TARGET_VS_BARE}",
            t_perceive / t_bare,
            t_perceive / t_bare <= TARGET_VS_BARE,
        ),
        (
            f"perceive / chain's steps <= {TARGET_VS_BARE}",
            t_perceive / t_bare_steps,
            t_perceive / t_bare_steps <= TARGET_VS_BARE,
        ),
        (
            f"loop / perceive >= {TARGET_VS_LOOP}",
            t_loop / t_perceive,
            t_loop / t_perceive >= TARGET_VS_LOOP,
        ),
    ]
    for name, value, ok in checks:
        print(f"target {name:36} {value:8.3f}  {'met' if ok else 'MISSED'}")
    print(
        f"features equal to the loop: areas {'equal' if same_area else 'DIFFER'}, "
        f"worst relative difference {worst:.1e}"
    )


if __name__ == "__main__":
    main()
