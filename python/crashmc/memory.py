"""Memory of batch results: the cache that recycles large output columns.

A fresh page costs a fault and the kernel's zeroing the first time it is written, which for
large batches takes about as long as the solve. Output columns of 4 MiB or more (2**19
samples and up) therefore have buffers of their own; when the last reference to such a
column goes, its buffer joins a process-wide cache of recently freed buffers, and a later
call that needs a column of the same length takes it, pages already mapped. Repeated large
calls then run near the speed of ``out=`` refills without passing results around.

The cache keeps at most ``limit`` bytes, the most recently freed buffers first. By default
the limit is an eighth of the machine's memory, between 256 MiB and 4 GiB (3 GiB on 24 GiB:
the columns of one 10**7-sample crash3 call); ``column_cache(0)`` turns the cache off and
frees what it holds. Smaller columns are rows of one 2-D array per call and are not cached.
"""

from __future__ import annotations

import numbers
from typing import NamedTuple, Optional

import numpy as np

from crashmc import _core
from crashmc.errors import InputError


class ColumnCache(NamedTuple):
    """State of the column cache, in bytes."""

    held: int
    limit: int


def column_cache(limit: Optional[int] = None) -> ColumnCache:
    """The column cache's state; with ``limit`` (bytes, an int >= 0), sets its bound first,
    freeing the oldest buffers beyond it (0 frees them all and turns the cache off)."""
    if limit is not None:
        if isinstance(limit, (bool, np.bool_)) or not isinstance(limit, numbers.Integral) or limit < 0:
            raise InputError("limit", "must be a number of bytes (an int >= 0)", limit)
        limit = min(int(limit), 2**63 - 1)  # more than any machine's memory: no bound
    held, bound = _core.column_cache(limit)
    return ColumnCache(held, bound)
