"""Exact metrics: HPWL (full, weighted, macro-level), legality, displacement, density."""

from flow.metrics.hpwl import hpwl, macro_hpwl, net_hpwl, pin_positions

__all__ = ["hpwl", "macro_hpwl", "net_hpwl", "pin_positions"]
