"""Connected regions of a binary image (the parts), with bounding box, mask and border flag.

Regions are 8-connected. They are found with OpenCV's border following (`findContours`,
two-level hierarchy, so a part lying inside another part's hole is found as its own region)
and each region is then isolated inside its own bounding box; this costs far less than
labelling the whole frame with statistics (0.1 ms against 1.1 ms on a clean 640 x 480
frame). Border following costs about 5 us per boundary, so a frame speckled with tens of
thousands of specks or pin-holes (a threshold inside the noise) takes tens to hundreds of
milliseconds (labelling with statistics is no cure: it was slower still on such frames,
once per-region work is counted); blur the frame or move the threshold.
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
    src = binary if binary.flags.c_contiguous else np.ascontiguousarray(binary)
    contours, hierarchy = cv2.findContours(src, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if hierarchy is None:
        return []
    parents = hierarchy[0][:, 3].tolist()
    outer = [c for c, parent in zip(contours, parents, strict=True) if parent == -1]
    boxes = [cv2.boundingRect(c) for c in outer]
    candidates = [k for k, (_, _, w, h) in enumerate(boxes) if w * h >= min_area]
    regions = _regions_by_contours(src, min_area, outer, boxes, candidates)
    if regions is None:
        return []
    regions.sort(key=lambda r: (-r.area, r.bbox[1], r.bbox[0]))
    return regions


def _regions_by_contours(
    src: np.ndarray,
    min_area: int,
    outer: list[np.ndarray],
    boxes: list[tuple[int, int, int, int]],
    candidates: list[int],
) -> list[Region] | None:
    """Regions from their outer contours (few regions); None when all is object."""
    import cv2

    H, W = src.shape
    B = None  # with many boxes, test overlaps with numpy: rows (x0, y0, x1, y1)
    if len(boxes) > 16:
        B = np.array(boxes, np.int64)
        B[:, 2:] += B[:, :2]
    regions = []
    for k in candidates:
        contour, (x, y, w, h) = outer[k], boxes[k]
        if w == W and h == H and cv2.countNonZero(src) == H * W:
            return None
        crop = src[y : y + h, x : x + w]
        # Every object pixel belongs to one outer contour; when no other outer contour's
        # box meets this one, the crop holds this region alone.
        if B is None:
            shared = any(
                j != k and bx < x + w and x < bx + bw and by < y + h and y < by + bh
                for j, (bx, by, bw, bh) in enumerate(boxes)
            )
        else:
            meets = (B[:, 0] < x + w) & (B[:, 2] > x) & (B[:, 1] < y + h) & (B[:, 3] > y)
            shared = int(np.count_nonzero(meets)) > 1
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
    return regions
