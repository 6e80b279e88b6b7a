"""Shared fixtures: the real benchmarks under $FLOW_BENCHMARKS (default ../shared/benchmarks)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

# Under pytest-xdist the workers share the machine's cores, so each runs the placer's kernels on one thread:
# numba's OpenMP threads meet at every loop's end, and a thread another worker has descheduled holds the
# others there (ibm01's halo test: 73 s on 2 workers at 2 threads each, 10 s alone; 22 s at 2 threads and
# 12 s at 1 beside a busy core). Subprocesses get OMP_NUM_THREADS=1 (what `--threads 0` reads); the thread
# tests set their counts themselves.
XDIST_WORKER = bool(os.environ.get("PYTEST_XDIST_WORKER"))
if XDIST_WORKER:
    os.environ.setdefault("OMP_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
BENCH = Path(os.environ.get("FLOW_BENCHMARKS", ROOT.parent / "shared" / "benchmarks")).resolve()
REFERENCE = BENCH.parent / "reference"


@pytest.fixture(autouse=True, scope="session")
def _one_kernel_thread_per_worker():
    """On an xdist worker, the placer's threads default to one (see XDIST_WORKER): the flow's own
    `placer_threads` block around the whole session, the thread tests' blocks nested inside it."""
    if not XDIST_WORKER:
        yield
        return
    from flow.placer.threads import placer_threads

    with placer_threads(1):
        yield


def bench_aux(rel: str) -> Path:
    p = BENCH / rel
    if not p.exists():
        pytest.skip(f"benchmark {p} not available")
    return p


@pytest.fixture(scope="session")
def ibm01_aux() -> Path:
    return bench_aux("iccad04/ibm01/ibm01.aux")


@pytest.fixture(scope="session")
def ibm01(ibm01_aux):
    from flow.bookshelf import read_design

    return read_design(ibm01_aux)
