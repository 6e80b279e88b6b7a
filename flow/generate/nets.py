"""Nets for generated designs, built from spatial neighbourhoods of a reference placement.

Every pin "site" is a point: one per std cell and pad, several per macro (on a band inside its
boundary). A net takes a driver point and a random choice among its nearest points (scipy cKDTree),
so the reference placement has a short, known wirelength. Net degrees follow a truncated power law
tuned to the requested pins / nets ratio (mostly 2-3 pins, a tail of large nets, as in ISPD2005),
then nudged so that the pin count is exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flow.errors import FlowError


@dataclass
class PinSites:
    """Candidate pin locations: node index, centre-relative offset, absolute position."""

    node: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    x: np.ndarray
    y: np.ndarray
    priority: np.ndarray  # bool: should drive a net (macro pins, pads, one per node)


def pin_sites(
    rng: np.random.Generator,
    x: np.ndarray,
    y: np.ndarray,
    width: np.ndarray,
    height: np.ndarray,
    is_macro: np.ndarray,
    is_pad: np.ndarray,
    row_height: float,
) -> PinSites:
    """Pin sites of every node at lower-left (x, y): macros get 4..32 pins on a band inside their
    boundary, cells one pin inside their box, pads one pin at their centre. Offsets are multiples
    of 0.5 (exact in decimal)."""
    cx, cy = x + 0.5 * width, y + 0.5 * height
    single = ~is_macro
    node1 = np.flatnonzero(single)
    dx1 = np.round(rng.uniform(-0.4, 0.4, len(node1)) * width[node1] * 2) / 2
    dy1 = np.round(rng.uniform(-0.4, 0.4, len(node1)) * height[node1] * 2) / 2
    pads = is_pad[node1]
    dx1[pads] = 0.0
    dy1[pads] = 0.0
    mac = np.flatnonzero(is_macro)
    side = np.sqrt(width[mac] * height[mac])
    k = np.clip((side / max(row_height, 1.0)).astype(np.int64), 4, 32)
    node2 = np.repeat(mac, k)
    w2, h2 = width[node2], height[node2]
    # a point on the boundary band: pick an edge, a position along it, an inset of up to 10%
    edge = rng.integers(0, 4, len(node2))
    along = rng.uniform(-0.45, 0.45, len(node2))
    inset = 0.5 - rng.uniform(0.0, 0.1, len(node2))
    ux = np.where(edge < 2, along, np.where(edge == 2, -inset, inset))
    uy = np.where(edge < 2, np.where(edge == 0, -inset, inset), along)
    dx2 = np.round(ux * w2 * 2) / 2
    dy2 = np.round(uy * h2 * 2) / 2
    node = np.concatenate([node1, node2]).astype(np.int64)
    dx = np.concatenate([dx1, dx2])
    dy = np.concatenate([dy1, dy2])
    prio = np.concatenate([is_pad[node1], np.ones(len(node2), dtype=bool)])
    return PinSites(node, dx, dy, cx[node] + dx, cy[node] + dy, prio)


def degree_sequence(rng: np.random.Generator, nets: int, pins: int, max_degree: int) -> np.ndarray:
    """`nets` degrees in [2, max_degree] summing exactly to `pins`: a power law p(d) ~ d^-alpha with
    alpha tuned so the mean is pins / nets, then +-1 nudges on the larger nets to hit the total."""
    if nets <= 0:
        if pins:
            raise FlowError(f"{pins} pins requested on 0 nets")
        return np.zeros(0, dtype=np.int64)
    max_degree = int(max_degree)
    if max_degree < 2:
        raise FlowError("a net needs at least 2 pins but fewer than 2 pin sites exist")
    if pins < 2 * nets or pins > max_degree * nets:
        raise FlowError(f"cannot make {nets} nets with {pins} pins (each net needs 2..{max_degree} pins)")
    target = pins / nets
    d = np.arange(2, max_degree + 1, dtype=np.float64)

    def mean(alpha: float) -> float:
        p = d**-alpha
        return float((p * d).sum() / p.sum())

    lo, hi = -5.0, 12.0  # mean decreases with alpha
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if mean(mid) > target else (lo, mid)
    p = d ** -(0.5 * (lo + hi))
    deg = rng.choice(d.astype(np.int64), size=nets, p=p / p.sum())
    diff = pins - int(deg.sum())
    while diff != 0:
        step = 1 if diff > 0 else -1
        ok = deg < max_degree if step > 0 else deg > 2
        pref = ok & (deg >= 4)
        pool = np.flatnonzero(pref) if pref.sum() >= abs(diff) else np.flatnonzero(ok)
        take = rng.choice(pool, size=min(abs(diff), len(pool)), replace=False)
        deg[take] += step
        diff -= step * len(take)
    return deg.astype(np.int64)


def drivers(rng: np.random.Generator, sites: PinSites, num_nodes: int, nets: int) -> np.ndarray:
    """A driver site per net: every priority site (macro pins, pads), then one site of each other
    node, then random sites; truncated (priority kept) when there are fewer nets."""
    prio = np.flatnonzero(sites.priority)
    # the first site of each node not yet covered by a priority site
    covered = np.zeros(num_nodes, dtype=bool)
    covered[sites.node[prio]] = True
    _, first = np.unique(sites.node, return_index=True)
    rest = first[~covered[sites.node[first]]]
    order = np.concatenate([rng.permutation(prio), rng.permutation(rest)])
    if nets <= len(order):
        return order[:nets]
    extra = rng.integers(0, len(sites.node), size=nets - len(order))
    return np.concatenate([order, extra])


def build_nets(
    rng: np.random.Generator, sites: PinSites, num_nodes: int, nets: int, pins: int, max_degree: int | None = None
):
    """CSR nets (net_start, pin site index per pin) from neighbourhoods of the sites."""
    from scipy.spatial import cKDTree

    npts = len(sites.node)
    if max_degree is None:
        max_degree = min(1000, max(16, int(np.sqrt(max(pins, 1)))))
    max_degree = int(min(max_degree, npts))
    deg = degree_sequence(rng, nets, pins, max_degree)
    drv = drivers(rng, sites, num_nodes, nets)
    deg = rng.permutation(deg)
    net_start = np.concatenate([[0], np.cumsum(deg)]).astype(np.int64)
    pin_site = np.empty(pins, dtype=np.int64)
    pin_site[net_start[:-1]] = drv
    pts = np.column_stack([sites.x, sites.y])
    tree = cKDTree(pts)
    # small nets (the vast majority) share one query of their drivers' SMALL_K nearest sites
    small_max = int(min(SMALL_DEGREE, max_degree))
    small = np.flatnonzero(deg <= small_max)
    nb_small = None
    if len(small):
        k_small = _candidates(small_max, npts)
        _, nb_small = tree.query(pts[drv[small]], k=k_small)
        nb_small = np.asarray(nb_small, dtype=np.int64).reshape(len(small), k_small)
    for dval in np.unique(deg):
        m = int(dval) - 1
        kk = _candidates(int(dval), npts)
        if dval <= small_max:
            sel = np.flatnonzero(deg[small] == dval)
            idx = small[sel]
            nb = nb_small[sel, :kk]
        else:
            idx = np.flatnonzero(deg == dval)
            _, nb = tree.query(pts[drv[idx]], k=kk)
            nb = np.asarray(nb, dtype=np.int64).reshape(len(idx), kk)
        keys = rng.random(nb.shape)
        keys[nb == drv[idx][:, None]] = np.inf  # never the driver itself
        pick = np.argsort(keys, axis=1)[:, :m]
        chosen = np.take_along_axis(nb, pick, axis=1)
        pos = net_start[idx][:, None] + 1 + np.arange(m)[None, :]
        pin_site[pos.ravel()] = chosen.ravel()
    return net_start, pin_site


SMALL_DEGREE = 8


def _candidates(degree: int, npts: int) -> int:
    """How many nearest sites (the driver included) a net of `degree` pins draws its pins from."""
    m = degree - 1
    return int(min(npts, m + (m + 1) // 2 + 2))
