"""Connected regions: masks, boxes, border flags, specks, holes, degenerate frames."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from empirobot.vision import ImageError, ImageTypeError, find_blobs


def frame_with_part_in_hole() -> np.ndarray:
    b = np.zeros((100, 120), np.uint8)
    b[10:70, 10:70] = 1  # B: a square frame
    b[25:55, 25:55] = 0  # its hole
    b[32:48, 30:50] = 1  # A seen through the hole
    b[80:95, 90:119] = 1  # C
    b[0:3, 100:104] = 1  # a small part on the top border
    b[90, 5] = 1  # a one-pixel speck
    return b


def test_regions_are_separate_and_exact() -> None:
    b = frame_with_part_in_hole()
    regions = find_blobs(b, min_area=1)
    assert [r.area for r in regions] == [3600 - 900, 435, 320, 12, 1]
    frame, c, a, top, _speck = regions
    assert frame.bbox == (10, 10, 60, 60) and a.bbox == (30, 32, 20, 16)
    # A lies inside B's box but is not part of B's mask
    assert not frame.mask[32 - 10 : 48 - 10, 30 - 10 : 50 - 10].any()
    assert a.mask.all() and a.mask.dtype == np.bool_
    assert top.touches_border and not frame.touches_border and c.touches_border is False
    # masks tile the binary image exactly
    rebuilt = np.zeros_like(b)
    for r in regions:
        x, y, w, h = r.bbox
        rebuilt[y : y + h, x : x + w] += r.mask
    assert np.array_equal(rebuilt, b)


def test_min_area_drops_specks() -> None:
    regions = find_blobs(frame_with_part_in_hole(), min_area=20)
    assert [r.area for r in regions] == [2700, 435, 320]


def test_right_and_bottom_border() -> None:
    b = np.zeros((30, 40), np.uint8)
    b[20:30, 35:40] = 1
    (r,) = find_blobs(b, min_area=1)
    assert r.touches_border and r.bbox == (35, 20, 5, 10)


def test_eight_connectivity() -> None:
    b = np.eye(6, dtype=np.uint8)  # diagonal neighbours are one region
    assert [r.area for r in find_blobs(b, min_area=1)] == [6]


def test_all_black_and_all_white_give_no_regions() -> None:
    assert find_blobs(np.zeros((20, 20), np.uint8)) == []
    assert find_blobs(np.ones((20, 20), np.uint8)) == []  # no ground: nothing to find


def test_bool_and_non_contiguous_input() -> None:
    b = frame_with_part_in_hole()
    ref = [(r.area, r.bbox) for r in find_blobs(b, min_area=1)]
    assert [(r.area, r.bbox) for r in find_blobs(b.astype(bool), min_area=1)] == ref
    wide = np.zeros((100, 240), np.uint8)
    wide[:, ::2] = b
    wide[:, 1::2] = b
    assert len(find_blobs(wide[:, ::2], min_area=1)) == len(ref)


def test_many_random_regions_match_opencv() -> None:
    rng = np.random.default_rng(5)
    b = (cv2.GaussianBlur(rng.random((120, 160)), (0, 0), 2.0) > 0.52).astype(np.uint8)
    _n, _labels, stats, _ = cv2.connectedComponentsWithStats(b, connectivity=8)
    expected = sorted((int(s[4]), tuple(int(v) for v in s[:4])) for s in stats[1:])
    got = sorted((r.area, r.bbox) for r in find_blobs(b, min_area=1))
    assert got == expected and len(got) > 10


@pytest.mark.parametrize(
    ("binary", "error", "match"),
    [
        (np.zeros((4, 4), np.int32), ImageTypeError, "bool or uint8"),
        (np.zeros((4, 4, 3), np.uint8), ImageError, "H x W"),
        (np.zeros((0, 4), np.uint8), ImageError, "empty"),
        ("not an array", ImageTypeError, "numpy array"),
    ],
)
def test_bad_binary(binary, error, match) -> None:
    with pytest.raises(error, match=match):
        find_blobs(binary)


def test_bad_min_area() -> None:
    with pytest.raises(ValueError, match="min_area"):
        find_blobs(np.zeros((3, 3), np.uint8), min_area=0)
    with pytest.raises(TypeError, match="min_area"):
        find_blobs(np.zeros((3, 3), np.uint8), min_area=2.5)  # type: ignore[arg-type]
