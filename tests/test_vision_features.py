"""Eq. (1)-(6) and the heading: hand-worked values, sign conventions, degenerate blobs and
properties (translation invariance, rotation)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from empirobot.vision import blob_features
from empirobot.vision.features import features_from_moments


def angle_diff(a: float, b: float, period: float = 180.0) -> float:
    d = (a - b) % period
    return min(d, period - d)


def rect_mask(angle: float, size=(60, 12), shape=(120, 120), centre=(60.0, 60.0)) -> np.ndarray:
    m = np.zeros(shape, np.uint8)
    box = cv2.boxPoints((centre, size, angle))
    cv2.fillPoly(m, [np.round(box * 16).astype(np.int32)], 1, cv2.LINE_8, shift=4)
    return m


def hammer_mask(angle: float, shape=(160, 160), centre=(80.0, 80.0)) -> np.ndarray:
    """Handle 60 x 10 towards -x, head 12 x 34 at +x, turned by `angle` (clockwise, y down)."""
    m = np.zeros(shape, np.uint8)
    a = math.radians(angle)
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    for poly in (
        [[-40, -5], [20, -5], [20, 5], [-40, 5]],
        [[20, -17], [32, -17], [32, 17], [20, 17]],
    ):
        p = np.asarray(poly, float) @ R.T + centre
        cv2.fillPoly(m, [np.round(p * 16).astype(np.int32)], 1, cv2.LINE_8, shift=4)
    return m


def test_hand_worked_rectangle() -> None:
    # A 3 (wide) x 2 (high) block with its top-left pixel at (x, y) = (10, 20):
    # A = 6; Kx = 11, Ky = 20.5; Iy = mean (x-Kx)^2 = (1 + 0 + 1) / 3 = 2/3;
    # Ix = mean (y-Ky)^2 = 1/4; Ixy = 0; longer along x, so theta = 0.
    mask = np.ones((2, 3), bool)
    f = blob_features(mask, origin=(10, 20))
    assert f.area == 6
    assert f.kx == pytest.approx(11.0) and f.ky == pytest.approx(20.5)
    assert f.iy == pytest.approx(2 / 3) and f.ix == pytest.approx(0.25)
    assert f.ixy == pytest.approx(0.0, abs=1e-12)
    assert f.theta_defined and f.theta_deg == pytest.approx(0.0, abs=1e-9)
    assert math.isnan(f.heading_deg)  # symmetric: the two ends look alike


def test_theta_turns_clockwise_on_screen() -> None:
    # Pixels on the diagonal from top-left to bottom-right (y grows downwards): +45 degrees.
    f = blob_features(np.eye(10, dtype=bool))
    assert f.theta_deg == pytest.approx(45.0)
    assert f.ixy > 0
    g = blob_features(np.fliplr(np.eye(10, dtype=bool)))  # bottom-left to top-right
    assert g.theta_deg == pytest.approx(-45.0)
    v = blob_features(np.ones((9, 2), bool))  # tall: along y
    assert v.theta_deg == pytest.approx(90.0)  # +90, never -90: range (-90, 90]


def test_disc_and_one_pixel_are_undefined() -> None:
    disc = np.zeros((41, 41), np.uint8)
    cv2.circle(disc, (20, 20), 15, 1, -1)
    f = blob_features(disc)
    assert not f.theta_defined and math.isnan(f.theta_deg) and math.isnan(f.heading_deg)
    assert f.kx == pytest.approx(20.0) and f.ky == pytest.approx(20.0)
    one = blob_features(np.ones((1, 1), bool), origin=(5, 7))
    assert (one.area, one.kx, one.ky, one.ix, one.iy, one.ixy) == (1, 5.0, 7.0, 0.0, 0.0, 0.0)
    assert not one.theta_defined and math.isnan(one.theta_deg)


def test_square_is_isotropic() -> None:
    f = blob_features(np.ones((20, 20), bool))
    assert not f.theta_defined


def test_empty_mask_and_bad_mask_raise() -> None:
    with pytest.raises(ValueError, match="no pixels"):
        blob_features(np.zeros((3, 3), bool))
    with pytest.raises(ValueError, match="2-D bool or uint8"):
        blob_features(np.ones((3, 3), np.float32))
    with pytest.raises(ValueError, match="at least one pixel"):
        features_from_moments(0, 0, 0, 0, 0, 0)


def test_heading_points_to_the_handle() -> None:
    for angle in (0.0, 37.0, 90.0, 150.0, -120.0, 180.0):
        f = blob_features(hammer_mask(angle))
        # the handle is at -x in the hammer's own frame: heading = angle + 180
        assert angle_diff(f.heading_deg, angle + 180.0, 360) < 1.0, (angle, f.heading_deg)
        assert angle_diff(f.theta_deg, angle) < 1.0
        assert -180 < f.heading_deg <= 180 and -90 < f.theta_deg <= 90


@settings(max_examples=40, deadline=None)
@given(
    dx=st.integers(0, 60),
    dy=st.integers(0, 60),
    angle=st.floats(-180, 180),
)
def test_translation_moves_centroid_only(dx: int, dy: int, angle: float) -> None:
    m = hammer_mask(angle, shape=(100, 100), centre=(50.0, 50.0))
    f = blob_features(m)
    g = blob_features(m, origin=(dx, dy))  # the same pixels, dx, dy further on
    shifted = np.zeros((100 + dy, 100 + dx), np.uint8)
    shifted[dy:, dx:] = m
    h = blob_features(shifted)
    for other in (g, h):
        assert other.area == f.area
        assert other.kx == pytest.approx(f.kx + dx, abs=1e-9)
        assert other.ky == pytest.approx(f.ky + dy, abs=1e-9)
        for key in ("ix", "iy", "ixy"):
            assert getattr(other, key) == pytest.approx(getattr(f, key), rel=1e-9, abs=1e-9)
        assert other.theta_deg == pytest.approx(f.theta_deg, abs=1e-7)


@pytest.mark.parametrize("seed", range(3))
def test_rotation_changes_theta_by_the_angle(seed: int) -> None:
    rng = np.random.default_rng(seed)
    base = float(rng.uniform(-90, 90))
    f0 = blob_features(rect_mask(base))
    for turn in rng.uniform(-180, 180, 8):
        f = blob_features(rect_mask(base + turn))
        assert angle_diff(f.theta_deg, f0.theta_deg + turn) < 1.5, (base, turn)
        # second moments along the axes rotate, their sum (the polar moment) stays
        assert f.ix + f.iy == pytest.approx(f0.ix + f0.iy, rel=0.06)


def test_quarter_turn_is_exact() -> None:
    m = hammer_mask(20.0)
    f = blob_features(m)
    r = blob_features(np.rot90(m))  # counter-clockwise on screen: theta decreases by 90
    assert angle_diff(r.theta_deg, f.theta_deg - 90.0) < 1e-9
    assert angle_diff(r.heading_deg, f.heading_deg - 90.0, 360) < 1e-9
    assert r.ix == pytest.approx(f.iy, rel=1e-12) and r.iy == pytest.approx(f.ix, rel=1e-12)
    assert r.ixy == pytest.approx(-f.ixy, rel=1e-12)


def test_elongation() -> None:
    # A 40 x 20 bar: l1 = (40^2 - 1) / 12, l2 = (20^2 - 1) / 12, elongation = (l1-l2)/(l1+l2)
    bar = blob_features(np.ones((20, 40), bool))
    assert bar.elongation == pytest.approx((1599 - 399) / (1599 + 399))
    assert blob_features(np.ones((20, 20), bool)).elongation == pytest.approx(0.0, abs=1e-12)
    assert blob_features(np.ones((1, 1), bool)).elongation == 0.0
    disc = np.zeros((60, 60), np.uint8)
    cv2.circle(disc, (30 * 16 + 5, 30 * 16 + 7), 10 * 16, 1, -1, cv2.LINE_8, shift=4)
    assert blob_features(disc).elongation < 0.05  # round, up to digitisation
    assert blob_features(hammer_mask(33.0)).elongation > 0.5
