"""The fast vision code against references it does not share code with.

1. The paper's own formulation: a per-pixel double loop over the subfield, eq. (1)-(6),
   written as plainly as the paper writes the sums. The fast code must agree to 1e-9
   (relative to max(1, |value|)) on generated images, area exactly.
2. OpenCV's `cv2.moments` on whole-image masks and its `connectedComponents` labelling.
3. scikit-image's `regionprops` (centroid, central moments, orientation) on real photos that
   scikit-image ships (coins, camera), with the sign conventions mapped:
   skimage's centroid is (row, col) = (Ky, Kx); moments_central[p, q] sums
   (row - r0)^p (col - c0)^q, so [2, 0] / A = Ix, [0, 2] / A = Iy, [1, 1] / A = Ixy;
   its orientation is the angle from the row axis to the major axis, counter-clockwise in
   (row, col), so theta_deg = 90 - degrees(orientation), wrapped into (-90, 90].
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from scipy import ndimage
from skimage import data
from skimage.measure import label, regionprops

from empirobot.vision import find_blobs, perceive

TOL = 1e-9


def paper_features(mask: np.ndarray) -> dict[str, float]:
    """Eq. (1)-(6) by the paper's per-pixel double loop over the subfield (slow reference)."""
    rows = mask.tolist()
    A = sx = sy = 0
    for y, row in enumerate(rows):
        for x, b in enumerate(row):
            if b:
                A += 1  # eq. (1)
                sx += x
                sy += y
    kx, ky = sx / A, sy / A  # eq. (2)
    Ix = Iy = Ixy = m3x = m2x1y = m1x2y = m3y = 0.0
    for y, row in enumerate(rows):
        for x, b in enumerate(row):
            if b:
                dx, dy = x - kx, y - ky
                Ix += dy * dy  # eq. (3)
                Iy += dx * dx  # eq. (4)
                Ixy += dx * dy  # eq. (5)
                m3x += dx**3
                m2x1y += dx * dx * dy
                m1x2y += dx * dy * dy
                m3y += dy**3
    Ix, Iy, Ixy = Ix / A, Iy / A, Ixy / A
    theta = 0.5 * math.atan2(2 * Ixy, Iy - Ix)  # eq. (6), two-argument form
    c, s = math.cos(theta), math.sin(theta)
    skew_sum = c**3 * m3x + 3 * c * c * s * m2x1y + 3 * c * s * s * m1x2y + s**3 * m3y
    return {
        "area": A,
        "kx": kx,
        "ky": ky,
        "ix": Ix,
        "iy": Iy,
        "ixy": Ixy,
        "theta_deg": math.degrees(theta),
        "third": skew_sum / A,
    }


def generated_binary(seed: int, shape: tuple[int, int] = (96, 128)) -> np.ndarray:
    """A binary image (uint8 0/1) with random polygons, ellipses and a hammer."""
    rng = np.random.default_rng(seed)
    img = np.zeros(shape, np.uint8)
    h, w = shape
    for _ in range(int(rng.integers(1, 4))):
        kind = rng.integers(0, 3)
        cx, cy = rng.uniform(15, w - 15), rng.uniform(15, h - 15)
        if kind == 0:
            pts = np.column_stack(
                [cx + rng.uniform(-14, 14, 5), cy + rng.uniform(-14, 14, 5)]
            ).round()
            cv2.fillPoly(img, [cv2.convexHull(pts.astype(np.int32))], 1)
        elif kind == 1:
            axes = (int(rng.integers(3, 14)), int(rng.integers(2, 9)))
            cv2.ellipse(img, (int(cx), int(cy)), axes, float(rng.uniform(0, 180)), 0, 360, 1, -1)
        else:
            a = rng.uniform(-180, 180)
            for (bw, bh), off in (((24, 5), (-4, 0)), ((6, 14), (9, 0))):
                rect = (
                    (
                        cx + off[0] * math.cos(math.radians(a)),
                        cy + off[0] * math.sin(math.radians(a)),
                    ),
                    (bw, bh),
                    a,
                )
                cv2.fillPoly(img, [np.round(cv2.boxPoints(rect)).astype(np.int32)], 1)
    return img


def to_frame(binary: np.ndarray) -> np.ndarray:
    """Dark parts (grey 30) on a light table (grey 220), BGR."""
    grey = np.where(binary != 0, 30, 220).astype(np.uint8)
    return cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)


def close(a: float, b: float) -> bool:
    return abs(a - b) <= TOL * max(1.0, abs(b))


def angle_diff(a: float, b: float, period: float = 180.0) -> float:
    d = (a - b) % period
    return min(d, period - d)


@pytest.mark.parametrize("seed", range(12))
def test_fast_equals_paper_loop(seed: int) -> None:
    binary = generated_binary(seed)
    percept = perceive(to_frame(binary), min_area=1)
    n, _labels = cv2.connectedComponents(binary, connectivity=8)
    assert len(percept.blobs) == n - 1 >= 1
    for blob in percept.blobs:
        x, y, w, h = blob.bbox
        full = np.zeros_like(binary, dtype=bool)
        full[y : y + h, x : x + w] = blob.mask
        ref = paper_features(full)
        assert blob.area == ref["area"]
        for key in ("kx", "ky", "ix", "iy", "ixy"):
            assert close(getattr(blob, key), ref[key]), (key, getattr(blob, key), ref[key])
        if blob.theta_defined:
            t = ref["theta_deg"] if ref["theta_deg"] > -90 else ref["theta_deg"] + 180
            assert close(blob.theta_deg, t), (blob.theta_deg, t)
            if not math.isnan(blob.heading_deg):
                h_rad = math.radians(blob.heading_deg)
                # the heading points where the third moment along the axis is positive
                sign = 1 if angle_diff(blob.heading_deg, blob.theta_deg, 360) < 1e-6 else -1
                assert sign * ref["third"] > 0, (blob.heading_deg, h_rad, ref["third"])


@pytest.mark.parametrize("seed", range(6))
def test_regions_match_scipy_labelling(seed: int) -> None:
    binary = generated_binary(seed + 100)
    labels, _n = ndimage.label(binary, structure=np.ones((3, 3)))
    expected = sorted(
        (
            int(np.count_nonzero(labels[s] == k + 1)),
            s[1].start,
            s[0].start,
            s[1].stop - s[1].start,
            s[0].stop - s[0].start,
        )
        for k, s in enumerate(ndimage.find_objects(labels))
    )
    got = sorted((r.area, *r.bbox) for r in find_blobs(binary, min_area=1))
    assert got == expected


def _photo_cases():
    coins = data.coins()  # bright coins on a dark background
    camera = data.camera()  # a man with a camera: dark objects
    return {"coins": (coins, "bright"), "camera": (camera, "dark")}


@pytest.mark.parametrize("name", ["coins", "camera"])
def test_against_opencv_moments_on_photos(name: str) -> None:
    gray, side = _photo_cases()[name]
    percept = perceive(gray, threshold="auto", object_is=side, min_area=20)
    assert len(percept.blobs) >= 5
    _n, labels = cv2.connectedComponents(percept.binary, connectivity=8)
    for blob in percept.blobs:
        x, y, w, h = blob.bbox
        k = labels[y : y + h, x : x + w][blob.mask][0]
        full = (labels == k).astype(np.uint8)
        m = cv2.moments(full, binaryImage=True)
        assert blob.area == m["m00"]
        assert close(blob.kx, m["m10"] / m["m00"])
        assert close(blob.ky, m["m01"] / m["m00"])
        assert close(blob.iy, m["mu20"] / m["m00"])
        assert close(blob.ix, m["mu02"] / m["m00"])
        assert close(blob.ixy, m["mu11"] / m["m00"])


@pytest.mark.parametrize("name", ["coins", "camera"])
def test_against_skimage_regionprops_on_photos(name: str) -> None:
    gray, side = _photo_cases()[name]
    percept = perceive(gray, threshold="auto", object_is=side, min_area=20)
    props = {
        (p.bbox[1], p.bbox[0], p.bbox[3] - p.bbox[1], p.bbox[2] - p.bbox[0], p.area): p
        for p in regionprops(label(percept.binary, connectivity=2))
    }
    checked_angles = 0
    for blob in percept.blobs:
        p = props[(*blob.bbox, blob.area)]
        A = p.area
        assert abs(blob.ky - p.centroid[0]) <= 1e-9 and abs(blob.kx - p.centroid[1]) <= 1e-9
        mc = p.moments_central
        assert close(blob.ix, mc[2, 0] / A)
        assert close(blob.iy, mc[0, 2] / A)
        assert close(blob.ixy, mc[1, 1] / A)
        anisotropy = math.hypot(blob.iy - blob.ix, 2 * blob.ixy) / (blob.ix + blob.iy)
        if anisotropy > 1e-3:  # orientation well defined in both
            mapped = 90.0 - math.degrees(p.orientation)
            assert angle_diff(blob.theta_deg, mapped) < 1e-6, (blob.theta_deg, mapped)
            checked_angles += 1
    assert checked_angles >= 3
