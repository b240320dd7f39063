"""Errors of the vision front end.

They are `EmpirobotError`s (the command line prints them as one line, no traceback) and also
`ValueError` / `TypeError`, so library callers can catch the usual Python types.
"""

from __future__ import annotations

from empirobot.errors import EmpirobotError


class ImageError(EmpirobotError, ValueError):
    """An image (array or file) that cannot be used: empty, too big, damaged, wrong shape."""


class ImageTypeError(EmpirobotError, TypeError):
    """An image argument of the wrong type or dtype (not a uint8 numpy array)."""
