"""Image files as the `identify` and `art1` commands see them: one file perceived (and its
Fig. 2 picture written), the blobs' 80 x 80 patterns of many files, and where
``--save-binary`` writes each file's picture.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from empirobot.errors import EmpirobotError
from empirobot.modelfile import check_output_path
from empirobot.vision.blobs import DEFAULT_MIN_AREA
from empirobot.vision.draw import draw_blobs
from empirobot.vision.image_io import IMAGE_SUFFIXES, read_image, write_image
from empirobot.vision.pattern import PATTERN_SIZE
from empirobot.vision.perceive import Percept, no_blobs_reason, perceive
from empirobot.vision.threshold import DEFAULT_THRESHOLD, ObjectSide


@dataclass(frozen=True)
class BlobPattern:
    """One blob's pattern: the file, the blob's number in it (1 = the largest), whether it
    touches the image border, and its 80 x 80 pattern flattened to bool (6400,)."""

    path: Path
    blob: int
    touches_border: bool
    pattern: np.ndarray


@dataclass(frozen=True)
class Patterns:
    """The patterns of some blobs, in order: which blob each is, and X, the patterns as the
    rows of a bool (n, 6400) array (the input of an ART-1 network)."""

    blobs: tuple[BlobPattern, ...]

    def __len__(self) -> int:
        return len(self.blobs)

    @property
    def X(self) -> np.ndarray:
        if not self.blobs:
            return np.zeros((0, PATTERN_SIZE * PATTERN_SIZE), bool)
        return np.array([b.pattern for b in self.blobs])


@dataclass(frozen=True)
class FrameFile:
    """One image file perceived: its path, the image's shape (H, W[, 3]) in pixels, the
    side of the threshold its parts are on, and what `perceive` found."""

    path: Path
    shape: tuple[int, ...]
    object_is: ObjectSide
    percept: Percept

    @property
    def no_blobs_reason(self) -> str:
        """Why the frame has no blobs ("" when it has some)."""
        return "" if self.percept.blobs else no_blobs_reason(self.percept, self.object_is)

    @property
    def patterns(self) -> Patterns:
        """Each blob's pattern, largest blob first."""
        return Patterns(
            tuple(
                BlobPattern(self.path, k, b.touches_border, b.pattern.reshape(-1))
                for k, b in enumerate(self.percept.blobs, start=1)
            )
        )

    def record(self) -> dict[str, object]:
        """The file, threshold and blobs' features as JSON-ready values."""
        return {
            "file": str(self.path),
            "threshold": self.percept.threshold,
            "blobs": [b.to_dict() for b in self.percept.blobs],
        }


def look_at(
    path: str | os.PathLike[str],
    *,
    threshold: int | str = DEFAULT_THRESHOLD,
    object_is: ObjectSide = "dark",
    min_area: int = DEFAULT_MIN_AREA,
    normalize_rotation: bool = False,
    save_binary: Path | None = None,
) -> FrameFile:
    """Read and perceive one image file (see `perceive`); with `save_binary`, write its
    binary image with each blob's outline, centroid and axis there (Fig. 2). A bad file
    raises an EmpirobotError (`ImageError`) that names it."""
    image = read_image(path)
    percept = perceive(
        image,
        threshold=threshold,
        object_is=object_is,
        min_area=min_area,
        normalize_rotation=normalize_rotation,
    )
    if save_binary is not None:
        write_image(save_binary, draw_blobs(percept.binary, percept))
    return FrameFile(Path(path), image.shape, object_is, percept)


def read_patterns(path: str | os.PathLike[str], threshold: int = DEFAULT_THRESHOLD) -> FrameFile:
    """One file perceived for ART-1: dark parts, each pattern turned to its principal axis."""
    return look_at(path, threshold=threshold, normalize_rotation=True)


def patterns_of(
    paths: Sequence[str | os.PathLike[str]], threshold: int = DEFAULT_THRESHOLD
) -> Patterns:
    """The patterns of every blob of every file, in order; EmpirobotError when a file
    cannot be read or when no file shows a part (with the first three files' reasons)."""
    frames = [read_patterns(p, threshold) for p in paths]
    found = Patterns(tuple(b for f in frames for b in f.patterns.blobs))
    if not found.blobs:
        why = [f"{f.path}: {f.no_blobs_reason}" for f in frames]
        raise EmpirobotError(f"no parts found in the images ({'; '.join(why[:3])})")
    return found


def binary_paths(out: Path, images: Sequence[Path]) -> list[Path]:
    """Where --save-binary writes each image's picture: OUT itself for one image; for
    several, OUT's stem + "-" + the image's stem (OUT.png, a.jpg -> OUT-a.png), with -2, -3
    ... added when two images share a stem.

    >>> binary_paths(Path("fig.png"), [Path("a.jpg"), Path("x/a.png"), Path("b.bmp")])
    [PosixPath('fig-a.png'), PosixPath('fig-a-2.png'), PosixPath('fig-b.png')]
    """
    if len(images) == 1:
        return [out]
    paths: list[Path] = []
    seen: set[Path] = set()
    for image in images:
        stem, n = f"{out.stem}-{image.stem}", 1
        candidate = out.with_name(f"{stem}{out.suffix}")
        while candidate in seen:
            n += 1
            candidate = out.with_name(f"{stem}-{n}{out.suffix}")
        seen.add(candidate)
        paths.append(candidate)
    return paths


def binary_outputs(out: Path | None, images: Sequence[Path]) -> list[Path | None]:
    """`binary_paths`, each checked as an output (`check_output_path`: an image extension,
    an existing folder, never one of the images) before anything is read; all None when
    `out` is None."""
    if out is None:
        return [None] * len(images)
    paths = binary_paths(out, images)
    for p in paths:
        check_output_path(p, suffixes=IMAGE_SUFFIXES, inputs=tuple(images), option="--save-binary")
    return list(paths)
