"""Pictures of what vision saw: the binary image with each blob's outline, centroid and
principal axis (the paper's Fig. 2)."""

from __future__ import annotations

import math

import numpy as np

from empirobot.vision.perceive import Percept

OUTLINE_BGR = (0, 200, 0)
CENTROID_BGR = (0, 0, 255)
AXIS_BGR = (255, 128, 0)
HEADING_BGR = (0, 200, 255)
LABEL_BGR = (0, 200, 255)
_SHIFT = 4  # sub-pixel drawing: coordinates in 1/16 pixel


def _fixed(x: float, y: float) -> tuple[int, int]:
    return round(x * (1 << _SHIFT)), round(y * (1 << _SHIFT))


def draw_blobs(binary_or_image: np.ndarray, percept: Percept) -> np.ndarray:
    """A BGR uint8 (H, W, 3) picture of `percept`'s blobs drawn over `binary_or_image`.

    binary_or_image: the binary image (bool or uint8 H x W; non-zero = object, drawn white
    on black) or a BGR frame (H x W x 3, drawn as it is). Each blob gets its outline
    (green), its centroid (a red cross) and, when theta is defined, its principal axis (blue,
    +-2 standard deviations along the major axis) with a yellow dot at the heading end, and
    its number in `percept.blobs` (from 1) above its box.
    """
    import cv2

    img = np.asarray(binary_or_image)
    if img.ndim == 2:
        canvas = np.where(img != 0, np.uint8(255), np.uint8(0)).astype(np.uint8)
        canvas = cv2.cvtColor(canvas, cv2.COLOR_GRAY2BGR)
    elif img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8:
        canvas = img.copy()
    else:
        raise ValueError(f"expected a binary H x W or a BGR H x W x 3 uint8 image, got {img.shape}")
    for number, b in enumerate(percept.blobs, start=1):
        x, y = b.bbox[:2]
        contours, _ = cv2.findContours(
            np.ascontiguousarray(b.mask, dtype=np.uint8),
            cv2.RETR_CCOMP,
            cv2.CHAIN_APPROX_NONE,
            offset=(x, y),
        )
        cv2.drawContours(canvas, contours, -1, OUTLINE_BGR, 2, cv2.LINE_8)
        if b.theta_defined and b.elongation >= 0.05:  # a square's axis is noise
            t = math.radians(b.theta_deg)
            spread = 0.5 * (b.ix + b.iy) + math.hypot(0.5 * (b.iy - b.ix), b.ixy)
            half = 2.0 * math.sqrt(spread)
            dx, dy = half * math.cos(t), half * math.sin(t)
            p0 = _fixed(b.kx - dx, b.ky - dy)
            p1 = _fixed(b.kx + dx, b.ky + dy)
            cv2.line(canvas, p0, p1, AXIS_BGR, 2, cv2.LINE_AA, _SHIFT)
            if not math.isnan(b.heading_deg):
                h = math.radians(b.heading_deg)
                tip = _fixed(b.kx + half * math.cos(h), b.ky + half * math.sin(h))
                cv2.circle(canvas, tip, 3 << _SHIFT, HEADING_BGR, -1, cv2.LINE_AA, _SHIFT)
        c = _fixed(b.kx, b.ky)
        arm = 6 << _SHIFT
        cv2.line(
            canvas, (c[0] - arm, c[1]), (c[0] + arm, c[1]), CENTROID_BGR, 2, cv2.LINE_AA, _SHIFT
        )
        cv2.line(
            canvas, (c[0], c[1] - arm), (c[0], c[1] + arm), CENTROID_BGR, 2, cv2.LINE_AA, _SHIFT
        )
        label = (int(b.bbox[0]), max(12, int(b.bbox[1]) - 4))
        cv2.putText(
            canvas, str(number), label, cv2.FONT_HERSHEY_SIMPLEX, 0.5, LABEL_BGR, 1, cv2.LINE_AA
        )
    return canvas
