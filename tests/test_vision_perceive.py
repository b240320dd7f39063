"""perceive on the shipped sample frame and on degenerate frames; immutability and the
buffer pool never sharing results between calls."""

from __future__ import annotations

import dataclasses
import math
from importlib.resources import files

import cv2
import numpy as np
import pytest

from empirobot.vision import ImageError, Percept, perceive, read_image

SAMPLE = files("empirobot") / "data" / "sample_frame.png"


@pytest.fixture(scope="module")
def sample() -> np.ndarray:
    return read_image(SAMPLE)


def test_sample_frame_shows_hammer_and_frame(sample: np.ndarray) -> None:
    p = perceive(sample)
    assert isinstance(p, Percept) and p.threshold == 128
    assert len(p.blobs) == 2
    frame, hammer = p.blobs  # largest first
    assert frame.area > hammer.area
    # B: the square frame drawn at centre (470, 220), 120 px outside, 60 px hole
    assert frame.kx == pytest.approx(470.0, abs=0.5) and frame.ky == pytest.approx(220.0, abs=0.5)
    assert frame.area == pytest.approx(120**2 - 60**2, rel=0.02)
    assert not frame.theta_defined  # a square has no axis
    # A: the hammer, turned by 30 degrees (clockwise on the screen), handle the thin end
    assert hammer.theta_deg == pytest.approx(30.0, abs=0.5)
    assert hammer.heading_deg == pytest.approx(-150.0, abs=0.5)
    assert not hammer.touches_border and not frame.touches_border
    assert p.binary.shape == sample.shape[:2] and p.binary.dtype == np.uint8
    assert set(np.unique(p.binary)) == {0, 1}


def test_options(sample: np.ndarray) -> None:
    auto = perceive(sample, threshold="auto")
    assert 60 < auto.threshold < 200 and len(auto.blobs) == 2
    assert len(perceive(sample, max_blobs=1).blobs) == 1
    assert perceive(sample, max_blobs=0).blobs == ()
    # bright objects on this frame: the table is one big region touching the border
    bright = perceive(sample, object_is="bright")
    assert bright.blobs[0].touches_border
    grey = perceive(cv2.cvtColor(sample, cv2.COLOR_BGR2GRAY))
    assert [b.area for b in grey.blobs] == [b.area for b in perceive(sample).blobs]


def test_all_black_all_white_and_one_pixel() -> None:
    assert perceive(np.zeros((48, 64, 3), np.uint8)).blobs == ()
    assert perceive(np.full((48, 64, 3), 255, np.uint8)).blobs == ()
    assert perceive(np.full((48, 64), 255, np.uint8), threshold="auto").blobs == ()
    img = np.full((48, 64), 255, np.uint8)
    img[10, 20] = 0
    assert perceive(img).blobs == ()  # below min_area
    (b,) = perceive(img, min_area=1).blobs
    assert (b.area, b.kx, b.ky, b.ix, b.iy, b.ixy) == (1, 20.0, 10.0, 0.0, 0.0, 0.0)
    assert not b.theta_defined and math.isnan(b.theta_deg) and math.isnan(b.heading_deg)
    assert b.pattern.sum() == 1
    d = b.to_dict()
    assert d["theta_deg"] is None and d["theta_defined"] is False


def test_bad_input() -> None:
    with pytest.raises(ImageError, match="empty"):
        perceive(np.zeros((0, 0, 3), np.uint8))
    with pytest.raises(TypeError, match="uint8"):
        perceive(np.zeros((4, 4, 3), np.float64))
    with pytest.raises(ValueError, match="max_blobs"):
        perceive(np.zeros((4, 4), np.uint8), max_blobs=-1)
    with pytest.raises(ValueError, match="pattern_scale"):
        perceive(np.zeros((4, 4), np.uint8), pattern_scale=0)


def test_results_are_immutable(sample: np.ndarray) -> None:
    p = perceive(sample)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.blobs[0].kx = 0.0  # type: ignore[misc]
    for array in (p.binary, p.blobs[0].mask, p.blobs[0].pattern):
        with pytest.raises(ValueError):
            array[0, 0] = 1


def test_results_of_calls_never_share_memory(sample: np.ndarray) -> None:
    keep = []
    for shift in range(6):  # more live results than the pool holds
        frame = np.roll(sample, 15 * shift, axis=1)
        keep.append((perceive(frame), frame))
    for p, frame in keep:
        again = perceive(frame)
        assert np.array_equal(p.binary, again.binary)
        assert [b.kx for b in p.blobs] == [b.kx for b in again.blobs]
    binaries = [p.binary for p, _ in keep]
    for i, a in enumerate(binaries):
        for b in binaries[i + 1 :]:
            assert not np.shares_memory(a, b)


def test_a_dropped_result_frees_its_buffer_for_reuse(sample: np.ndarray) -> None:
    first = perceive(sample)
    view = first.binary[:10]
    address = first.binary.__array_interface__["data"][0]
    del first
    second = perceive(np.roll(sample, 40, axis=1))  # the view still holds the old buffer
    assert second.binary.__array_interface__["data"][0] != address
    assert view.sum() == 0 or view.shape == (10, 640)
    assert np.array_equal(view, perceive(sample).binary[:10])


def test_buffer_pool_hands_out_only_unreferenced_arrays() -> None:
    from empirobot.vision._buffers import recycled

    a = recycled((7, 9))
    b = recycled((7, 9))
    assert b is not a  # `a` is still referenced here
    a_id = id(a)
    view = a[2:3]
    del a
    c = recycled((7, 9))
    assert id(c) != a_id  # a view still uses it
    del view, c
    shapes = [recycled((k + 1, 3)) for k in range(6)]  # more shapes than the pool holds
    assert len({id(x) for x in shapes}) == 6
