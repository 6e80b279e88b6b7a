"""Routability-driven cell inflation: DREAMPlace's routability mode (``dreamplace/ops/adjust_node_area``)
on the flow's RUDY congestion map (:mod:`flow.metrics.congestion`).

A node in a g-cell of congestion c asks for its area times ``clamp(c ** exponent, 1 / max_rate,
max_rate)`` (DREAMPlace's ``route_opt_adjust_exponent`` 2 and ``max_route_opt_adjust_rate`` 2); only the
growth counts, and the growth of all nodes together is scaled down to at most ``budget`` (DREAMPlace: 10 %
of the whitespace a round). DREAMPlace weights a node by every g-cell its box overlaps; here a node takes
the g-cell of its centre (a std cell is a fraction of a g-cell), one vectorised lookup.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flow.metrics.congestion import gcell_of


@dataclass(frozen=True)
class Inflation:
    """Area ratios (>= 1) per node, and what a round asked for and got, in area units."""

    ratio: np.ndarray
    wanted: float  # the growth before the budget (DREAMPlace's route area increment)
    granted: float  # after it


def inflation(congestion: np.ndarray, box, cx: np.ndarray, cy: np.ndarray, area: np.ndarray, *, budget: float,
              exponent: float = 2.0, max_rate: float = 2.0) -> Inflation:
    """Each node's area ratio from the congestion of its centre's g-cell (the module docstring's rule)."""
    ix, iy = gcell_of(box, congestion.shape, cx, cy)
    want = np.clip(np.asarray(congestion)[ix, iy] ** exponent, 1.0 / max_rate, max_rate)
    grow = np.asarray(area, float) * np.maximum(want - 1.0, 0.0)
    wanted = float(grow.sum())
    scale = min(1.0, max(budget, 0.0) / wanted) if wanted > 0 else 0.0
    return Inflation(1.0 + scale * np.maximum(want - 1.0, 0.0), wanted, scale * wanted)
