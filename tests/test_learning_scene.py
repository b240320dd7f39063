"""Camera tests of an episode on generated frames."""

import cv2
import numpy as np

from empirobot.learning.scene import (
    left_its_place,
    placed_on,
)
from empirobot.vision.perceive import perceive


def frame(parts: list[np.ndarray]) -> np.ndarray:
    img = np.full((480, 640, 3), 220, np.uint8)
    for poly in parts:
        cv2.fillPoly(img, [poly.astype(np.int32)], (30, 30, 30))
    return img


def rect(cx: float, cy: float, w: float, h: float) -> np.ndarray:
    return np.array(
        [
            [cx - w / 2, cy - h / 2],
            [cx + w / 2, cy - h / 2],
            [cx + w / 2, cy + h / 2],
            [cx - w / 2, cy + h / 2],
        ]
    )


def test_left_its_place() -> None:
    a = rect(200, 200, 60, 14)
    b = rect(450, 250, 80, 80)
    before = perceive(frame([a, b]))
    blob_a = before.blobs[1]
    assert not left_its_place(blob_a, before)
    moved = perceive(frame([rect(300, 300, 60, 14), b]))
    assert left_its_place(blob_a, moved)
    gone = perceive(frame([b]))
    assert left_its_place(blob_a, gone)


def test_placed_on_measures_distance_to_target() -> None:
    outer, hole = rect(400, 250, 160, 160), rect(400, 250, 120, 120)
    img = frame([outer])
    cv2.fillPoly(img, [hole.astype(np.int32)], (220, 220, 220))
    base = perceive(img).blobs[0]
    cv2.fillPoly(img, [rect(405, 250, 60, 14).astype(np.int32)], (30, 30, 30))
    seen = perceive(img)
    centre = lambda blob: np.array([blob.kx, blob.ky])  # noqa: E731
    found, dist = placed_on(seen, base, 60 * 14, centre, np.array([base.kx, base.ky]))
    assert found and abs(dist - 5.0) < 0.6
    found, dist = placed_on(perceive(frame([outer])), base, 60 * 14, centre, np.zeros(2))
    assert not found and dist == float("inf")
