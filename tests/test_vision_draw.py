"""The Fig. 2 picture: outline, centroid and axis drawn where the blob is."""

from __future__ import annotations

import numpy as np
import pytest

from empirobot.vision import draw_blobs, perceive
from empirobot.vision.draw import AXIS_BGR, CENTROID_BGR, OUTLINE_BGR


def frame() -> np.ndarray:
    img = np.full((120, 160, 3), 230, np.uint8)
    img[40:60, 30:110] = 20  # a bar along x, centroid (69.5, 49.5)
    return img


def has_colour(img: np.ndarray, bgr, region=np.s_[:, :]) -> bool:
    return bool(np.all(img[region] == bgr, axis=-1).any())


def test_binary_picture_has_outline_centroid_and_axis() -> None:
    p = perceive(frame())
    pic = draw_blobs(p.binary, p)
    assert pic.shape == (120, 160, 3) and pic.dtype == np.uint8
    assert has_colour(pic, (255, 255, 255)) and has_colour(pic, (0, 0, 0))
    assert has_colour(pic, OUTLINE_BGR, np.s_[38:42, 30:110])  # on the top edge
    assert has_colour(pic, CENTROID_BGR, np.s_[46:53, 66:73])
    assert has_colour(pic, AXIS_BGR, np.s_[48:52, 35:60])  # the axis runs along x
    assert not has_colour(pic, OUTLINE_BGR, np.s_[80:, :])  # nothing far from the blob


def test_draws_on_a_colour_frame_too() -> None:
    img = frame()
    p = perceive(img)
    pic = draw_blobs(img, p)
    assert pic is not img and has_colour(pic, OUTLINE_BGR)
    assert np.array_equal(img, frame())  # the input is not drawn on


def test_bad_input() -> None:
    p = perceive(frame())
    with pytest.raises(ValueError, match="binary"):
        draw_blobs(np.zeros((4, 4, 4), np.uint8), p)
