"""Macro legalizer entry point (the agreed interface); the implementation lives in :mod:`flow.macrolegal`."""

from flow.macrolegal import MacroLegalization, legalize_macros, obstacles_of

__all__ = ["MacroLegalization", "legalize_macros", "obstacles_of"]
