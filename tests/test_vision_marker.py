"""The red gripper marker: found to sub-pixel, on both ends of the red hue range, or None."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from empirobot.vision import find_marker
from empirobot.vision.marker import red_mask


def table() -> np.ndarray:
    img = np.full((480, 640, 3), 200, np.uint8)
    cv2.rectangle(img, (100, 100), (220, 130), (40, 40, 40), -1)  # a dark part
    return img


def test_marker_disc_is_found_to_sub_pixel() -> None:
    img = table()
    centre = (412.25, 133.75)
    fixed = (round(centre[0] * 16), round(centre[1] * 16))
    cv2.circle(img, fixed, 3 * 16, (0, 0, 255), -1, cv2.LINE_8, shift=4)
    u, v = find_marker(img)
    assert abs(u - centre[0]) < 0.35 and abs(v - centre[1]) < 0.35


@pytest.mark.parametrize("bgr", [(0, 0, 255), (40, 0, 255), (0, 30, 230), (60, 40, 200)])
def test_both_red_hue_ranges(bgr) -> None:
    img = table()
    cv2.circle(img, (300, 300), 3, bgr, -1)
    assert find_marker(img) == pytest.approx((300.0, 300.0), abs=1e-9)


def test_absent_or_not_red_gives_none() -> None:
    assert find_marker(table()) is None
    img = table()
    cv2.circle(img, (300, 300), 3, (0, 255, 0), -1)  # green
    cv2.circle(img, (200, 300), 3, (0, 128, 255), -1)  # orange (hue ~15)
    cv2.circle(img, (100, 300), 3, (120, 120, 160), -1)  # greyish red: not saturated
    assert find_marker(img) is None
    one = table()
    one[5, 5] = (0, 0, 255)  # a single red pixel is noise (min_area=3)
    assert find_marker(one) is None


def test_largest_red_region_wins() -> None:
    img = table()
    cv2.circle(img, (50, 50), 1, (0, 0, 255), -1)
    cv2.circle(img, (500, 400), 4, (0, 0, 255), -1)
    assert find_marker(img) == pytest.approx((500.0, 400.0))
    assert red_mask(img).dtype == np.uint8 and red_mask(img).max() == 1


def test_needs_colour() -> None:
    with pytest.raises(ValueError, match="H x W x 3"):
        find_marker(np.zeros((10, 10), np.uint8))


def full_frame_reference(img: np.ndarray, max_area: int) -> tuple[float, float] | None:
    """The slow way: HSV of the whole frame, both red ranges, the largest component."""
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    red = cv2.inRange(hsv, (0, 150, 100), (10, 255, 255)) | cv2.inRange(
        hsv, (170, 150, 100), (179, 255, 255)
    )
    n, _, stats, centroids = cv2.connectedComponentsWithStats(red, connectivity=8)
    areas = [(stats[k, 4], k) for k in range(1, n) if 3 <= stats[k, 4] <= max_area]
    if not areas:
        return None
    k = max(areas)[1]
    return float(centroids[k, 0]), float(centroids[k, 1])


def test_coarse_search_finds_what_the_full_frame_finds() -> None:
    rng = np.random.default_rng(7)
    for _ in range(150):
        h, w = int(rng.integers(3, 130)), int(rng.integers(3, 170))
        img = np.full((h, w, 3), 200, np.uint8)
        for _ in range(int(rng.integers(0, 4))):
            c = (int(rng.integers(0, w)), int(rng.integers(0, h)))
            bgr = (int(rng.integers(0, 60)), int(rng.integers(0, 40)), int(rng.integers(160, 256)))
            if rng.random() < 0.5:
                cv2.circle(img, c, int(rng.integers(1, 30)), bgr, -1)
            else:
                end = (int(rng.integers(0, w)), int(rng.integers(0, h)))
                cv2.line(img, c, end, bgr, int(rng.integers(2, 4)))
        got = find_marker(img, max_area=10**6)
        ref = full_frame_reference(img, 10**6)
        if ref is None:
            assert got is None
        else:
            assert got == pytest.approx(ref, abs=1e-9)
