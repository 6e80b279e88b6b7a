"""Staged, resumable runs: sample -> legalize -> place -> finalize -> evaluate, one folder per seed."""

from flow.stages.runner import RunConfig, SeedOutcome, run_seed, run_seeds, seed_dir

__all__ = ["RunConfig", "SeedOutcome", "run_seed", "run_seeds", "seed_dir"]
