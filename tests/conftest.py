"""Shared fixtures: the real benchmarks under $FLOW_BENCHMARKS (default ../shared/benchmarks)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = Path(os.environ.get("FLOW_BENCHMARKS", ROOT.parent / "shared" / "benchmarks")).resolve()
REFERENCE = BENCH.parent / "reference"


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
