"""One camera frame -> the parts it shows: `perceive` (paper section 2, all of it)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from empirobot.vision._buffers import recycled
from empirobot.vision.blobs import DEFAULT_MIN_AREA, find_blobs
from empirobot.vision.features import Features, blob_features
from empirobot.vision.pattern import PATTERN_SIZE, blob_pattern, fit_scale
from empirobot.vision.threshold import (
    DEFAULT_THRESHOLD,
    ObjectSide,
    binarize,
    check_image,
    resolve_threshold,
    to_gray,
)

MIN_ELONGATION_TO_TURN = 0.05  # rounder blobs keep their patterns unturned


@dataclass(frozen=True, eq=False)
class Blob(Features):
    """One part seen in a frame: its `Features` and where and how it was seen. Pixels,
    full-image coordinates, x right, y DOWN. Blobs compare by identity (two parts with
    equal features are still two parts).

    area, kx, ky, ix, iy, ixy, theta_deg: eq. (1)-(6), see `empirobot.vision.features`
    (theta in (-90, 90], clockwise on screen; NaN with theta_defined=False when isotropic;
    elongation in [0, 1] says how far theta can be trusted, below ~0.05 it is noise).
    heading_deg: theta or theta + 180 in (-180, 180], pointing to the blob's thinner end;
    NaN when undefined. bbox: (x, y, w, h). mask: bool (h, w) crop of the blob.
    pattern: bool (80, 80) subfield centred on the centroid (see `empirobot.vision.pattern`),
    rotated to the principal axis when perceive's normalize_rotation=True.
    pattern_scale: image pixels per pattern cell. touches_border: the part may be cut off.
    """

    __eq__ = object.__eq__  # identity, not Features' field-wise equality
    __hash__ = object.__hash__

    touches_border: bool
    bbox: tuple[int, int, int, int]
    mask: np.ndarray
    pattern: np.ndarray
    pattern_scale: float

    def to_dict(self) -> dict[str, object]:
        """The features as JSON-ready values (NaN becomes None)."""

        def num(v: float) -> float | None:
            return None if math.isnan(v) else v

        return {
            "area": self.area,
            "kx": self.kx,
            "ky": self.ky,
            "ix": self.ix,
            "iy": self.iy,
            "ixy": self.ixy,
            "theta_deg": num(self.theta_deg),
            "heading_deg": num(self.heading_deg),
            "theta_defined": self.theta_defined,
            "elongation": self.elongation,
            "touches_border": self.touches_border,
            "bbox": list(self.bbox),
        }


@dataclass(frozen=True, eq=False)
class Percept:
    """What one frame shows: the threshold used (0..256), the blobs (largest first) and the
    binary image (uint8 H x W, 1 = object)."""

    threshold: int
    blobs: tuple[Blob, ...]
    binary: np.ndarray


def perceive(
    image: np.ndarray,
    *,
    threshold: int | str = DEFAULT_THRESHOLD,
    object_is: ObjectSide = "dark",
    min_area: int = DEFAULT_MIN_AREA,
    normalize_rotation: bool = False,
    max_blobs: int | None = None,
    pattern_scale: float | None = None,
) -> Percept:
    """Grey, binary, blobs, eq. (1)-(6) features and 80 x 80 patterns of one frame.

    image: BGR uint8 (H, W, 3) or grey uint8 (H, W). threshold: 0..256 or "auto" (Otsu);
    paper rule grey >= T is 1, the object is the side `object_is`. Blobs with fewer than
    `min_area` pixels are dropped; only the `max_blobs` largest are kept (None: all).
    normalize_rotation: turn each pattern so the blob's heading (else its axis) points
    along +x; a blob rounder than MIN_ELONGATION_TO_TURN (a disc, a square, an equilateral
    triangle, whose theta is digitisation noise) is left unturned, so its pattern is at
    least stable. pattern_scale: None for the fit policy,
    or a fixed number of pixels per pattern cell.
    """
    image = check_image(image)
    if max_blobs is not None and (isinstance(max_blobs, bool) or max_blobs < 0):
        raise ValueError(f"max_blobs must be None or >= 0, got {max_blobs!r}")
    if pattern_scale is not None and not pattern_scale > 0:
        raise ValueError(f"pattern_scale must be None or > 0, got {pattern_scale!r}")
    gray = to_gray(image, out=recycled(image.shape[:2]) if image.ndim == 3 else None)
    t = resolve_threshold(gray, threshold)
    binary = binarize(gray, t, object_is, out=recycled(gray.shape))
    regions = find_blobs(binary, min_area=min_area)
    if max_blobs is not None:
        regions = regions[:max_blobs]
    blobs = []
    for r in regions:
        f = blob_features(r.mask, r.bbox[:2])
        centroid = (f.kx, f.ky)
        scale = fit_scale(r.contour, centroid) if pattern_scale is None else float(pattern_scale)
        angle = 0.0
        if normalize_rotation and f.elongation >= MIN_ELONGATION_TO_TURN:
            angle = f.theta_deg if math.isnan(f.heading_deg) else f.heading_deg
        pattern = blob_pattern(r.mask, r.bbox[:2], centroid, scale=scale, rotate_deg=angle)
        pattern.flags.writeable = False
        blobs.append(
            Blob(
                **{k.name: getattr(f, k.name) for k in fields(Features)},
                touches_border=r.touches_border,
                bbox=r.bbox,
                mask=r.mask,
                pattern=pattern,
                pattern_scale=scale,
            )
        )
    binary.flags.writeable = False
    return Percept(threshold=t, blobs=tuple(blobs), binary=binary)


def no_blobs_reason(percept: Percept, object_is: ObjectSide = "dark") -> str:
    """Why a frame gave no blobs, from its binary image (all object, none, or specks).

    >>> no_blobs_reason(Percept(128, (), np.zeros((4, 4), np.uint8)))
    'no pixel is darker than the threshold 128'
    """
    side = "darker than" if object_is == "dark" else "at least as bright as"
    share = float(percept.binary.mean()) if percept.binary.size else 0.0
    t = percept.threshold
    if share >= 0.999:
        return (
            f"every pixel is {side} the threshold {t}, so no part stands out (an all-"
            f"{'dark' if object_is == 'dark' else 'bright'} frame? try another --threshold)"
        )
    if share == 0.0:
        return f"no pixel is {side} the threshold {t}"
    return f"only specks {side} the threshold {t} (below --min-area)"


__all__ = [
    "MIN_ELONGATION_TO_TURN",
    "PATTERN_SIZE",
    "Blob",
    "Percept",
    "no_blobs_reason",
    "perceive",
]
