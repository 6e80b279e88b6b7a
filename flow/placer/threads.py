"""How many threads the placers use: the one place they are set.

The built-in placer's numba kernels (flow.placer.ops) run their `prange` loops on numba's threads; each
such loop writes only its own items, and every sum keeps the one-thread order, so a placement is the same bit
for bit at every thread count. torch stays on one thread inside a seed (its reductions change with the thread
count); global placement's per-node vector arithmetic runs in numba kernels instead, torch's bits
(flow.placer.ops.vector). The density's FFT passes run on scipy.fft's own threads on the CPU (that many
workers share the lines of a pass, each line transformed alone) and on fixed blocks of lines elsewhere
(flow.placer.ops.dct), the same bits at every count.
DREAMPlace gets the same count as its `num_threads` (flow.dreamplace.params.default_threads).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

from flow.errors import FlowError


def machine_cores() -> int:
    """The cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def resolve_threads(threads: int | None) -> int:
    """The thread count for `--threads N` (0 or None: $OMP_NUM_THREADS when set, else every core)."""
    if threads is None or threads == 0:
        env = os.environ.get("OMP_NUM_THREADS", "").strip()
        return int(env) if env.isdigit() and int(env) > 0 else machine_cores()
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 0:
        raise FlowError(f"--threads {threads!r}: expected a whole number >= 0 (0: every core)")
    return threads


_in_force: list[int] = []  # the counts of the placer_threads blocks we are in, innermost last


def configured_threads() -> int:
    """The count of the innermost `placer_threads` block (an external placer's num_threads), else what
    `--threads 0` means here."""
    return _in_force[-1] if _in_force else resolve_threads(0)


def current_threads() -> int:
    """The threads the numba kernels run on now."""
    import numba

    return int(numba.get_num_threads())


@contextmanager
def placer_threads(threads: int | None) -> Iterator[int]:
    """Inside: the numba kernels on `threads` threads (resolved, capped at numba's pool), torch on one;
    yields the count in force. Both are restored on the way out."""
    import numba
    import torch

    n = min(resolve_threads(threads), int(numba.config.NUMBA_NUM_THREADS))
    before_numba = numba.get_num_threads()
    numba.set_num_threads(n)
    before_torch = torch.get_num_threads()
    torch.set_num_threads(1)
    _in_force.append(resolve_threads(threads))
    try:
        yield n
    finally:
        _in_force.pop()
        torch.set_num_threads(before_torch)
        numba.set_num_threads(before_numba)
