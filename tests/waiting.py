"""Shared by the tests that talk to a board served by a thread (a pty): wait for it."""

from __future__ import annotations

import time
from collections.abc import Callable


def eventually(cond: Callable[[], bool], timeout: float = 3.0) -> bool:
    """Whether ``cond()`` became true within ``timeout`` seconds (polled every 10 ms): the
    pty is served by a thread, which handles what was sent a little later."""
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True
