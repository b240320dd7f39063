"""What the robot sees: the parts found in one frame, and the camera tests of an episode.

Everything here works on the image alone (pixels, degrees in the image frame: x right,
y down, angles from +x towards +y), never on a simulator's truth, so the same tests run on
a real cell.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from empirobot.vision.perceive import Blob, Percept


@dataclass(frozen=True)
class SeenPart:
    """A blob the identifier named (``name`` None: unknown), with its identification."""

    blob: Blob
    name: str | None
    similarity: float
    iterations: int


@dataclass(frozen=True)
class Scene:
    """The parts of one frame: the best A, the best B, and everything else."""

    percept: Percept
    parts: tuple[SeenPart, ...]
    a: SeenPart | None = None
    b: SeenPart | None = None
    unknown: tuple[SeenPart, ...] = field(default_factory=tuple)


def left_its_place(before: Blob, percept: Percept, *, tol_px: float = 3.0) -> bool:
    """Test of phase 2: the part seen as ``before`` has left its place when no blob of a
    similar area (within 25 %) has its centroid within ``tol_px`` of where it was."""
    for b in percept.blobs:
        near = np.hypot(b.kx - before.kx, b.ky - before.ky) <= tol_px
        if near and abs(b.area - before.area) <= 0.25 * before.area:
            return False
    return True


def placed_on(
    percept: Percept,
    base: Blob,
    part_area: float,
    grasp_point: Callable[[Blob], np.ndarray],
    target_px: np.ndarray,
) -> tuple[bool, float]:
    """Test of phase 3: is a part (area within 25 % of ``part_area``) seen inside the base's
    bounding box, and how far (pixels) is its grasp point, ``grasp_point(blob)``, from
    ``target_px``, where the gripper put it?

    Returns (found, distance); distance is inf when no such part is seen. The caller
    compares the distance with its tolerance. The base is found again in ``percept`` as the
    blob nearest its old centroid.
    """
    if not percept.blobs:
        return False, float("inf")
    here = min(percept.blobs, key=lambda b: np.hypot(b.kx - base.kx, b.ky - base.ky))
    x, y, w, h = here.bbox
    best = float("inf")
    for b in percept.blobs:
        if b is here or abs(b.area - part_area) > 0.25 * part_area:
            continue
        if not (x <= b.kx <= x + w and y <= b.ky <= y + h):
            continue
        g = grasp_point(b)
        best = min(best, float(np.hypot(*(np.asarray(g) - np.asarray(target_px)))))
    return bool(np.isfinite(best)), best
