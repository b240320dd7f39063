"""Re-usable frame-sized buffers, so a frame's fresh memory pages are not faulted in again
on every call.

A new 640 x 480 array costs about 0.1 ms in page faults here (the C allocator returns the
freed pages to the system between frames), as much as the whole threshold step. `recycled`
hands out a pooled array only when nothing else refers to it any more (no Percept, view or
user variable: checked by reference count), so results are never shared between calls.
"""

from __future__ import annotations

import sys
import threading

import numpy as np

_POOL_SIZE = 4
_local = threading.local()
_unused_count: int | None = None


def _refcount_when_unused() -> int:
    """What sys.getrefcount reports, in the loop below, for an array only the pool holds
    (measured once, so the check follows the interpreter's own counting)."""
    global _unused_count
    if _unused_count is None:
        pool = [np.empty(1)]
        for arr in pool:
            _unused_count = sys.getrefcount(arr)
    return _unused_count


def recycled(shape: tuple[int, ...], dtype: type = np.uint8) -> np.ndarray:
    """A writeable array of `shape` and `dtype` that nothing outside this pool references
    (its contents are garbage)."""
    unused = _refcount_when_unused()
    pool: list[np.ndarray] = getattr(_local, "pool", None) or []
    _local.pool = pool
    spare = None  # an unused pooled array of another shape, to make room
    for arr in pool:
        if sys.getrefcount(arr) <= unused:
            if arr.shape == shape and arr.dtype == dtype:
                arr.flags.writeable = True
                return arr
            spare = arr
    new = np.empty(shape, dtype)
    if len(pool) < _POOL_SIZE:
        pool.append(new)
    elif spare is not None:
        pool[next(k for k in range(len(pool)) if pool[k] is spare)] = new
    return new
