"""Exact macro legalizer (constraint-graph LP + greedy fallback); see :mod:`flow.macrolegal.legalize`."""

from flow.macrolegal.legalize import MacroLegalization, legalize_macros, obstacles_of

__all__ = ["MacroLegalization", "legalize_macros", "obstacles_of"]
