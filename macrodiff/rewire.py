"""Degree-preserving configuration-model rewiring of a design's macro graph (training augmentation).

The macro graph is bipartite: macros and the nets they have pins on. Every macro pin is a stub
(macro, centre-relative offset) sitting in a net slot. Rewiring shuffles the stubs over the slots:
each macro keeps its number of pins (and its own pin offsets, which stay inside the macro), each
net keeps its number of macro pins; std-cell and pad pins are untouched. Random swaps then remove
most repeated (macro, net) pairs that the shuffle creates.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from flow.design import MACRO, Design


def macro_pins(design: Design) -> np.ndarray:
    """Indices of the pins that sit on macros."""
    return np.flatnonzero(design.kind[design.pin_node] == MACRO)


def _duplicates(net: np.ndarray, node: np.ndarray) -> np.ndarray:
    """Positions (into the stub arrays) of stubs whose (net, node) pair occurs earlier."""
    key = net.astype(np.int64) * (int(node.max()) + 1) + node
    _, first = np.unique(key, return_index=True)
    dup = np.ones(len(key), dtype=bool)
    dup[first] = False
    return np.flatnonzero(dup)


def rewire(design: Design, seed: int = 0, fix_rounds: int = 20, name: str | None = None) -> Design:
    """A rewired copy of ``design`` (same nodes, placement, rows; macro pins shuffled over nets)."""
    rng = np.random.default_rng(seed)
    mp = macro_pins(design)
    if len(mp) < 2:
        return replace(design, name=name or design.name, _kind=None, _index=None)
    net = design.pin_net[mp]
    perm = rng.permutation(len(mp))
    for _ in range(fix_rounds):  # swap duplicated stubs with random partners
        dup = _duplicates(net, design.pin_node[mp[perm]])
        if len(dup) == 0:
            break
        partner = rng.integers(0, len(mp), size=len(dup))
        for i, j in zip(dup.tolist(), partner.tolist(), strict=True):  # one swap at a time keeps a permutation
            perm[i], perm[j] = perm[j], perm[i]
    src = mp[perm]  # the stub that now fills slot mp[k]
    pin_node = design.pin_node.copy()
    pin_dx, pin_dy, pin_dir = design.pin_dx.copy(), design.pin_dy.copy(), design.pin_dir.copy()
    pin_node[mp], pin_dx[mp], pin_dy[mp], pin_dir[mp] = (
        design.pin_node[src], design.pin_dx[src], design.pin_dy[src], design.pin_dir[src])
    return replace(design, name=name or design.name, pin_node=pin_node, pin_dx=pin_dx, pin_dy=pin_dy,
                   pin_dir=pin_dir, _kind=None, _index=None)


def macro_degrees(design: Design) -> tuple[np.ndarray, np.ndarray]:
    """(pins per node counted over macro pins, macro pins per net)."""
    mp = macro_pins(design)
    return (np.bincount(design.pin_node[mp], minlength=design.num_nodes),
            np.bincount(design.pin_net[mp], minlength=design.num_nets))
