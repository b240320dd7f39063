"""The 80 x 80 binary subfield of a part: the input vector of the ART-1 networks.

Scale policy (what the identifier can rely on): a pattern cell is `scale` pixels wide,

    scale = max(1, (r + 0.71) / 40)     (the "fit" policy, the default)

where r is the distance from the centroid to the blob's farthest pixel centre (0.71 covers
that pixel's corner). A blob that fits in an 80-pixel disc is copied at 1 pixel per cell;
a bigger blob is reduced, area-preservingly (OpenCV INTER_AREA, then a 0.5 coverage
threshold), just enough to fit at ANY orientation. The scale therefore depends only on the
blob's shape and size, never on its position or rotation, and no pixel is cut off. A fixed
`scale` (pixels per cell) can be given instead; a blob larger than 80 * scale is then
clipped at the subfield's edge.

The subfield is centred on the sub-pixel centroid: cell (i, j) (row, column) samples the
image at centroid + scale * R @ (j - 39.5, i - 39.5), where R rotates by `rotate_deg`;
when the pattern is neither turned nor scaled the centre is moved (< 1/2 pixel) onto the
pixel grid, so each cell is exactly one pixel.
With rotate_deg = the blob's heading (or theta), the blob's axis lies along +x (pattern
columns to the right) whatever its orientation in the image.
"""

from __future__ import annotations

import math

import numpy as np

PATTERN_SIZE = 80


def fit_scale(
    contour: np.ndarray, centroid: tuple[float, float], size: int = PATTERN_SIZE
) -> float:
    """Pixels per cell under the fit policy, from the blob's outer boundary pixels (N, 2)."""
    import cv2

    if len(contour) == 0:
        return 1.0
    # The farthest boundary pixel is a corner of the convex hull: a few points to scan.
    hull = cv2.convexHull(np.ascontiguousarray(contour, dtype=np.int32)).reshape(-1, 2)
    cx, cy = centroid
    r = math.sqrt(max((x - cx) ** 2 + (y - cy) ** 2 for x, y in hull.tolist()))
    return max(1.0, (r + 0.71) / (size / 2))


def blob_pattern(
    mask: np.ndarray,
    origin: tuple[int, int],
    centroid: tuple[float, float],
    *,
    scale: float,
    rotate_deg: float = 0.0,
    size: int = PATTERN_SIZE,
) -> np.ndarray:
    """The size x size bool subfield of the region `mask` (h x w, pixel (0, 0) at full-image
    `origin`), centred on full-image `centroid`, `scale` pixels per cell, turned by
    `rotate_deg` (degrees, the image direction that becomes the pattern's +x)."""
    import cv2

    if not scale > 0:
        raise ValueError(f"scale must be > 0 pixels per cell, got {scale}")
    # Area-preserving reduction by the integer part of the scale (OpenCV's fast INTER_AREA
    # path, each cell the mean of step x step pixels, on a zero border so edge cells are
    # whole); the warp below does the rest (< 2x). Coverage 0..255, kept where >= 1/2.
    step = max(1, math.floor(scale))
    if step > 1:
        pad = step + 1
        src = cv2.copyMakeBorder(
            mask.view(np.uint8) * np.uint8(255), pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0
        )
        src = cv2.resize(src, None, fx=1.0 / step, fy=1.0 / step, interpolation=cv2.INTER_AREA)
        ox, oy, full = origin[0] - pad, origin[1] - pad, 128
    else:  # 0/1 pixels: the warp's rounded bilinear value is 1 where coverage >= 1/2
        src = mask.view(np.uint8)
        ox, oy, full = origin[0], origin[1], 1
    k = scale / step
    c, s = k * math.cos(math.radians(rotate_deg)), k * math.sin(math.radians(rotate_deg))
    half = size / 2 - 0.5
    # cell (j, i) -> full image p = centroid + scale R (j - half, i - half)
    #             -> reduced source q = (p - o + 0.5) / step - 0.5
    bx = (centroid[0] - ox + 0.5) / step - 0.5 - (c - s) * half
    by = (centroid[1] - oy + 0.5) / step - 0.5 - (s + c) * half
    if rotate_deg == 0.0 and k == 1.0:
        # An unturned, unscaled copy samples whole pixels: the centre moves by < 1/2 pixel
        # to the pixel grid, and every pixel is copied exactly (area preserved).
        bx, by = float(round(bx)), float(round(by))
    M = np.array([[c, -s, bx], [s, c, by]])
    out = cv2.warpAffine(
        src,
        M,
        (size, size),
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0,
    )
    return out >= full
