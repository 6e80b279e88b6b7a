"""Find a design by path or by name under $FLOW_BENCHMARKS (or --benchmarks DIR)."""

from __future__ import annotations

import os
from pathlib import Path

from flow.errors import FlowError


def benchmarks_dir(explicit: str | Path | None = None) -> Path | None:
    if explicit:
        return Path(explicit)
    env = os.environ.get("FLOW_BENCHMARKS")
    return Path(env) if env else None


def find_aux(design: str | Path, benchmarks: str | Path | None = None) -> Path:
    """The `.aux` of a design given as a path (to the `.aux` or its folder) or a name (`ibm01`).

    A name is looked up in any sub-folder of the benchmarks directory; ICCAD04 wins over ISPD02
    for the IBM names (the first match in sorted path order after preferring complete designs).
    """
    p = Path(design)
    if p.suffix == ".aux":
        if not p.exists():
            raise FlowError(f"{p}: file not found")
        return p
    if p.is_dir():
        auxes = sorted(p.glob("*.aux"))
        if auxes:
            return auxes[0]
    root = benchmarks_dir(benchmarks)
    if root is None:
        raise FlowError(f"design {design!r} is not a path and FLOW_BENCHMARKS / --benchmarks is not set")
    if not root.is_dir():
        raise FlowError(f"benchmarks directory {root} does not exist")
    hits = sorted(root.rglob(f"{p.name}.aux"))
    if not hits:
        raise FlowError(f"design {design!r} not found under {root}")

    def rank(aux: Path) -> tuple[int, int, str]:
        complete = aux.with_suffix(".nets").exists() or aux.with_suffix(".nets.gz").exists()
        return (0 if complete else 1, 0 if "iccad04" in str(aux) else 1, str(aux))

    return sorted(hits, key=rank)[0]


def load_design(design: str | Path, benchmarks: str | Path | None = None, allow_missing: bool = False):
    from flow.bookshelf import read_design

    return read_design(find_aux(design, benchmarks), allow_missing=allow_missing)
