"""Reading image files: round trips, and every kind of bad file refused by name."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from empirobot.errors import EmpirobotError
from empirobot.vision import ImageError, read_image
from empirobot.vision.image_io import image_size_from_header


def write(path: Path, image: np.ndarray) -> Path:
    ok, data = cv2.imencode(path.suffix, image)
    assert ok
    path.write_bytes(data.tobytes())
    return path


def png_header_only(width: int, height: int) -> bytes:
    """A PNG signature and IHDR claiming width x height, then IEND (no pixel data)."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)

    def chunk(kind: bytes, body: bytes) -> bytes:
        return (
            struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
        )

    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IEND", b"")


@pytest.fixture
def picture() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.integers(0, 256, (30, 40, 3), dtype=np.uint8)


@pytest.mark.parametrize("suffix", [".png", ".bmp"])
def test_lossless_round_trip(tmp_path: Path, picture: np.ndarray, suffix: str) -> None:
    got = read_image(write(tmp_path / f"a{suffix}", picture))
    assert got.dtype == np.uint8 and np.array_equal(got, picture)


def test_jpeg_and_grey_files(tmp_path: Path, picture: np.ndarray) -> None:
    got = read_image(write(tmp_path / "a.jpg", picture))
    assert got.shape == (30, 40, 3)
    assert image_size_from_header((tmp_path / "a.jpg").read_bytes()) == (40, 30)
    grey = read_image(write(tmp_path / "g.png", picture[..., 0]))
    assert grey.shape == (30, 40, 3) and np.array_equal(grey[..., 2], picture[..., 0])


def test_header_sizes(tmp_path: Path, picture: np.ndarray) -> None:
    for suffix in (".png", ".bmp", ".jpg"):
        data = write(tmp_path / f"h{suffix}", picture).read_bytes()
        assert image_size_from_header(data) == (40, 30)
    assert image_size_from_header(b"GIF89a....") is None


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda p: None, "no such file"),
        (lambda p: p.mkdir(), "not a file"),
        (lambda p: p.write_bytes(b""), "empty file"),
        (lambda p: p.write_text("hello, I am text"), "not an image"),
        (lambda p: p.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 40), "PNG"),
    ],
)
def test_bad_files_are_named(tmp_path: Path, make, match: str) -> None:
    path = tmp_path / "bad.png"
    make(path)
    with pytest.raises(ImageError, match=match) as info:
        read_image(path)
    assert str(path) in str(info.value) and isinstance(info.value, EmpirobotError)


@pytest.mark.parametrize("suffix", [".png", ".jpg", ".bmp"])
def test_truncated_files(tmp_path: Path, suffix: str) -> None:
    rng = np.random.default_rng(1)
    big = rng.integers(0, 256, (200, 300, 3), dtype=np.uint8)
    data = write(tmp_path / f"full{suffix}", big).read_bytes()
    cut = tmp_path / f"cut{suffix}"
    cut.write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(ImageError, match="truncated") as info:
        read_image(cut)
    assert str(cut) in str(info.value)


def test_oversize_is_refused_from_the_header(tmp_path: Path) -> None:
    path = tmp_path / "bomb.png"
    path.write_bytes(png_header_only(100_000, 100_000))  # 10 gigapixels in 57 bytes
    with pytest.raises(ImageError, match="above the limit") as info:
        read_image(path)
    assert "100000 x 100000" in str(info.value) and str(path) in str(info.value)


def test_max_pixels_option(tmp_path: Path, picture: np.ndarray) -> None:
    path = write(tmp_path / "a.png", picture)
    with pytest.raises(ImageError, match="1,199"):
        read_image(path, max_pixels=1199)
    assert read_image(path, max_pixels=1200).shape == (30, 40, 3)


def test_zero_size_header(tmp_path: Path) -> None:
    path = tmp_path / "zero.png"
    path.write_bytes(png_header_only(0, 10))
    with pytest.raises(ImageError, match="0 x 10"):
        read_image(path)


def test_damaged_png_is_caught_by_its_checksum(tmp_path: Path, picture: np.ndarray) -> None:
    data = bytearray(write(tmp_path / "ok.png", picture).read_bytes())
    at = data.find(b"IDAT") + 10
    data[at : at + 8] = bytes(8)  # same length, wrong bytes
    path = tmp_path / "damaged.png"
    path.write_bytes(bytes(data))
    with pytest.raises(ImageError, match=r"damaged PNG .*IDAT"):
        read_image(path)


def test_jpeg_with_trailing_bytes_is_whole(tmp_path: Path, picture: np.ndarray) -> None:
    path = write(tmp_path / "a.jpg", picture)
    path.write_bytes(path.read_bytes() + b"\0" * 5000)  # some cameras append data
    assert read_image(path).shape == (30, 40, 3)
