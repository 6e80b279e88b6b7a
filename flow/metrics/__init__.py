"""Exact metrics: HPWL (full, weighted, macro-level), legality, displacement, density."""

from flow.metrics.density import density_overflow
from flow.metrics.evaluate import evaluate
from flow.metrics.hpwl import hpwl, macro_hpwl, net_hpwl, pin_positions
from flow.metrics.legality import LegalityReport, check_legality

__all__ = [
    "LegalityReport",
    "check_legality",
    "density_overflow",
    "evaluate",
    "hpwl",
    "macro_hpwl",
    "net_hpwl",
    "pin_positions",
]
