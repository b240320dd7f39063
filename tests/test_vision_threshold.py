"""Grey scale, Otsu and the paper's binary rule, and argument checks."""

from __future__ import annotations

import numpy as np
import pytest
from skimage.filters import threshold_otsu

from empirobot.errors import EmpirobotError
from empirobot.vision import ImageError, ImageTypeError, binarize, otsu_threshold, to_gray


def test_to_gray_uses_bt601_weights() -> None:
    rng = np.random.default_rng(0)
    bgr = rng.integers(0, 256, (20, 30, 3), dtype=np.uint8)
    b, g, r = (bgr[..., k].astype(float) for k in range(3))
    expected = 0.299 * r + 0.587 * g + 0.114 * b
    got = to_gray(bgr)
    assert got.shape == (20, 30) and got.dtype == np.uint8
    assert np.max(np.abs(got - expected)) <= 0.51  # rounded, OpenCV's fixed-point weights
    # pure colours: OpenCV's rounded BT.601 luma
    assert to_gray(np.array([[[0, 0, 255], [0, 255, 0], [255, 0, 0]]], np.uint8)).tolist() == [
        [76, 150, 29]
    ]


def test_to_gray_passes_grey_through() -> None:
    g = np.arange(12, dtype=np.uint8).reshape(3, 4)
    assert to_gray(g) is g
    assert to_gray(g[..., None]).shape == (3, 4)


def test_paper_rule_at_the_threshold() -> None:
    g = np.array([[127, 128, 129]], np.uint8)
    assert binarize(g, 128, "bright").tolist() == [[0, 1, 1]]  # grey >= T is 1
    assert binarize(g, 128, "dark").tolist() == [[1, 0, 0]]  # the object is grey < T
    assert binarize(g, 0, "bright").tolist() == [[1, 1, 1]]
    assert binarize(g, 256, "bright").tolist() == [[0, 0, 0]]


def test_sides_are_complementary() -> None:
    g = np.random.default_rng(1).integers(0, 256, (40, 50), dtype=np.uint8)
    for t in (1, 64, 128, 200, 255):
        assert np.all(binarize(g, t, "dark") + binarize(g, t, "bright") == 1)


def test_otsu_lands_in_the_valley() -> None:
    rng = np.random.default_rng(2)
    g = np.concatenate([rng.normal(60, 8, 3000), rng.normal(190, 8, 5000)])
    g = np.clip(g, 0, 255).astype(np.uint8).reshape(80, 100)
    t = otsu_threshold(g)
    assert t == threshold_otsu(g) + 1  # skimage: foreground is grey > t; here grey >= T
    labels = np.concatenate([np.zeros(3000), np.ones(5000)]).reshape(80, 100)
    assert np.array_equal(binarize(g, t, "bright"), labels)  # the modes are separated
    assert binarize(g, "auto", "bright").sum() == binarize(g, t, "bright").sum()
    # two values only: T separates them
    two = np.array([[10, 10, 200, 200]], np.uint8)
    assert binarize(two, "auto", "bright").tolist() == [[0, 0, 1, 1]]


def test_otsu_constant_image_gives_the_default() -> None:
    assert otsu_threshold(np.full((5, 5), 77, np.uint8)) == 128


@pytest.mark.parametrize(
    ("image", "error", "match"),
    [
        ([[1, 2]], ImageTypeError, "numpy array"),
        (np.zeros((4, 4), np.float32), ImageTypeError, "dtype uint8"),
        (np.zeros((4, 4, 4), np.uint8), ImageError, r"H x W x 3"),
        (np.zeros((0, 0), np.uint8), ImageError, "empty"),
        (np.zeros((0, 5, 3), np.uint8), ImageError, "empty"),
        (np.zeros(5, np.uint8), ImageError, "shape"),
    ],
)
def test_bad_images_are_refused(image, error, match) -> None:
    with pytest.raises(error, match=match) as info:
        to_gray(image)
    assert isinstance(info.value, EmpirobotError)


def test_bad_arguments_are_refused() -> None:
    g = np.zeros((3, 3), np.uint8)
    with pytest.raises(ValueError, match="object_is"):
        binarize(g, 128, "grey")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"0\.\.256"):
        binarize(g, 300)
    with pytest.raises(ValueError, match="auto"):
        binarize(g, "otsu")
    with pytest.raises(TypeError, match="integer"):
        binarize(g, 12.5)  # type: ignore[arg-type]
    with pytest.raises(ImageError, match="H x W"):
        binarize(np.zeros((3, 3, 3), np.uint8))
