"""The types a seed run shares between the runner and its stages: Stage, RunConfig, SeedOutcome, SeedContext.

Their own module so that `flow.stages.runner` (which runs stages) and `flow.stages.steps` (which defines
them) both import from here and not from each other.
"""

from __future__ import annotations

import logging
import platform
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flow.design import Design
from flow.stages.manifest import hash_files


@dataclass(frozen=True)
class Stage:
    index: int
    name: str
    output: str
    run: Callable
    request: Callable
    code: Callable | None = None  # ctx -> modules whose source is an input (a code change reruns the stage)
    method_inputs: bool = False  # the method's own input files (a checkpoint, a pl: file) are its inputs
    after_manifests: bool = False  # every earlier stage's manifest is an input (the evaluate stage)

    @property
    def tag(self) -> str:
        return stage_tag(self.index, self.name)


def stage_tag(index: int, name: str) -> str:
    """``01-sample`` ... ``05-evaluate``: the prefix of a stage's json, png and manifest files."""
    return f"{index:02d}-{name}"


@dataclass
class RunConfig:
    """Everything `flow run` takes besides the design."""

    method: str
    seeds: int = 1
    seed_base: int = 0
    placer: str = "auto"
    device: str | None = None
    out: Path = Path("runs")
    force: bool = False
    coords: str | None = None
    pads: str | None = None
    ckpt: str | None = None
    placer_params: dict = field(default_factory=dict)
    plots: bool = True
    benchmarks: str | None = None
    timeout: float = 3600.0
    placer_reason: str = ""
    options: dict = field(default_factory=dict)  # more method options (a preset variant's guidance, steps, ...)
    # the placer's threads for seeds run here (0: every core; flow.placer.threads); 1 on a Dask worker.
    # Not in any stage hash: a placement is the same at every count
    threads: int = 0

    def method_options(self) -> dict:
        return {"coords": self.coords, "pads": self.pads, "ckpt": self.ckpt, **self.options}

    def seed_list(self) -> list[int]:
        return list(range(self.seed_base, self.seed_base + self.seeds))


@dataclass
class SeedOutcome:
    design: str
    method: str
    seed: int
    folder: Path
    status: str  # "ok" | "failed"
    metrics: dict
    ran: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    reason: str = ""
    stage: str = "setup"


@dataclass
class SeedContext:
    design: Design
    cfg: RunConfig
    seed: int
    device: str
    folder: Path
    method: object
    placer: str
    placer_reason: str
    log: logging.Logger
    stage_info: dict = field(default_factory=dict)
    stage_seconds: dict = field(default_factory=dict)
    _hashes: dict | None = None

    def design_files(self) -> dict[str, Path]:
        return {f"design.{k}": Path(p) for k, p in self.design.source.items() if Path(p).is_file()}

    def input_hashes(self) -> dict[str, str]:
        if self._hashes is None:
            files = self.design_files()
            for p in getattr(self.method, "input_files", []):
                files[f"method:{p}"] = Path(p)
            if self.cfg.ckpt and Path(self.cfg.ckpt).is_file():
                files[f"ckpt:{self.cfg.ckpt}"] = Path(self.cfg.ckpt)
            self._hashes = hash_files(files)
        return self._hashes

    def versions(self) -> dict[str, str]:
        from importlib import metadata

        out = {"python": platform.python_version(), "numpy": np.__version__}
        for key, dist in (("torch", "torch"), ("flow", "macrodiff-flow")):
            try:
                out[key] = metadata.version(dist)
            except metadata.PackageNotFoundError:
                out[key] = "not installed"
        return out
