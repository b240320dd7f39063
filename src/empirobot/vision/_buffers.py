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


def recycled(shape: tuple[int, ...], dtype: type = np.uint8) -> np.ndarray:
    """A writeable array of `shape` and `dtype` that nothing outside this pool references
    (its contents are garbage)."""
    pool: list[np.ndarray] = getattr(_local, "pool", None) or []
    _local.pool = pool
    for arr in pool:
        # References: the pool list, the loop variable and getrefcount's argument.
        if sys.getrefcount(arr) <= 3 and arr.shape == shape and arr.dtype == dtype:
            arr.flags.writeable = True
            return arr
    arr = np.empty(shape, dtype)
    if len(pool) < _POOL_SIZE:
        pool.append(arr)
    else:  # replace a pooled array nobody uses (of another shape), if there is one
        for k, old in enumerate(pool):
            if sys.getrefcount(old) <= 3:
                pool[k] = arr
                break
    return arr
