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

    image_bgr = _check_bgr(image_bgr)
    hsv = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV)
    low = cv2.inRange(hsv, (0, min_saturation, min_value), (10, 255, 255))
    high = cv2.inRange(hsv, (170, min_saturation, min_value), (179, 255, 255))
    return cv2.threshold(cv2.bitwise_or(low, high), 0, 1, cv2.THRESH_BINARY)[1]


def find_marker(
    image_bgr: np.ndarray,
    *,
    min_area: int = 3,
    max_area: int = 2000,
    min_saturation: int = 150,
    min_value: int = 100,
) -> tuple[float, float] | None:
    """Sub-pixel centroid (u, v) in pixels (x right, y down, full-image coordinates) of the
    largest saturated red region with min_area..max_area pixels; None when there is none
    (the marker is out of view).

    Speed: red is first looked for only on the pixels whose x + y is even (of two pixels
    side by side, one is such a pixel, so any red region with two side-by-side pixels is
    seen, away from an odd-sized image's last row and column; a lone red pixel or a purely
    diagonal chain may be missed), then measured exactly
    at full resolution in a box around what was found, grown until no red region crosses
    its edge.
    """
    import cv2

    image_bgr = _check_bgr(image_bgr)
    H, W = image_bgr.shape[:2]
    # Look on the pixels with x + y even: (even, even) and (odd, odd).
    x0 = y0 = x1 = y1 = None
    for offset in (0, 1):
        gh, gw = (H - offset) // 2, (W - offset) // 2
        if gh == 0 or gw == 0:
            continue
        # nearest-neighbour halving picks pixels (offset + 2i, offset + 2j), fast
        view = image_bgr[offset : offset + 2 * gh, offset : offset + 2 * gw]
        grid = cv2.resize(view, (gw, gh), interpolation=cv2.INTER_NEAREST)
        coarse = red_mask(grid, min_saturation=min_saturation, min_value=min_value)
        x, y, w, h = cv2.boundingRect(coarse)
        if w and h:
            bx0, by0 = 2 * x + offset, 2 * y + offset
            bx1, by1 = 2 * (x + w - 1) + offset + 1, 2 * (y + h - 1) + offset + 1
            x0 = bx0 if x0 is None else min(x0, bx0)
            y0 = by0 if y0 is None else min(y0, by0)
            x1 = bx1 if x1 is None else max(x1, bx1)
            y1 = by1 if y1 is None else max(y1, by1)
    if x0 is None:  # no red on the coarse grids
        return None
    margin = 4
    while True:
        cx0, cy0 = max(0, x0 - margin), max(0, y0 - margin)
        cx1, cy1 = min(W, x1 + margin), min(H, y1 + margin)
        crop = image_bgr[cy0:cy1, cx0:cx1]
        mask = red_mask(crop, min_saturation=min_saturation, min_value=min_value)
        edge = np.concatenate([mask[0], mask[-1], mask[:, 0], mask[:, -1]])
        whole = (cx0, cy0, cx1, cy1) == (0, 0, W, H)
        if whole or not edge.any():  # no red region is cut by the crop
            return _largest_red_in_mask(mask, cx0, cy0, min_area, max_area)
        margin *= 2


def _check_bgr(image_bgr: np.ndarray) -> np.ndarray:
    image_bgr = check_image(image_bgr, "image_bgr")
    if image_bgr.ndim != 3:
        raise ValueError(f"image_bgr must be H x W x 3 (BGR), got shape {image_bgr.shape}")
    return image_bgr


def _largest_red_in_mask(
    mask: np.ndarray, x0: int, y0: int, min_area: int, max_area: int
) -> tuple[float, float] | None:
    """Centroid (full-image) of the largest component of `mask` with min..max_area pixels."""
    import cv2

    n, _, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    best, best_area = None, 0
    for k in range(1, n):
        area = int(stats[k, cv2.CC_STAT_AREA])
        if min_area <= area <= max_area and area > best_area:
            best, best_area = k, area
    if best is None:
        return None
    return float(centroids[best, 0]) + x0, float(centroids[best, 1]) + y0
