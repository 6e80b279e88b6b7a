"""The design a run placed, found again and checked against the run's input hashes, for the stage HPWLs and
for pictures a run did not draw (`--no-plots`)."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from flow.design import Design
from flow.errors import FlowError
from flow.report.seeds import SeedView
from flow.stages.manifest import hash_files

log = logging.getLogger(__name__)


@dataclass
class FoundDesign:
    name: str
    design: Design | None
    note: str  # where it was found, or why not
    aux: Path | None = None


def _candidates(name: str, runs: Path, hints: list[Path], benchmarks: str | None) -> list[Path]:
    from flow.bookshelf.locate import find_aux

    out = [h for h in hints if h.suffix == ".aux" and h.stem == name]
    out += [a for h in hints if h.is_dir() for a in sorted(h.glob(f"{name}.aux"))]
    out += sorted((runs / "_mms" / name).glob("*.aux")) + [runs.parent / "design" / f"{name}.aux"]
    try:
        out.append(find_aux(name, benchmarks))
    except FlowError:
        pass
    return list(dict.fromkeys(p for p in out if p.is_file()))


def run_hashes(seeds: list[SeedView]) -> dict[str, str]:
    """The design files' sha256 a run recorded (metrics.json, else the sample stage's manifest)."""
    from flow.stages.folders import stage_file
    from flow.stages.manifest import read_json

    for s in seeds:
        manifest = read_json(stage_file(s.folder, "sample", "manifest")) or {}
        hashes = s.metrics.get("input_hashes") or manifest.get("inputs")
        if hashes:
            return {k: v for k, v in hashes.items() if k.startswith("design.")}
    return {}


def find_design(name: str, seeds: list[SeedView], runs: Path, hints: list[Path],
                benchmarks: str | None = None) -> FoundDesign:
    """The first candidate `.aux` whose files hash as the run's did (unchecked when the run recorded none)."""
    from flow.bookshelf import read_design

    want = run_hashes(seeds)
    mismatched = []
    for aux in _candidates(name, runs, hints, benchmarks):
        try:
            design = read_design(aux)
        except (FlowError, OSError) as exc:
            log.warning("report: cannot read %s: %s", aux, exc)
            continue
        have = hash_files({f"design.{k}": Path(p) for k, p in design.source.items() if Path(p).is_file()})
        common = set(want) & set(have)
        if not want:
            return FoundDesign(name, design, f"{aux} (the runs recorded no hashes to check it against)", aux)
        if "design.nodes" in common and all(want[k] == have[k] for k in common):
            return FoundDesign(name, design, f"{aux} (sha256 of its files as the runs recorded)", aux)
        mismatched.append(str(aux))
    if mismatched:
        return FoundDesign(name, None, f"{', '.join(mismatched)}: files differ from the ones the runs placed")
    return FoundDesign(name, None, "design files not found (pass --design PATH or set FLOW_BENCHMARKS)")


def stage_hpwl(found: FoundDesign, pl: Path | None) -> float | None:
    """Exact HPWL of a stage's placement file, None without the design or the file."""
    if found.design is None or pl is None:
        return None
    from flow.bookshelf import read_placement
    from flow.metrics import hpwl

    try:
        return float(hpwl(found.design, read_placement(pl, found.design)))
    except (FlowError, OSError, ValueError) as exc:
        log.warning("report: HPWL of %s: %s", pl, exc)
        return None
