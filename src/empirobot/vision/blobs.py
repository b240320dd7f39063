"""Connected regions of a binary image (the parts), with bounding box, mask and border flag.

Regions are 8-connected. They are found with OpenCV's border following (`findContours`,
two-level hierarchy, so a part lying inside another part's hole is found as its own region)
and each region is then isolated inside its own bounding box; this costs far less than
labelling the whole frame with statistics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from empirobot.vision.errors import ImageError, ImageTypeError

DEFAULT_MIN_AREA = 20


@dataclass(frozen=True, eq=False)
class Region:
    """One connected region of a binary image.

    bbox: (x, y, w, h) in pixels, full-image coordinates (x right, y down).
    mask: bool (h, w), True on the region's own pixels inside the bbox (other regions that
        share the box are False).
    area: number of pixels (eq. 1). touches_border: a pixel lies on the image border.
    contour: (N, 2) int32 outer boundary pixels (x, y), full-image coordinates.
    """

    bbox: tuple[int, int, int, int]
    mask: np.ndarray
    area: int
    touches_border: bool
    contour: np.ndarray


def check_binary(binary: object) -> np.ndarray:
    """Check a binary image (bool or uint8, H x W, non-zero = object); return it as uint8."""
    if not isinstance(binary, np.ndarray):
        raise ImageTypeError(f"binary must be a numpy array, got {type(binary).__name__}")
    if binary.dtype == np.bool_:
        binary = binary.view(np.uint8)
    elif binary.dtype != np.uint8:
        raise ImageTypeError(f"binary must have dtype bool or uint8, got {binary.dtype}")
    if binary.ndim != 2:
        raise ImageError(f"binary must be H x W, got shape {binary.shape}")
    if binary.shape[0] == 0 or binary.shape[1] == 0:
        raise ImageError(f"binary is empty ({binary.shape[0]} x {binary.shape[1]} pixels)")
    return binary


def find_blobs(binary: np.ndarray, min_area: int = DEFAULT_MIN_AREA) -> list[Region]:
    """The 8-connected regions of `binary` (H x W, bool or uint8, non-zero = object).

    Regions with fewer than `min_area` pixels (specks) are dropped. A frame that is object
    everywhere has no figure and ground (an all-black frame with dark objects): it gives no
    regions. Returned largest first (ties: top-most, then left-most).
    """
    import cv2

    binary = check_binary(binary)
    if isinstance(min_area, bool) or not isinstance(min_area, int | np.integer):
        raise TypeError(f"min_area must be an integer, got {min_area!r}")
    if min_area < 1:
        raise ValueError(f"min_area must be >= 1, got {min_area}")
    H, W = binary.shape
    src = binary if binary.flags.c_contiguous else np.ascontiguousarray(binary)
    contours, hierarchy = cv2.findContours(src, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    regions: list[Region] = []
    if hierarchy is None:
        return regions
    outer = [c for c, h in zip(contours, hierarchy[0], strict=True) if h[3] == -1]
    boxes = [cv2.boundingRect(c) for c in outer]
    for k, (contour, (x, y, w, h)) in enumerate(zip(outer, boxes, strict=True)):
        if w * h < min_area:
            continue
        if w == W and h == H and cv2.countNonZero(src) == H * W:
            return []
        crop = src[y : y + h, x : x + w]
        # Every object pixel belongs to one outer contour; when no other outer contour's
        # box meets this one, the crop holds this region alone.
        shared = any(
            j != k and bx < x + w and x < bx + bw and by < y + h and y < by + bh
            for j, (bx, by, bw, bh) in enumerate(boxes)
        )
        if shared:
            _, labels = cv2.connectedComponents(crop, connectivity=8, ltype=cv2.CV_16U)
            px, py = contour[0, 0]
            mask = labels == labels[py - y, px - x]
            area = int(np.count_nonzero(mask))
        else:
            mask = crop != 0
            area = int(cv2.countNonZero(crop))
        if area < min_area:
            continue
        mask.flags.writeable = False
        border = x == 0 or y == 0 or x + w == W or y + h == H
        regions.append(Region((x, y, w, h), mask, area, bool(border), contour.reshape(-1, 2)))
    regions.sort(key=lambda r: (-r.area, r.bbox[1], r.bbox[0]))
    return regions
