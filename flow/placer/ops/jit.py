"""How the placer's numba kernels are compiled: one decorator, numba's `prange`, the fixed chunk count.

numba is a dependency (pyproject): it compiles these loops from Python source at first use (cached on
disk), with no C++ toolchain at install time. A `parallel` kernel runs its `prange` loops on numba's
threads (`flow.placer.threads` sets how many); every such loop writes only its own items and every sum
keeps the one-thread order, so its result is the same, bit for bit, at every thread count.
"""

from __future__ import annotations

from collections.abc import Callable

import numba

prange = numba.prange
# the fixed number of chunks a chunked kernel splits its items into, whatever the thread count
CHUNKS = 256


def kernel(fn: Callable, inline: bool = False, parallel: bool = False) -> Callable:
    """`fn` compiled by numba (cached on disk, GIL released); `inline`: inlined into the kernels that call
    it; `parallel`: its `prange` loops on numba's threads."""
    return numba.njit(cache=True, nogil=True, parallel=parallel, inline="always" if inline else "never")(fn)


def thread_count() -> int:
    """The threads numba's parallel kernels run on now."""
    return int(numba.get_num_threads())
