"""Staged, resumable runs: sample -> legalize -> place -> finalize -> evaluate, one folder per seed."""

from flow.stages.dispatch import run_seeds
from flow.stages.runner import RunConfig, SeedOutcome, run_seed, seed_dir

__all__ = ["RunConfig", "SeedOutcome", "run_seed", "run_seeds", "seed_dir"]
