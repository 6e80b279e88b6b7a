"""Fused CPU kernels of the built-in placer (numba).

`kernels="numba"` (PlacerParams) computes the weighted-average wirelength and its gradient in one pass per
net, like DREAMPlace's C++ operator, instead of the torch path's ten gathers and scatters over all pins
(`flow.placer.wirelength.wa_flat`, memory-bound: about a third of the placer's time at 210k cells), and the
density's charge scatter and field gather node by node over each node's stencil instead of per stencil
group (`flow.placer.density.ElectroDensity`; the Poisson solve stays torch's FFT).
Why numba (a dependency): it compiles these loops from Python source at first use (cached on disk), with no
C++ toolchain at install time; the torch path stays the reference (and the only GPU path). Same formula,
same float32 inputs; the per-net and per-node sums run in float64 and in another order, so results agree
with the torch path to float32 rounding, not bit for bit. `PlacerParams.kernels` "auto" (the default)
takes the global-placement ones from 10,000 movable nodes on the CPU (ICCAD04 ibm04: wirelength 4.4 vs
5.9 ms, density 5.7 vs 6.3 ms per evaluation) and the detailed-placement ones from 5,000 cells.
"""

from __future__ import annotations

import math

import numpy as np

try:
    import numba
except ImportError:  # the torch path works without it
    numba = None


def available() -> bool:
    return numba is not None


def _compile(fn, inline: bool = False, parallel: bool = False):
    """`fn` compiled by numba (cached on disk), or None without numba (the callers check `available`).
    `parallel`: its `prange` loops run on numba's threads (`flow.placer.threads` sets how many); every such
    loop writes only its own items, so the result is the same at every thread count."""
    if numba is None:
        return None
    return numba.njit(cache=True, nogil=True, parallel=parallel, inline="always" if inline else "never")(fn)


prange = numba.prange if numba is not None else range
# the fixed number of chunks a chunked kernel splits its items into, whatever the thread count
CHUNKS = 256


def _wa_net(allc, slot, off, a, b, wk, inv, pv, pa, pb, pg):
    """One net of `_wa_flat_grad` (pins a:b): writes each pin's dWA/dc into pg[a:b]; returns (weighted WA,
    weighted HPWL). pv, pa, pb: scratch of at least the net's size."""
    m = b - a
    mx = -math.inf
    mn = math.inf
    for t in range(m):
        v = allc[slot[a + t]] + off[a + t]
        pv[t] = v
        mx = max(mx, v)
        mn = min(mn, v)
    sa = 0.0
    sb = 0.0
    xa = 0.0
    xb = 0.0
    # exp((mn - v) / gamma) = exp((mn - mx) / gamma) / exp((v - mx) / gamma): one exponential per
    # pin, where the quotient cannot overflow (every exp((v - mx) / gamma) above e^-500)
    wide = (mx - mn) * inv > 500.0
    e_span = math.exp((mn - mx) * inv)
    for t in range(m):
        v = pv[t]
        ea = math.exp((v - mx) * inv)
        eb = math.exp((mn - v) * inv) if wide else e_span / ea
        pa[t] = ea
        pb[t] = eb
        sa += ea
        sb += eb
        xa += v * ea
        xb += v * eb
    wp = xa / sa
    wm = xb / sb
    ca = wk / sa
    cb = wk / sb
    for t in range(m):
        v = pv[t]
        pg[a + t] = pa[t] * ca * (1.0 + (v - wp) * inv) - pb[t] * cb * (1.0 - (v - wm) * inv)
    return wk * (wp - wm), wk * (mx - mn)


_wa_net_c = _compile(_wa_net, inline=True) or _wa_net


def _wa_flat_grad(allc, slot, off, start, weight, inv, grad, slot_ptr, slot_pins, pg, net_val, net_span):
    """WA of the flat x|y problem: for net k, pins start[k]:start[k+1] at allc[slot] + off; writes dWA/dc
    into `grad` (per slot) and returns (sum of weighted WA, sum of weighted HPWL). The nets run in CHUNKS
    chunks on the threads (each pin's gradient into pg, each net's terms into net_val / net_span); each
    slot then sums its pins' gradients in pin order (slot_ptr / slot_pins: the pins of each slot,
    ascending) and the nets' terms are summed in net order: the one-thread pass's sums, bit for bit."""
    n_net = len(start) - 1
    for c in prange(CHUNKS):
        k0 = c * n_net // CHUNKS
        k1 = (c + 1) * n_net // CHUNKS
        size = 1
        for k in range(k0, k1):
            size = max(size, start[k + 1] - start[k])
        pv = np.empty(size)
        pa = np.empty(size)
        pb = np.empty(size)
        for k in range(k0, k1):
            net_val[k] = 0.0
            net_span[k] = 0.0
            if start[k + 1] > start[k]:
                v, h = _wa_net_c(allc, slot, off, start[k], start[k + 1], weight[k], inv, pv, pa, pb, pg)
                net_val[k] = v
                net_span[k] = h
    for s in prange(len(grad)):
        grad[s] = 0.0
        for q in range(slot_ptr[s], slot_ptr[s + 1]):
            grad[s] += pg[slot_pins[q]]
    val = 0.0
    span = 0.0
    for k in range(n_net):
        val += net_val[k]
        span += net_span[k]
    return val, span


wa_flat_grad = _compile(_wa_flat_grad, parallel=True)


def scratch(start: np.ndarray, slot: np.ndarray, n_slots: int) -> tuple[np.ndarray, ...]:
    """The kernel's fixed arrays: each slot's pins in pin order (CSR), the per-pin gradient and the per-net
    terms."""
    order = np.argsort(slot, kind="stable").astype(np.int64)
    ptr = np.zeros(n_slots + 1, dtype=np.int64)
    np.cumsum(np.bincount(slot, minlength=n_slots), out=ptr[1:])
    n_net = len(start) - 1
    return ptr, order, np.empty(len(slot)), np.empty(n_net), np.empty(n_net)


def wa_grad(allc: np.ndarray, slot: np.ndarray, off: np.ndarray, start: np.ndarray, weight: np.ndarray,
            gamma: float, work: tuple | None = None) -> tuple[float, np.ndarray, float]:
    """(weighted WA, gradient per slot, weighted HPWL) of the flat x|y problem (see `_wa_flat_grad`);
    `work`: :func:`scratch` of (start, slot, len(allc)), made here when not given."""
    if wa_flat_grad is None:
        raise RuntimeError("placer kernels 'numba' need numba (a dependency of the package: pip install numba)")
    grad = np.empty_like(allc)
    work = scratch(start, slot, len(allc)) if work is None else work
    val, span = wa_flat_grad(allc, slot, off, start, weight, 1.0 / gamma, grad, *work)
    return float(val), grad, float(span)


def _stencil_origin(j, vx, vy, c0x, c0y, sbx, sby, reg, ibx, iby, nbx, nby, pny):
    """Node j's stencil: the fractions (fx, fy) of its stretched box's lower-left within its first bin,
    its far ends (ex, ey) in bins from that bin, and the flat index of that bin in the padded grid."""
    tx = vx[j] * ibx - c0x[j]
    ty = vy[j] * iby - c0y[j]
    ix = min(max(math.floor(tx), -1.0), nbx)
    iy = min(max(math.floor(ty), -1.0), nby)
    fx, fy = tx - ix, ty - iy
    return fx, fy, fx + sbx[j], fy + sby[j], reg[j] + (int(ix) + 1) * pny + int(iy) + 1


stencil_origin = _compile(_stencil_origin, inline=True)


BUCKET = 1024  # flat bins per bucket of the scatter's load balance


def _density_origins(vx, vy, c0x, c0y, sbx, sby, reg, kx, ky, ibx, iby, nbx, nby, pny, ofx, ofy, oex, oey,
                     obase, load):
    """Every node's `stencil_origin` into ofx..obase, on the threads; load[c, q]: the stencil bins of
    chunk c's nodes whose first bin lies in bucket q (the scatter splits the grid by it)."""
    n = len(vx)
    for c in prange(CHUNKS):
        load[c, :] = 0
        for j in range(c * n // CHUNKS, (c + 1) * n // CHUNKS):
            fx, fy, ex, ey, base = stencil_origin(j, vx, vy, c0x, c0y, sbx, sby, reg, ibx, iby, nbx, nby, pny)
            ofx[j] = fx
            ofy[j] = fy
            oex[j] = ex
            oey[j] = ey
            obase[j] = base
            load[c, base // BUCKET] += kx[j] * ky[j]


def _grid_parts(load, parts):
    """Flat-bin bounds of `parts` consecutive ranges of about equal load (bucket-aligned)."""
    per = load.sum(axis=0)
    total = per.sum()
    bounds = np.empty(parts + 1, np.int64)
    bounds[0] = 0
    acc = 0
    p = 1
    for q in range(len(per)):
        acc += per[q]
        while p < parts and acc * parts >= p * total:
            bounds[p] = (q + 1) * BUCKET
            p += 1
    for r in range(p, parts + 1):
        bounds[r] = len(per) * BUCKET
    return bounds


def _density_scatter(vx, vy, c0x, c0y, sbx, sby, sa, reg, kx, ky, ibx, iby, nbx, nby, pny, buf, ofx, ofy, oex,
                     oey, obase, parts):
    """Add each node's stretched-box overlap with the bins of its kx x ky stencil into `buf` (the padded
    flat grids of `flow.placer.density.ElectroDensity`; `reg`: its map's offset). Each thread owns a range
    of the bins and adds into it node by node in node order, so every bin gets the one-thread pass's sum,
    bit for bit, at every thread count; ofx..obase: scratch for the nodes' stencil origins; `parts`: the
    threads."""
    load = np.empty((CHUNKS, (len(buf) + BUCKET - 1) // BUCKET + 1), np.int64)
    _density_origins_c(vx, vy, c0x, c0y, sbx, sby, reg, kx, ky, ibx, iby, nbx, nby, pny, ofx, ofy, oex, oey,
                       obase, load)
    bounds = _grid_parts(load, parts)
    for p in prange(parts):
        lo, hi = bounds[p], bounds[p + 1]
        for j in range(len(vx)):
            base = obase[j]
            if base >= hi or base + (kx[j] - 1) * pny + ky[j] <= lo:
                continue
            fx, fy, ex, ey = ofx[j], ofy[j], oex[j], oey[j]
            for a in range(max(0, (lo - base - ky[j]) // pny + 1), min(kx[j], (hi - base + pny - 1) // pny)):
                ox = min(a + 1.0, ex) - max(a * 1.0, fx)
                if ox <= 0:
                    continue
                ox *= sa[j]
                col = base + a * pny
                for b in range(max(0, lo - col), min(ky[j], hi - col)):
                    oy = min(b + 1.0, ey) - max(b * 1.0, fy)
                    if oy > 0:
                        buf[col + b] += ox * oy


def _density_gather(sa, kx, ky, pny, fxb, fyb, gx, gy, ofx, ofy, oex, oey, obase):
    """Minus the overlap-weighted field over each node's stencil (the density gradient), node by node on
    the threads, at the stencil origins the scatter left in ofx..obase."""
    for j in prange(len(gx)):
        fx, fy, ex, ey, base = ofx[j], ofy[j], oex[j], oey[j], obase[j]
        sx = 0.0
        sy = 0.0
        for a in range(kx[j]):
            ox = min(a + 1.0, ex) - max(a * 1.0, fx)
            if ox <= 0:
                continue
            ox *= sa[j]
            for b in range(ky[j]):
                oy = min(b + 1.0, ey) - max(b * 1.0, fy)
                if oy > 0:
                    k = base + a * pny + b
                    sx += ox * oy * fxb[k]
                    sy += ox * oy * fyb[k]
        gx[j] = -sx
        gy[j] = -sy


def origin_scratch(n: int) -> tuple[np.ndarray, ...]:
    """The scatter's per-node stencil origins (fx, fy, ex, ey, flat base), read again by the gather."""
    return tuple(np.empty(n) for _ in range(4)) + (np.empty(n, np.int64),)


_density_origins_c = _compile(_density_origins, parallel=True)
_grid_parts = _compile(_grid_parts) or _grid_parts
_density_scatter_c = _compile(_density_scatter, parallel=True)


def density_scatter(*args) -> None:
    """`_density_scatter` on numba's threads (its bins split into as many ranges)."""
    _density_scatter_c(*args, numba.get_num_threads())


density_gather = _compile(_density_gather, parallel=True)


def slot_left(x, sl, sr, w, site):
    """Where a cell of width `w` put in a slot at `x` with space [sl, sr] goes: pushed left to end inside
    the space, on the sites counted from sl; it fits where the result is >= sl (scalars or arrays)."""
    return sl + np.floor((np.minimum(x, sr - w) - sl) / site + 1e-9) * site


_slot_left = _compile(slot_left, inline=True) or slot_left


def _ism_cost(m, pn, pw, lox, hix, loy, hiy, pxmin, pxmax, pymin, pymax, first, length, xo, yo, sl, sr, wc,
              multi, site, cost):
    """Detailed placement's independent-set matching costs: cost[i, j] = the weighted HPWL of member i's
    nets with i in member slot j of its chunk (slots past the chunk: its first slot): at the slot's y and
    its x pushed left to end in the slot's space [sl, sr], on the sites (`slot_left`;
    a multi-row member at the slot's x), summed over the pin pairs k of member m[k] (net pn[k], weight
    pw[k], pins' extent pxmin..pymax from the cell's corner) against the other pins' bbox lox..hiy
    (`flow.placer.detailed.DetailedPlacer.ism`)."""
    size = cost.shape[1]
    runs = [0]  # a member's pairs are consecutive (pairs by cell): one run each, on the threads
    for k in range(1, len(m)):
        if m[k] != m[k - 1]:
            runs.append(k)
    runs.append(len(m))
    for r in prange(len(runs) - 1):
        for k in range(runs[r], runs[r + 1]):
            _ism_pair(k, m, pn, pw, lox, hix, loy, hiy, pxmin, pxmax, pymin, pymax, first, length, xo, yo, sl, sr,
                      wc, multi, site, cost, size)


def _ism_pair(k, m, pn, pw, lox, hix, loy, hiy, pxmin, pxmax, pymin, pymax, first, length, xo, yo, sl, sr, wc,
              multi, site, cost, size):
    """Pair k's term of `_ism_cost` added into its member's row."""
    i, f, n, net, w = m[k], first[k], length[k], pn[k], pw[k]
    for j in range(size):
        c = f + j if j < n else f
        x = xo[c]
        if not multi[i]:
            t = _slot_left(x, sl[c], sr[c], wc[i], site)
            if t >= sl[c] - 1e-9:
                x = t
        sx = max(hix[net], x + pxmax[k]) - min(lox[net], x + pxmin[k])
        sy = max(hiy[net], yo[c] + pymax[k]) - min(loy[net], yo[c] + pymin[k])
        cost[i, j] += (sx + sy) * w


_ism_pair = _compile(_ism_pair, inline=True) or _ism_pair
ism_cost = _compile(_ism_cost, parallel=True)


def _luby(g_on, first, prio, alive, chosen, rounds):
    """`flow.placer.detailed._Netlist.independent`'s rounds: pins g_on (group of each grouped pin, in net
    order; nets start at `first`), groups' priorities (distinct); updates `alive` and `chosen` (all False
    on entry) in place. A net with no alive group neither beats nor blocks one (alive groups only die), so
    each round visits only the nets that still held one; such a net is blocked when its top alive group
    is chosen (the others on it are beaten, earlier choices left it no alive group). The nets and groups
    run on the threads; what they write (a group beaten, touched) is the same whichever writes first."""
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


luby = _compile(_luby, parallel=True)


# ----- detailed placement (flow.placer.detailed with kernels="numba"): the numpy path's moves, same float
# operations in the same order, so the same x and y


def _others_bbox(x, y, node, ax, ay, start, moving, lox, hix, loy, hiy):
    """Per net (pins start[k]:start[k+1] at node + anchor) the bbox of the pins not on moving nodes
    (+inf/-inf when none): `flow.placer.detailed._Netlist.others_bbox` in one pass over the pins."""
    n_net = len(start)
    n_pin = len(node)
    for k in prange(n_net):
        b = start[k + 1] if k + 1 < n_net else n_pin
        lx, hx, ly, hy = math.inf, -math.inf, math.inf, -math.inf
        for t in range(start[k], b):
            v = node[t]
            if moving[v]:
                continue
            px = x[v] + ax[t]
            py = y[v] + ay[t]
            lx = min(lx, px)
            hx = max(hx, px)
            ly = min(ly, py)
            hy = max(hy, py)
        lox[k], hix[k], loy[k], hiy[k] = lx, hx, ly, hy


def _grouped_pins(group_of_node, node, net, g_on, first):
    """The grouped pins' groups (in net order) into g_on and the first of each net holding one into
    `first`; returns their counts (`flow.placer.detailed._Netlist.independent`'s compaction)."""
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


def _rows(cx, ck, w, key_sorted, so, seg_xl, seg_xh, prev, sid, order, s_sorted, left, right, rank):
    """Cells by (segment, x), stably (np.lexsort): each cell's segment is the last whose sorted key
    (y * 1e9 + xl) is <= ck; fills order, s_sorted, left/right bounds and rank in the segment
    (`flow.placer.detailed.DetailedPlacer._rows`). `prev`: the last call's order (empty: none), the
    segments' cells taken in that order and insertion-sorted by (x, index), a stable sort's order (few
    cells moved: about linear), and `sid` (each cell's segment, in and out) kept where its key still
    brackets ck."""
    n = len(cx)
    n_seg = len(so)
    seeded = len(prev) == n
    at = np.empty(n_seg, np.int64)
    for p in range(n_seg):
        at[so[p]] = p
    count = np.zeros(n_seg + 1, np.int64)
    for i in range(n):
        p = at[sid[i]] if seeded else -1
        if p < 0 or key_sorted[p] > ck[i] or (p + 1 < n_seg and key_sorted[p + 1] <= ck[i]):
            pos = np.searchsorted(key_sorted, ck[i], side="right") - 1
            sid[i] = so[min(max(pos, 0), n_seg - 1)]
        count[sid[i] + 1] += 1
    for s in range(n_seg):
        count[s + 1] += count[s]
    fill = count[:n_seg].copy()
    for t in range(n):
        i = prev[t] if seeded else t
        order[fill[sid[i]]] = i
        fill[sid[i]] += 1
    for s in range(n_seg):
        a, b = count[s], count[s + 1]
        if seeded:
            for t in range(a + 1, b):
                i = order[t]
                u = t
                while u > a and (cx[order[u - 1]] > cx[i] or (cx[order[u - 1]] == cx[i] and order[u - 1] > i)):
                    order[u] = order[u - 1]
                    u -= 1
                order[u] = i
        elif b - a > 1:
            part = order[a:b].copy()
            o = np.argsort(cx[part], kind="mergesort")
            for t in range(b - a):
                order[a + t] = part[o[t]]
        for t in range(a, b):
            s_sorted[t] = s
            rank[t] = t - a
            left[t] = seg_xl[s] if t == a else cx[order[t - 1]] + w[order[t - 1]]
            right[t] = seg_xh[s] if t == b - 1 else cx[order[t + 1]]


def _most_pairs(pair_start):
    """The most (cell, net) pairs of one cell."""
    most = 0
    for c in range(len(pair_start) - 1):
        most = max(most, pair_start[c + 1] - pair_start[c])
    return most


def _add_window_pairs(c, k, ne, pair_start, pair_net, en, ek, eq):
    """Append cell slot c's pairs (member k of a window) to en/ek/eq, kept sorted by net (stable insertion);
    returns the new count."""
    for q in range(pair_start[c], pair_start[c + 1]):
        t = ne
        while t > 0 and en[t - 1] > pair_net[q]:
            en[t], ek[t], eq[t] = en[t - 1], ek[t - 1], eq[t - 1]
            t -= 1
        en[t], ek[t], eq[t] = pair_net[q], k, q
        ne += 1
    return ne


def _perm_positions(xs, ws, perms, cg, newx, cost):
    """newx[p, k]: member k's x under permutation p, the window's cells packed from xs[0] with its gaps kept
    in place; zeroes cost."""
    window = len(xs)
    cg[0] = 0.0
    for k in range(1, window):
        gap = xs[k] - (xs[k - 1] + ws[k - 1])
        cg[k] = gap if k == 1 else cg[k - 1] + gap
    for p in range(len(perms)):
        cum = 0.0
        for j in range(window):
            if j == 1:
                cum = ws[perms[p, 0]]
            elif j > 1:
                cum = cum + ws[perms[p, j - 1]]
            newx[p, perms[p, j]] = xs[0] + cum + cg[j]
        cost[p] = 0.0


def _add_net_cost(a, b, lo, hi, newx, ek, eq, pair_xmin, pair_xmax, pair_w, cost):
    """Add to cost[p] the x span of the net whose window pairs are a:b, its other pins spanning (lo, hi)."""
    for p in range(len(cost)):
        gmin = math.inf
        gmax = -math.inf
        for t in range(a, b):
            v = newx[p, ek[t]]
            gmin = min(gmin, v + pair_xmin[eq[t]])
            gmax = max(gmax, v + pair_xmax[eq[t]])
        cost[p] += (max(hi, gmax) - min(lo, gmin)) * pair_w[eq[a]]


def _best_perm(cost):
    """The costs in whole millionths (as `flow.placer.detailed._tie_units`, in place) and the first least."""
    for p in range(len(cost)):
        cost[p] = math.floor(cost[p] * 1e6 + 0.5)
    best = 0
    for p in range(1, len(cost)):
        if cost[p] < cost[best]:
            best = p
    return best


_most_pairs = _compile(_most_pairs, inline=True) or _most_pairs
_add_window_pairs = _compile(_add_window_pairs, inline=True) or _add_window_pairs
_perm_positions = _compile(_perm_positions, inline=True) or _perm_positions
_add_net_cost = _compile(_add_net_cost, inline=True) or _add_net_cost
_best_perm = _compile(_best_perm, inline=True) or _best_perm


def _net_span_x(net, net_start, pin_node, pin_ax, x, n_pin, n_net, moving):
    """(lo, hi) of net's pins in x, the `moving` nodes' pins left out."""
    lo = math.inf
    hi = -math.inf
    e = net_start[net + 1] if net + 1 < n_net else n_pin
    for t in range(net_start[net], e):
        v = pin_node[t]
        if not moving[v]:
            px = x[v] + pin_ax[t]
            lo = min(lo, px)
            hi = max(hi, px)
    return lo, hi


def _reorder_seq(order, s_sorted, perms, stride, x, cells, w, pair_start, pair_net, pair_xmin, pair_xmax, pair_w,
                 net_start, pin_node, pin_ax, moving, big):
    """Sequential reordering, window by window along each segment (`order`: cell slots by segment and
    x, `s_sorted` their segments), windows of len(perms[0]) cells every `stride` cells: each window's
    best permutation of its cells with the gaps kept (perms[0]: the identity), its nets' other pins at
    their current x (so every window counts, none waits for an independent set); moves x and `order` in
    place, returns the windows changed. `moving`: all False scratch over nodes. Costs in whole
    millionths, as `flow.placer.detailed._tie_units`.

    A net of more than `big` pins keeps its exact x extent (lo, hi): a window whose cells' pins cannot
    leave the open interval (lo, hi), whatever their order, leaves its span alone, so it is not scanned
    (its cost is the same for every permutation); one that is scanned has its extent measured again
    after the window moves."""
    n = len(order)
    window = perms.shape[1]
    nperm = len(perms)
    n_pin = len(pin_node)
    n_net = len(net_start)
    net_lo = np.empty(n_net)
    net_hi = np.empty(n_net)
    for net in range(n_net):
        e = net_start[net + 1] if net + 1 < n_net else n_pin
        if e - net_start[net] > big:
            net_lo[net], net_hi[net] = _net_span_x(net, net_start, pin_node, pin_ax, x, n_pin, n_net, moving)
    size = _most_pairs(pair_start) * window
    en = np.empty(size, np.int64)
    ek = np.empty(size, np.int64)
    eq = np.empty(size, np.int64)
    scanned = np.empty(size, np.int64)
    mem = np.empty(window, np.int64)
    xs = np.empty(window)
    ws = np.empty(window)
    cg = np.empty(window)
    newx = np.empty((nperm, window))
    cost = np.empty(nperm)
    total = 0
    i = 0
    while i + window <= n:
        if s_sorted[i + window - 1] != s_sorted[i]:
            i += 1  # the window would cross into the next segment: start over at its first cell
            while i < n and s_sorted[i] == s_sorted[i - 1]:
                i += 1
            continue
        ne = 0
        for k in range(window):
            c = order[i + k]
            mem[k] = c
            xs[k] = x[cells[c]]
            ws[k] = w[c]
            moving[cells[c]] = True
            ne = _add_window_pairs(c, k, ne, pair_start, pair_net, en, ek, eq)
        _perm_positions(xs, ws, perms, cg, newx, cost)
        x_end = xs[window - 1] + ws[window - 1]
        n_scanned = 0
        a = 0
        while a < ne:
            net = en[a]
            b = a + 1
            while b < ne and en[b] == net:
                b += 1
            e = net_start[net + 1] if net + 1 < n_net else n_pin
            if e - net_start[net] > big:
                reach_lo = math.inf
                reach_hi = -math.inf
                for t in range(a, b):
                    reach_lo = min(reach_lo, xs[0] + pair_xmin[eq[t]])
                    reach_hi = max(reach_hi, x_end + pair_xmax[eq[t]])
                if reach_lo > net_lo[net] and reach_hi < net_hi[net]:
                    a = b
                    continue  # its span is the same for every permutation
                scanned[n_scanned] = net
                n_scanned += 1
            lo, hi = _net_span_x(net, net_start, pin_node, pin_ax, x, n_pin, n_net, moving)
            _add_net_cost(a, b, lo, hi, newx, ek, eq, pair_xmin, pair_xmax, pair_w, cost)
            a = b
        for k in range(window):
            moving[cells[mem[k]]] = False
        best = _best_perm(cost)
        if best != 0 and cost[0] - cost[best] > 0.5:
            for k in range(window):
                x[cells[mem[k]]] = newx[best, k]
            for j in range(window):
                order[i + j] = mem[perms[best, j]]
            for t in range(n_scanned):
                net = scanned[t]
                net_lo[net], net_hi[net] = _net_span_x(net, net_start, pin_node, pin_ax, x, n_pin, n_net, moving)
            total += 1
        i += stride
    return total


def _windows(s_sorted, rank, phase, window, wslot):
    """Reordering windows: `window` consecutive cells of a segment from rank `phase` on, numbered in
    row order (-1: in no full window); returns their count."""
    n = len(s_sorted)
    nwin = 0
    for i in range(n):
        wslot[i] = -1
    for i in range(n):
        r = rank[i] - phase
        if r >= 0 and r % window == 0 and i + window - 1 < n and s_sorted[i + window - 1] == s_sorted[i]:
            for t in range(window):
                wslot[i + t] = nwin
            nwin += 1
    return nwin


def _reorder(mem, perms, x, cells, w, pair_start, pair_net, pair_xmin, pair_xmax, pair_w, lox, hix, tol):
    """Each window's (row of `mem`, x-sorted cell slots) best permutation of its cells with the gaps kept
    (perms[0]: the identity), taken when its HPWL gain in x is over `tol`: moves x in place, returns the
    count. Costs summed net by net in net order (`flow.placer.detailed.DetailedPlacer.reorder`)."""
    nwin, window = mem.shape
    nperm = len(perms)
    size = _most_pairs(pair_start) * window
    en = np.empty(size, np.int64)
    ek = np.empty(size, np.int64)
    eq = np.empty(size, np.int64)
    xs = np.empty(window)
    ws = np.empty(window)
    cg = np.empty(window)
    newx = np.empty((nperm, window))
    cost = np.empty(nperm)
    total = 0
    for wi in range(nwin):
        ne = 0
        for k in range(window):
            c = mem[wi, k]
            xs[k] = x[cells[c]]
            ws[k] = w[c]
            ne = _add_window_pairs(c, k, ne, pair_start, pair_net, en, ek, eq)
        _perm_positions(xs, ws, perms, cg, newx, cost)
        a = 0
        while a < ne:
            net = en[a]
            b = a + 1
            while b < ne and en[b] == net:
                b += 1
            _add_net_cost(a, b, lox[net], hix[net], newx, ek, eq, pair_xmin, pair_xmax, pair_w, cost)
            a = b
        best = _best_perm(cost)
        if best != 0 and cost[0] - cost[best] > tol:
            for k in range(window):
                x[cells[mem[wi, k]]] = newx[best, k]
            total += 1
    return total


def _median(sel, lo_n, hi_n, omin_p, omax_p, pair_start, pair_net, pair_w, ok, target):
    """Weighted median of each selected cell's HPWL breakpoints (lo - pin min, hi - pin max of its nets
    with other pins), as `flow.placer.detailed.DetailedPlacer._median`: breakpoints by (cell, value),
    stably, one running weight sum over all of them; fills ok and target. The cells run on the threads,
    each in its own range of the breakpoints; the running sum is one pass in breakpoint order."""
    n_sel = len(sel)
    by_cell = np.argsort(sel, kind="mergesort")
    ends = np.zeros(n_sel + 1, np.int64)
    for r in prange(n_sel):
        c = sel[by_cell[r]]
        n_c = 0
        for q in range(pair_start[c], pair_start[c + 1]):
            if math.isfinite(lo_n[pair_net[q]]):
                n_c += 2
        ends[r + 1] = n_c
    for r in range(n_sel):
        ends[r + 1] += ends[r]
    bv = np.empty(ends[n_sel])
    bw = np.empty(ends[n_sel])
    cw = np.empty(ends[n_sel])
    first = np.empty(n_sel, np.int64)
    last = np.empty(n_sel, np.int64)
    for r in prange(n_sel):
        i = by_cell[r]
        first[i] = ends[r]
        last[i] = ends[r + 1]
        _sorted_breakpoints(sel[i], ends[r], lo_n, hi_n, omin_p, omax_p, pair_start, pair_net, pair_w, bv, bw)
    for t in range(len(cw)):
        cw[t] = bw[t] if t == 0 else cw[t - 1] + bw[t]
    for i in prange(n_sel):
        f, lst = first[i], last[i]
        ok[i] = lst > f
        target[i] = 0.0
        if lst > f:
            base = cw[f - 1] if f > 0 else 0.0
            half = base + 0.5 * (cw[lst - 1] - base)
            k = min(max(np.searchsorted(cw, half, side="left"), f), lst - 1)
            k2 = min(max(np.searchsorted(cw, half, side="right"), f), lst - 1)
            target[i] = 0.5 * (bv[k] + bv[k2])


def _sorted_breakpoints(c, f, lo_n, hi_n, omin_p, omax_p, pair_start, pair_net, pair_w, bv, bw):
    """Cell c's breakpoints (lows, then highs, of its nets with other pins) into bv / bw from f on,
    stably insertion-sorted by value."""
    pos = f
    for half in range(2):
        for q in range(pair_start[c], pair_start[c + 1]):
            net = pair_net[q]
            if math.isfinite(lo_n[net]):
                bv[pos] = lo_n[net] - omin_p[q] if half == 0 else hi_n[net] - omax_p[q]
                bw[pos] = pair_w[q]
                pos += 1
    for t in range(f + 1, pos):
        v, u = bv[t], bw[t]
        r = t
        while r > f and bv[r - 1] > v:
            bv[r], bw[r] = bv[r - 1], bw[r - 1]
            r -= 1
        bv[r], bw[r] = v, u


_sorted_breakpoints = _compile(_sorted_breakpoints, inline=True) or _sorted_breakpoints


def _gain_x(sel, old_x, new_x, lox, hix, omin_p, omax_p, pair_start, pair_net, pair_w, gain):
    """HPWL gain in x of moving each selected cell from old_x to new_x, its pairs summed in pair order
    (`flow.placer.detailed.DetailedPlacer._pair_gain_x`)."""
    for i in prange(len(sel)):
        g = 0.0
        for q in range(pair_start[sel[i]], pair_start[sel[i] + 1]):
            net = pair_net[q]
            lo, hi, w = lox[net], hix[net], pair_w[q]
            before = (max(hi, old_x[i] + omax_p[q]) - min(lo, old_x[i] + omin_p[q])) * w
            after = (max(hi, new_x[i] + omax_p[q]) - min(lo, new_x[i] + omin_p[q])) * w
            g += before - after
        gain[i] = g


def _pair_cost(c, X, Y, lox, hix, loy, hiy, pair_start, pair_net, pair_xmin, pair_xmax, pair_ymin, pair_ymax,
               pair_w, cost):
    """cost[i, j]: the weighted HPWL of the nets of cell slot c[i] with its lower-left at X[i, j], Y[i, j]
    (others' bbox lox..hiy), its pairs summed in pair order (`flow.placer.detailed.DetailedPlacer._pair_cost`,
    `_cost_at`)."""
    for i in prange(len(c)):
        for j in range(X.shape[1]):
            x, y = X[i, j], Y[i, j]
            v = 0.0
            for q in range(pair_start[c[i]], pair_start[c[i] + 1]):
                net = pair_net[q]
                sx = max(hix[net], x + pair_xmax[q]) - min(lox[net], x + pair_xmin[q])
                sy = max(hiy[net], y + pair_ymax[q]) - min(loy[net], y + pair_ymin[q])
                v += (sx + sy) * pair_w[q]
            cost[i, j] = v


others_bbox = _compile(_others_bbox, parallel=True)
grouped_pins = _compile(_grouped_pins)
rows = _compile(_rows)
windows = _compile(_windows)
reorder = _compile(_reorder)
_net_span_x = _compile(_net_span_x, inline=True) or _net_span_x
reorder_seq = _compile(_reorder_seq)
median = _compile(_median, parallel=True)
gain_x = _compile(_gain_x, parallel=True)
pair_cost = _compile(_pair_cost, parallel=True)
