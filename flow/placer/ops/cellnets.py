"""What detailed placement's operators share: the netlist of the cells it moves (`CellNets`) and the
numpy reference paths' two reductions."""

from __future__ import annotations

import numpy as np

from flow.design import Design, Placement
from flow.metrics.hpwl import oriented_offsets


class CellNets:
    """Pins with lower-left-relative anchors (in net order), nets (degree >= 2), and the (cell, net) pairs of
    `cells` (by cell, then net) with each pair's pin extent from the cell's corner."""

    def __init__(self, design: Design, placement: Placement, cells: np.ndarray):
        d = design
        w, h = d.oriented_size(placement.orient)
        ox, oy = oriented_offsets(d.pin_dx, d.pin_dy, placement.orient[d.pin_node])
        deg = d.net_degree
        keep_net = deg >= 2
        pin_net = d.pin_net
        keep = keep_net[pin_net]
        self.node = d.pin_node[keep]
        self.ax = (0.5 * w[self.node] + ox[keep]).astype(float)
        self.ay = (0.5 * h[self.node] + oy[keep]).astype(float)
        new = np.cumsum(keep_net) - 1
        self.net = new[pin_net[keep]]
        self.n_nets = int(keep_net.sum())
        self.weight = d.net_weight[keep_net].astype(float)
        self.start = np.concatenate([[0], np.cumsum(np.bincount(self.net, minlength=self.n_nets))])[:-1]
        self.n_nodes = d.num_nodes
        self.n_cells = len(cells)
        self.cell_slot = np.full(d.num_nodes, -1, np.int64)
        self.cell_slot[cells] = np.arange(len(cells))
        # (cell, net) pairs
        on_cell = self.cell_slot[self.node] >= 0
        c = self.cell_slot[self.node[on_cell]]
        n = self.net[on_cell]
        key = c * self.n_nets + n
        order = np.argsort(key, kind="stable")
        key_s = key[order]
        first = np.flatnonzero(np.r_[True, key_s[1:] != key_s[:-1]])
        axs, ays = self.ax[on_cell][order], self.ay[on_cell][order]
        self.pair_cell = c[order][first]
        self.pair_net = n[order][first]
        self.pair_xmin = np.minimum.reduceat(axs, first)
        self.pair_xmax = np.maximum.reduceat(axs, first)
        self.pair_ymin = np.minimum.reduceat(ays, first)
        self.pair_ymax = np.maximum.reduceat(ays, first)
        self.pair_w = self.weight[self.pair_net]
        self.pair_start = np.concatenate([[0], np.cumsum(np.bincount(self.pair_cell, minlength=len(cells)))])

    def pairs_of(self, sel: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The (cell, net) pairs of the cell slots `sel`: their mask over the pairs, position in `sel`, net
        and weight."""
        pos = np.full(self.n_cells, -1, np.int64)
        pos[sel] = np.arange(len(sel))
        pk = pos[self.pair_cell] >= 0
        return pk, pos[self.pair_cell[pk]], self.pair_net[pk], self.pair_w[pk]

    def pins_xy(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The pins' x and y with the nodes' lower-left corners at x, y."""
        return x[self.node] + self.ax, y[self.node] + self.ay


def sum_rows(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """out[i] = sum of values[k] over k with index[k] == i (values 2-D); faster than np.add.at."""
    out = np.zeros((n, values.shape[1]))
    if len(index) == 0:
        return out
    o = np.argsort(index, kind="stable")
    idx = index[o]
    first = np.flatnonzero(np.r_[True, idx[1:] != idx[:-1]])
    out[idx[first]] = np.add.reduceat(values[o], first, axis=0)
    return out


def span(lo, hi, vmin, vmax):
    """HPWL span of a net given the others' bbox and the moving pins' extent."""
    a = np.maximum(hi, vmax) - np.minimum(lo, vmin)
    return a
