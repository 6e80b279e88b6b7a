"""One seed folder as the report reads it: metrics.json, its stages (manifest, picture, placement), the log."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from flow.stages.folders import METRICS
from flow.stages.manifest import read_json, read_metrics


@dataclass
class StageView:
    """One finished (or interrupted) stage of a seed."""

    tag: str  # 01-sample
    name: str  # sample
    seconds: float | None
    info: dict
    png: Path | None
    pl: Path | None
    params: dict = field(default_factory=dict)  # the stage's NN-<stage>.json


@dataclass
class SeedView:
    design: str
    method: str
    seed: int
    folder: Path
    metrics: dict
    stages: list[StageView]

    @property
    def status(self) -> str:
        return self.metrics.get("status") or "missing"

    @property
    def hpwl(self) -> float | None:
        h = self.metrics.get("hpwl")
        return float(h) if self.status == "ok" and h is not None else None

    def stage(self, name: str) -> StageView | None:
        return next((s for s in self.stages if s.name == name), None)

    def log_tail(self, lines: int = 12) -> str:
        log = self.folder / "run.log"
        return "\n".join(log.read_text(errors="replace").splitlines()[-lines:]) if log.is_file() else ""

    def gif(self) -> Path | None:
        """The MacroDiff+ denoising GIF the sample stage recorded (`gif` in its report), if it is still there."""
        st = self.stage("sample")
        rec = (st.params.get("report") or st.info).get("gif") if st else None
        if not rec:
            return None
        for cand in (Path(rec), self.folder / rec, self.folder / "sample" / Path(rec).name):
            if cand.is_file():
                return cand
        return None


def _stage(folder: Path, manifest: Path) -> StageView:
    tag = manifest.name.removesuffix(".manifest.json")
    man = read_json(manifest) or {}
    outputs = [folder / k for k in man.get("outputs", {}) if k.endswith(".pl")]
    png = folder / f"{tag}.png"
    return StageView(tag, man.get("stage") or tag.split("-", 1)[-1], man.get("seconds"), man.get("info") or {},
                     png if png.is_file() else None, next((p for p in outputs if p.is_file()), None),
                     read_json(folder / f"{tag}.json") or {})


def read_seed(folder: Path, design: str, method: str, seed: int) -> SeedView:
    """The seed as it is on disk (`missing` status when there is no metrics.json)."""
    metrics = read_metrics(folder / METRICS) if folder.is_dir() else {"status": "missing"}
    stages = [_stage(folder, m) for m in sorted(folder.glob("[0-9][0-9]-*.manifest.json"))] if folder.is_dir() else []
    return SeedView(design, method, seed, folder, metrics, stages)
