"""The 80 x 80 subfields: centring, the fit scale policy, area preservation and rotation
normalisation."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from empirobot.vision import perceive
from empirobot.vision.pattern import PATTERN_SIZE, blob_pattern, fit_scale


def hammer_frame(angle: float, centre=(320.0, 240.0), length_scale: float = 1.0) -> np.ndarray:
    """A dark hammer (handle towards -x, head at +x, turned by angle, clockwise) on white."""
    img = np.full((480, 640), 220, np.uint8)
    a = math.radians(angle)
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    for poly in (
        [[-60, -8], [30, -8], [30, 8], [-60, 8]],
        [[30, -26], [50, -26], [50, 26], [30, 26]],
    ):
        p = np.asarray(poly, float) * length_scale @ R.T + centre
        cv2.fillPoly(img, [np.round(p * 16).astype(np.int32)], 30, cv2.LINE_8, shift=4)
    return img


def pattern_centroid(p: np.ndarray) -> tuple[float, float]:
    ys, xs = np.nonzero(p)
    return float(xs.mean()), float(ys.mean())


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.logical_and(a, b).sum() / np.logical_or(a, b).sum())


def test_small_blob_is_copied_pixel_for_pixel() -> None:
    img = np.full((100, 100), 255, np.uint8)
    img[40:50, 30:62] = 0  # 32 x 10, centroid (45.5, 44.5): integer + 1/2 like the pattern
    (b,) = perceive(img).blobs
    assert b.pattern.shape == (PATTERN_SIZE, PATTERN_SIZE) and b.pattern.dtype == np.bool_
    assert b.pattern_scale == 1.0
    assert b.pattern.sum() == b.area == 320
    ys, xs = np.nonzero(b.pattern)
    assert (xs.min(), xs.max(), ys.min(), ys.max()) == (24, 55, 35, 44)  # centred on (39.5, 39.5)


def test_pattern_is_centred_on_the_centroid() -> None:
    for angle in (0.0, 25.0, 133.0):
        (b,) = perceive(hammer_frame(angle, centre=(301.3, 222.7))).blobs
        cx, cy = pattern_centroid(b.pattern)
        assert abs(cx - 39.5) < 0.6 and abs(cy - 39.5) < 0.6


def test_big_blob_is_reduced_area_preservingly_and_fits() -> None:
    for length_scale in (1.0, 1.7, 3.0):
        (b,) = perceive(hammer_frame(20.0, length_scale=length_scale)).blobs
        assert b.pattern_scale > 1.0
        expected = b.area / b.pattern_scale**2
        assert abs(b.pattern.sum() - expected) / expected < 0.06, (length_scale, b.pattern_scale)
        edge = np.concatenate([b.pattern[0], b.pattern[-1], b.pattern[:, 0], b.pattern[:, -1]])
        assert not edge.any()  # nothing cut off
        # fills the field: the far end reaches within a few cells of the edge
        ys, xs = np.nonzero(b.pattern)
        r = np.hypot(xs - 39.5, ys - 39.5).max()
        assert 35 < r <= 40


def test_scale_does_not_depend_on_position_or_rotation() -> None:
    scales = [
        perceive(hammer_frame(angle, centre=(200 + angle, 250.0))).blobs[0].pattern_scale
        for angle in (0.0, 30.0, 45.0, 90.0, 170.0)
    ]
    assert max(scales) - min(scales) < 0.03 * min(scales)


def test_normalize_rotation_makes_patterns_orientation_free() -> None:
    ref = perceive(hammer_frame(0.0), normalize_rotation=True).blobs[0].pattern
    for angle in (17.0, 63.0, 90.0, 145.0, 180.0, -100.0):
        turned = perceive(hammer_frame(angle), normalize_rotation=True).blobs[0]
        plain = perceive(hammer_frame(angle)).blobs[0]
        assert iou(turned.pattern, ref) > 0.85, angle
        if angle != 180.0:  # the reference pattern is itself turned by 180 (its heading)
            assert iou(plain.pattern, ref) < 0.6, angle
        # heading along +x: the handle (the thin end) lies to the right of the centre
        cols = turned.pattern.sum(axis=0)
        assert cols[:40].sum() > cols[40:].sum()  # the heavy head is on the left


def test_fixed_scale_clips_at_the_edge() -> None:
    (b,) = perceive(hammer_frame(0.0), pattern_scale=1.0).blobs
    assert b.pattern_scale == 1.0
    assert b.pattern[:, 0].any() or b.pattern[:, -1].any()  # 110 px long: cut by 80 cells


def test_fit_scale_and_bad_scale() -> None:
    contour = np.array([[0, 0], [100, 0]])
    assert fit_scale(contour, (50.0, 0.0)) == pytest.approx((50 + 0.71) / 40)
    assert fit_scale(contour, (50.0, 0.0), size=200) == 1.0
    with pytest.raises(ValueError, match="scale"):
        blob_pattern(np.ones((2, 2), bool), (0, 0), (0.5, 0.5), scale=0.0)


def test_round_blobs_are_not_turned() -> None:
    img = np.full((200, 200), 220, np.uint8)
    tri = np.array([[100, 60], [135, 120], [65, 120]], np.float64)  # equilateral-ish
    cv2.fillPoly(img, [np.round(tri * 16).astype(np.int32)], 30, cv2.LINE_8, shift=4)
    (b,) = perceive(img, normalize_rotation=True).blobs
    (plain,) = perceive(img).blobs
    assert b.elongation < 0.05
    assert np.array_equal(b.pattern, plain.pattern)  # theta is noise here: not used
