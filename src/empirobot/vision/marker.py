"""The red gripper marker: a saturated red dot on the gripper tip, found in HSV.

Red wraps around hue 0 on OpenCV's 0..179 hue scale, so both ends are taken: hue <= 10 or
hue >= 170, with saturation >= 150 and value >= 100 (BGR (0, 0, 255) is H 0, S 255, V 255).
"""

from __future__ import annotations

import numpy as np

from empirobot.vision.threshold import check_image


def red_mask(
    image_bgr: np.ndarray, *, min_saturation: int = 150, min_value: int = 100
) -> np.ndarray:
    """uint8 (H, W) mask, 1 where the pixel is saturated red (both red hue ranges)."""
    import cv2

    image_bgr = check_image(image_bgr, "image_bgr")
    if image_bgr.ndim != 3:
        raise ValueError(f"image_bgr must be H x W x 3 (BGR), got shape {image_bgr.shape}")
    hsv = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV)
    low = cv2.inRange(hsv, (0, min_saturation, min_value), (10, 255, 255))
    high = cv2.inRange(hsv, (170, min_saturation, min_value), (179, 255, 255))
    return cv2.bitwise_or(low, high) // 255


def find_marker(
    image_bgr: np.ndarray,
    *,
    min_area: int = 3,
    max_area: int = 2000,
    min_saturation: int = 150,
    min_value: int = 100,
) -> tuple[float, float] | None:
    """Sub-pixel centroid (u, v) in pixels (x right, y down) of the largest saturated red
    region with min_area..max_area pixels; None when there is none (marker out of view)."""
    import cv2

    mask = red_mask(image_bgr, min_saturation=min_saturation, min_value=min_value)
    n, _, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    best, best_area = None, 0
    for k in range(1, n):
        area = int(stats[k, cv2.CC_STAT_AREA])
        if min_area <= area <= max_area and area > best_area:
            best, best_area = k, area
    if best is None:
        return None
    return float(centroids[best, 0]), float(centroids[best, 1])
