"""Make src/empirobot/data/sample_frame.png: the frame `empirobot identify` shows first.

A 640 x 480 BGR view straight down on a light table (a brightness gradient and a little
sensor noise) with two dark parts: A, a hammer (a handle with a wider head at one end),
turned by 30 degrees, and B, a square frame (a fixture with a square hole). Deterministic:
the same script always writes the same bytes.

    .venv/bin/python scripts/make_sample_frame.py [OUT.png]
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

from empirobot.modelfile import atomic_write_bytes

OUT = Path(__file__).resolve().parents[1] / "src" / "empirobot" / "data" / "sample_frame.png"
W, H = 640, 480
SUB = 16  # anti-aliased polygons: 4 bits of sub-pixel precision


def _polygon(points: np.ndarray, centre: tuple[float, float], angle_deg: float) -> np.ndarray:
    """Part outline (N, 2) in mm-free pixel units, turned by angle_deg (clockwise on the
    screen, y down) and moved to centre; fixed-point for cv2.fillPoly(shift=4)."""
    a = np.radians(angle_deg)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    p = points @ R.T + np.asarray(centre)
    return np.round(p * SUB).astype(np.int32)


def make_frame(seed: int = 2) -> np.ndarray:
    """The sample frame, BGR uint8 (480, 640, 3)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
    table = 180.0 + 45.0 * xx / W + 20.0 * yy / H  # light, brighter to the lower right
    img = np.stack([table - 6, table, table + 4], axis=-1)  # a warm white
    parts = np.zeros((H, W), np.uint8)
    # A: the hammer. Handle 110 x 18 px, head 32 x 60 px at the +x end.
    handle = np.array([[-70, -9], [40, -9], [40, 9], [-70, 9]], np.float64)
    head = np.array([[40, -30], [72, -30], [72, 30], [40, 30]], np.float64)
    for poly in (handle, head):
        cv2.fillPoly(parts, [_polygon(poly, (210, 250), 30.0)], 255, cv2.LINE_AA, shift=4)
    # B: the square frame, 120 px outside, 60 px hole.
    outer = np.array([[-60, -60], [60, -60], [60, 60], [-60, 60]], np.float64)
    inner = outer / 2
    cv2.fillPoly(parts, [_polygon(outer, (470, 220), 0.0)], 255, cv2.LINE_AA, shift=4)
    cv2.fillPoly(parts, [_polygon(inner, (470, 220), 0.0)], 0, cv2.LINE_AA, shift=4)
    cover = parts.astype(np.float64)[..., None] / 255.0
    dark = np.array([48.0, 52.0, 56.0])  # dark grey parts
    img = img * (1 - cover) + dark * cover
    img += rng.normal(0.0, 3.0, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else OUT
    ok, png = cv2.imencode(".png", make_frame())
    if not ok:
        raise RuntimeError("PNG encoding failed")
    atomic_write_bytes(out, png.tobytes())
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
