"""Image pre-processing (paper section 2): grey, binary, blobs, features, patterns.

    from empirobot.vision import perceive, read_image
    percept = perceive(read_image("frame.png"))     # dark parts on a light table, T = 128
    for blob in percept.blobs:                      # largest first
        blob.kx, blob.ky, blob.theta_deg, blob.pattern   # eq. (2), (6), 80 x 80 bool

Modules: image_io (files), threshold (grey, Otsu, binary), blobs (connected regions),
features (eq. 1-6), pattern (80 x 80 subfields), perceive (one frame -> Percept),
marker (the red gripper marker), draw (Fig. 2 pictures), files (image files as the identify
and art1 commands see them).
"""

from empirobot.vision.blobs import Region, find_blobs
from empirobot.vision.draw import draw_blobs
from empirobot.vision.errors import ImageError, ImageTypeError
from empirobot.vision.features import Features, blob_features
from empirobot.vision.image_io import read_image
from empirobot.vision.marker import find_marker
from empirobot.vision.pattern import PATTERN_SIZE, blob_pattern
from empirobot.vision.perceive import Blob, Percept, perceive
from empirobot.vision.threshold import binarize, otsu_threshold, to_gray

__all__ = [
    "PATTERN_SIZE",
    "Blob",
    "Features",
    "ImageError",
    "ImageTypeError",
    "Percept",
    "Region",
    "binarize",
    "blob_features",
    "blob_pattern",
    "draw_blobs",
    "find_blobs",
    "find_marker",
    "otsu_threshold",
    "perceive",
    "read_image",
    "to_gray",
]
