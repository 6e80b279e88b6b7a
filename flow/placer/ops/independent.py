"""Independent sets of detailed placement (Luby): groups of cells, no two of which share a net, so the moves
of one pass add their gains up exactly. Two backends, the same sets from the same priorities (the numpy
reference is tested against the numba kernels in tests/placer/test_kernels.py)."""

from __future__ import annotations

import numpy as np

from flow.placer.ops.cellnets import CellNets
from flow.placer.ops.jit import kernel, prange


def luby_numpy(nl: CellNets, group_of_node: np.ndarray, n_groups: int, prio: np.ndarray, rounds: int) -> np.ndarray:
    """Luby: groups (>= 0 in `group_of_node`) whose priority `prio` (distinct) beats every group they share a
    net with; `rounds` more passes add groups none of whose nets holds a selected group. Returns a bool mask
    over groups. Works on the pins of grouped nodes only (in net order)."""
    g = group_of_node[nl.node]
    on = np.flatnonzero(g >= 0)
    chosen = np.zeros(n_groups, bool)
    if len(on) == 0:
        return chosen
    alive = np.ones(n_groups, bool)
    g_on, net_on = g[on], nl.net[on]
    first = np.flatnonzero(np.r_[True, net_on[1:] != net_on[:-1]])  # nets with a grouped pin
    cnet = np.cumsum(np.r_[False, net_on[1:] != net_on[:-1]])  # compact net id of each pin
    prio_on = prio[g_on]
    for _ in range(max(1, rounds)):
        pp = np.where(alive[g_on], prio_on, -1)
        net_max = np.maximum.reduceat(pp, first)
        # a group is a local maximum when none of its nets holds a higher priority
        beaten = np.bincount(g_on, weights=net_max[cnet] > prio_on, minlength=n_groups)
        new = alive & (beaten == 0)
        chosen |= new
        # nets holding a chosen group block every other group on them
        blocked = np.maximum.reduceat(chosen[g_on], first)
        touch = np.zeros(n_groups, bool)
        touch[g_on[blocked[cnet]]] = True
        alive &= ~touch & ~chosen
        if not alive.any():
            break
    return chosen


def luby_numba(nl: CellNets, group_of_node: np.ndarray, n_groups: int, prio: np.ndarray, rounds: int) -> np.ndarray:
    """`luby_numpy` by the kernels (grouped pins compacted, then Luby's rounds)."""
    chosen = np.zeros(n_groups, bool)
    g_on = np.empty(len(nl.node), np.int64)
    first = np.empty(nl.n_nets, np.int64)
    n_on, n_first = _grouped_pins(np.asarray(group_of_node, np.int64), nl.node, nl.net, g_on, first)
    if n_on:
        _luby(g_on[:n_on], first[:n_first], prio, np.ones(n_groups, bool), chosen, rounds)
    return chosen


def _grouped_pins(group_of_node, node, net, g_on, first):
    """The grouped pins' groups (in net order) into g_on and the first of each net holding one into
    `first`; returns their counts (`luby_numpy`'s compaction)."""
    n_on = 0
    n_first = 0
    last = -1
    for t in range(len(node)):
        q = group_of_node[node[t]]
        if q < 0:
            continue
        if net[t] != last:
            first[n_first] = n_on
            n_first += 1
        last = net[t]
        g_on[n_on] = q
        n_on += 1
    return n_on, n_first


def _luby(g_on, first, prio, alive, chosen, rounds):
    """`luby_numpy`'s rounds: pins g_on (group of each grouped pin, in net order; nets start at `first`),
    groups' priorities (distinct); updates `alive` and `chosen` (all False on entry) in place. A net with no
    alive group neither beats nor blocks one (alive groups only die), so each round visits only the nets
    that still held one; such a net is blocked when its top alive group is chosen (the others on it are
    beaten, earlier choices left it no alive group). The nets and groups run on the threads; what they
    write (a group beaten, touched) is the same whichever writes first."""
    n_net = len(first)
    n_pin = len(g_on)
    n_grp = len(prio)
    act = np.arange(n_net)
    n_act = n_net
    top_of = np.empty(n_net, np.int64)  # the group of each active net's top priority
    net_max = np.empty(n_net, np.int64)
    p_on = np.empty(n_pin, np.int64)
    for t in prange(n_pin):
        p_on[t] = prio[g_on[t]]
    for _ in range(max(1, rounds)):
        beaten = np.zeros(n_grp, np.bool_)
        for i in prange(n_act):
            c = act[i]
            b = first[c + 1] if c + 1 < n_net else n_pin
            mx = -1
            top = -1
            for t in range(first[c], b):
                if p_on[t] > mx and alive[g_on[t]]:
                    mx = p_on[t]
                    top = g_on[t]
            net_max[i] = mx
            top_of[i] = top
            for t in range(first[c], b):
                if mx > p_on[t]:
                    beaten[g_on[t]] = True
        keep = 0
        for i in range(n_act):
            if net_max[i] >= 0:
                act[keep] = act[i]
                top_of[keep] = top_of[i]
                keep += 1
        n_act = keep
        for q in prange(n_grp):
            if alive[q] and not beaten[q]:
                chosen[q] = True
        touch = np.zeros(n_grp, np.bool_)
        for i in prange(n_act):
            if chosen[top_of[i]]:  # the net's only group that can be chosen this round
                c = act[i]
                b = first[c + 1] if c + 1 < n_net else n_pin
                for t in range(first[c], b):
                    touch[g_on[t]] = True
        n_alive = 0
        for q in prange(n_grp):
            alive[q] = alive[q] and not touch[q] and not chosen[q]
            if alive[q]:
                n_alive += 1
        if n_alive == 0:
            break


_grouped_pins = kernel(_grouped_pins)
_luby = kernel(_luby, parallel=True)
