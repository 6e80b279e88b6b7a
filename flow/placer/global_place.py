"""ePlace-style global placement: WA wirelength + electrostatic density, Nesterov, fillers,
density weight driven by the HPWL change and gamma driven by the overflow."""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np
import torch

from flow.design import Design, Placement
from flow.errors import FlowError, PlacementError
from flow.placer.nesterov import Nesterov
from flow.placer.netlist import build_netlist, resolve_order
from flow.placer.ops.backend import pick_backend
from flow.placer.ops.density import ElectroDensity, auto_bins
from flow.placer.ops.vector import nesterov_points, precondition
from flow.placer.ops.wirelength import FlatNets, wirelength_grad
from flow.placer.params import PlacerParams

log = logging.getLogger("flow.placer")


@dataclass
class GPResult:
    x: np.ndarray  # lower-left of the movable nodes (order of `mov_idx`: design order)
    y: np.ndarray
    mov_idx: np.ndarray
    iterations: int
    overflow: float
    hpwl: float
    seconds: float
    history: list  # (iteration, WA HPWL, overflow, density weight) per iteration
    density_weight: float = 0.0


def fixed_boxes(design: Design, placement: Placement, movable: np.ndarray) -> np.ndarray:
    """Boxes (xl, yl, xh, yh) of the blocking fixed nodes (terminal_NI excluded)."""
    w, h = design.oriented_size(placement.orient)
    sel = ~movable & ~design.terminal_ni & (w * h > 0)
    x, y = placement.x[sel], placement.y[sel]
    return np.stack([x, y, x + w[sel], y + h[sel]], 1) if sel.any() else np.zeros((0, 4))


def grow_boxes(boxes: np.ndarray, core, hx: float, hy: float) -> np.ndarray:
    """The boxes that reach into the core, grown by hx on the left and right and hy below and above
    (the density map clips them to the core). Blocking a thin halo keeps the cells off the macros'
    edges, which the bin-smoothed density lets them straddle by up to a bin."""
    xl, yl, xh, yh = core
    b = np.asarray(boxes, float).reshape(-1, 4)
    inside = (np.minimum(b[:, 2], xh) > np.maximum(b[:, 0], xl)) & (np.minimum(b[:, 3], yh) > np.maximum(b[:, 1], yl))
    return b[inside] + np.array([-hx, -hy, hx, hy])


def _trimmed_mean(a: np.ndarray) -> float:
    s = np.sort(a)
    lo, hi = int(0.05 * len(s)), max(int(0.95 * len(s)), int(0.05 * len(s)) + 1)
    return float(s[lo:hi].mean())


@dataclass(frozen=True)
class Selection:
    """Movable nodes of one :class:`GlobalPlacer` picked by :meth:`GlobalPlacer.select`."""

    nodes: np.ndarray  # design node indices
    index: torch.Tensor  # their slots in the placer's movable order, on its device
    slots: np.ndarray

    def __len__(self) -> int:
        return len(self.nodes)


class StepControl:
    """What an ``on_step`` hook sees after one Nesterov iteration: the iteration number, the overflow
    and the density weight of that iteration, the selected nodes' centres, and :meth:`pull`, which moves
    both of Nesterov's sequences, so that the move survives the momentum."""

    def __init__(self, opt, iteration: int, overflow: float = 1.0, density_weight: float = 0.0):
        self._opt, self.iteration = opt, iteration
        self.overflow, self.density_weight = overflow, density_weight
        self.stopped = False

    def stop(self) -> None:
        """End the leg after this iteration (the placer's state stays where this iteration left it)."""
        self.stopped = True

    def centres(self, sel: Selection) -> torch.Tensor:
        """Centres [2, n] of the selected nodes (the placer's dtype and device)."""
        return self._opt.u[:, sel.index]

    def pull(self, sel: Selection, goal, fraction: float | torch.Tensor) -> None:
        """Move the selected nodes ``fraction`` of the way to centres ``goal`` [2, n] (1: onto them;
        a tensor [n] or [2, n] gives each node or axis its own). ``goal`` may be a function of the
        nodes' centres [2, n] that returns the goal, evaluated for each of Nesterov's sequences."""
        for z in (self._opt.u, self._opt.v):
            c = z[:, sel.index]
            target = goal(c) if callable(goal) else goal
            z[:, sel.index] = c + fraction * (target - c)


class GlobalPlacer:
    """One global placement problem that can run in several legs (``run``): the density weight, gamma,
    fillers and the iteration count carry over; each leg starts a fresh Nesterov from the current
    positions.

    The nodes of the bool mask `movable` start at the core centre unless `init` gives lower-left
    positions; `lam_init` then sets the starting density weight (for a placement already spread).

    The hook API (what a method such as MacroDiff+ may use; nothing else of the placer's state is
    public): :meth:`select` a subset of the movable nodes (:attr:`movable_nodes`) once, then read or set
    its centres (:meth:`positions`, :meth:`move`) and sizes (:meth:`sizes`) between legs, or grow its
    density areas (:meth:`inflate`, routability-driven inflation); ``run(n, on_step=hook)`` calls
    ``hook(StepControl)`` after every iteration, which may read the subset's centres, pull it toward goals
    or end the leg (:class:`StepControl`); :attr:`density_weight`, :attr:`overflow`, :attr:`hpwl`,
    :attr:`spare_area` and ``iterations`` say where the run stands; :func:`second_leg` goes on from a
    placement on another netlist (declustered cells, legal macros) at a given density weight.
    """

    def __init__(self, design: Design, placement: Placement, movable: np.ndarray, params: PlacerParams, *,
                 seed: int, device: torch.device, logf=None, init: tuple[np.ndarray, np.ndarray] | None = None,
                 lam_init: float | None = None):
        self.t0 = time.perf_counter()
        p = self.params = params
        self.logf = logf
        dtype = torch.float64 if p.dtype == "float64" else torch.float32
        gen = np.random.default_rng(seed)
        torch.manual_seed(seed)
        order = resolve_order(p.node_order, int(movable.sum()))
        nl = self.netlist = build_netlist(design, placement, movable, ignore_degree=p.ignore_net_degree,
                                          device=device, dtype=dtype, order=order)
        self.n_mov = n_mov = nl.n_mov
        backend = pick_backend(p.kernels, nl.n_mov, stage="global", device=device)
        if p.mu_rule not in ("replace", "dreamplace"):
            raise FlowError(f"placer mu_rule {p.mu_rule!r}: expected 'replace' or 'dreamplace'")
        self.fnets = FlatNets(nl, backend)
        self.backend = backend
        self.iterations, self.history, self.best, self.prev_hpwl = 0, [], None, None
        self.least = (math.inf, 0)  # the least overflow so far and its iteration (the stall stop)
        self.restarts = 0  # momentum restarts (stall_restart)
        self.state = {"gamma": 0.0, "lam": 0.0, "hpwl": 0.0, "overflow": 1.0}
        if n_mov == 0:
            return
        xl, yl, xh, yh = design.core
        w_np, h_np = nl.mov_w.cpu().numpy().astype(float), nl.mov_h.cpu().numpy().astype(float)
        self.w_np, self.h_np = w_np, h_np
        self.mov_area = mov_area = float((w_np * h_np).sum())
        dens = self.dens = self._density(design, fixed_boxes(design, placement, movable), device, dtype, backend)
        free = (xh - xl) * (yh - yl) - float(dens.fixed_map.sum())
        # fillers
        n_fill, fw, fh = 0, 0.0, 0.0
        if p.enable_fillers:
            small = h_np <= design.rows.row_height + 1e-9
            ref_w = w_np[small] if small.any() else w_np
            fw, fh = _trimmed_mean(ref_w), design.rows.row_height
            fill_area = max(0.0, p.target_density * free - mov_area)
            n_fill = int(fill_area // (fw * fh)) if fw * fh > 0 else 0
        self.n_all = n_mov + n_fill
        w_all = torch.cat([nl.mov_w, torch.full((n_fill,), fw, dtype=dtype, device=device)])
        h_all = torch.cat([nl.mov_h, torch.full((n_fill,), fh, dtype=dtype, device=device)])
        dens.set_nodes(w_all, h_all, n_mov)
        self.dens_w, self.dens_h = w_all, h_all  # the density sizes (:meth:`inflate` grows them)
        self.area_all = w_all * h_all
        self.pre_area = self.preconditioner_area(self.area_all)
        self.pins_all = torch.cat([nl.mov_pins, torch.zeros(n_fill, dtype=dtype, device=device)])
        self.lo = torch.stack([xl + 0.5 * w_all, yl + 0.5 * h_all])
        self.hi = torch.maximum(torch.stack([xh - 0.5 * w_all, yh - 0.5 * h_all]), self.lo)

        # initial positions: centre + small noise (DREAMPlace's random centre init); fillers uniform
        if init is None:
            cx0 = 0.5 * (xl + xh) + gen.normal(0, p.init_noise * (xh - xl), n_mov)
            cy0 = 0.5 * (yl + yh) + gen.normal(0, p.init_noise * (yh - yl), n_mov)
        else:
            in_slots = np.argsort(nl.rank_slot)  # `init` is in design order
            cx0, cy0 = init[0][in_slots] + 0.5 * w_np, init[1][in_slots] + 0.5 * h_np
        fx0 = gen.uniform(xl, xh, n_fill)
        fy0 = gen.uniform(yl, yh, n_fill)
        if order == "netlist":  # the fillers row by row of bins too, so the density reads nearby bins
            by_bin = np.lexsort((fx0, np.floor((fy0 - yl) / dens.bh)))
            fx0, fy0 = fx0[by_bin], fy0[by_bin]
        v0 = torch.as_tensor(np.stack([np.concatenate([cx0, fx0]), np.concatenate([cy0, fy0])]), dtype=dtype,
                             device=device)
        self.bin_size = 0.5 * (dens.bw + dens.bh)
        self.state["gamma"] = p.gamma * self.bin_size * 10 ** (p.gamma_k * 1.0 + p.gamma_b)
        self.v = self.project(v0)
        gwx, gwy, gd, hp, mreal = self._grads(self.v)
        gw1 = float(gwx.abs().sum() + gwy.abs().sum())
        gd1 = float(gd.abs().sum())
        self.state["lam"] = p.density_weight * gw1 / max(gd1, 1e-30) if lam_init is None else lam_init
        self.lam_floor = self.state["lam"]  # the weight never falls below its start (see `run`)
        # the ramp (`density_ramp_ratio`): legs of the lambda0 rule, until the density's pull reaches it
        self.ramping = lam_init is None and p.density_ramp_ratio > 0
        self.pull = 0.0  # the density's pull on the wirelength's: every gradient sets it while ramping
        self.state["overflow"] = dens.overflow(mreal, mov_area)
        self.ramp_overflow = 0.9 * self.state["overflow"]  # the ramp ends under it too (nodes spreading)
        self._update_gamma(self.state["overflow"])
        if logf:
            logf.write(f"# GP: {n_mov} movable, {n_fill} fillers ({fw:.3g}x{fh:.3g}), bins {dens.nbx}x{dens.nby}, "
                       f"lambda0 {self.state['lam']:.4g}, gamma0 {self.state['gamma']:.4g}, numbered by the {order}\n")
            logf.write("iter hpwl overflow lambda gamma alpha evals\n")

    def _density(self, design: Design, boxes: np.ndarray, device, dtype, backend: str) -> ElectroDensity:
        """The bin grid with the fixed boxes grown by `macro_halo` bins; without the halo when the grown
        boxes leave the movable area no room at the target density (an error when even the bare boxes
        leave none)."""
        p, core = self.params, design.core
        nb = auto_bins(self.n_mov)
        nbx, nby = p.bins_x or nb, p.bins_y or nb
        area = (core[2] - core[0]) * (core[3] - core[1])
        halo = p.macro_halo > 0 and len(boxes) > 0
        trials = [boxes]
        if halo:
            trials.insert(0, grow_boxes(boxes, core, p.macro_halo * (core[2] - core[0]) / nbx,
                                        p.macro_halo * (core[3] - core[1]) / nby))
        for trial in trials:
            dens = ElectroDensity(core, nbx, nby, p.target_density, trial, device, dtype, backend=backend)
            room = p.target_density * (area - float(dens.fixed_map.sum()))
            if self.mov_area <= room * 1.0001:
                if halo and trial is boxes:
                    log.warning("%s: the macro halo (%g bins) leaves the cells no room at target density %g; "
                                "placing without it", design.name, p.macro_halo, p.target_density)
                return dens
        raise PlacementError(f"movable area {self.mov_area:.6g} exceeds target density x free area "
                             f"{room:.6g}: no placement can meet the density target")

    def preconditioner_area(self, area: torch.Tensor) -> torch.Tensor:
        """The preconditioner's density term per node before the weight (``precond_density``)."""
        return area / self.dens.bin_area if self.params.precond_density == "charge" else area

    def project(self, v: torch.Tensor) -> torch.Tensor:
        return torch.minimum(torch.maximum(v, self.lo), self.hi)

    def _points(self, v: torch.Tensor, g: torch.Tensor, u: torch.Tensor, alpha: float, coef: float):
        """Nesterov's two projected points of a step (on the placer's threads on the CPU)."""
        return nesterov_points(v, g, u, alpha, coef, self.lo, self.hi, self.backend)

    def _grads(self, v: torch.Tensor):
        wl, gwx, gwy, hp = wirelength_grad(self.fnets, v[0], v[1], self.state["gamma"])
        e, gd, mreal = self.dens.energy_grad_v(v)
        return gwx, gwy, gd, hp, mreal

    def _grad_fn(self, v: torch.Tensor) -> torch.Tensor:
        gwx, gwy, gd, hp, mreal = self._grads(v)
        lam = self.state["lam"]
        if self.ramping:  # the density's pull on the wirelength's (L1 norms)
            self.pull = lam * float(gd.abs().sum()) / max(float(gwx.abs().sum() + gwy.abs().sum()), 1e-30)
        self.state["hpwl"] = hp
        self.state["overflow"] = self.dens.overflow(mreal, self.mov_area)
        return precondition(gd, gwx, gwy, self.pins_all, self.pre_area, lam, self.backend)

    def _update_gamma(self, overflow: float) -> None:
        p = self.params
        self.state["gamma"] = p.gamma * self.bin_size * 10 ** (p.gamma_k * overflow + p.gamma_b)

    def select(self, nodes: np.ndarray) -> Selection:
        """A handle on the movable design ``nodes`` (node indices), for the hook API; an error names a
        node that is not movable here."""
        nodes = np.asarray(nodes, dtype=np.int64).reshape(-1)
        mov = self.netlist.mov_sorted
        rank = np.minimum(np.searchsorted(mov, nodes), max(len(mov) - 1, 0))
        bad = (mov[rank] != nodes) if len(mov) else nodes >= 0
        if np.any(bad):
            raise FlowError(f"node {int(nodes[np.argmax(bad)])} is not movable in this global placement")
        slots = self.netlist.rank_slot[rank]
        return Selection(nodes, torch.as_tensor(slots, dtype=torch.long, device=self.device), slots)

    def positions(self, sel: Selection) -> np.ndarray:
        """Centres [2, n] (float64) of the selected nodes now."""
        return self.v[:, sel.index].detach().cpu().double().numpy()

    def move(self, sel: Selection, cx: np.ndarray, cy: np.ndarray) -> None:
        """Move the selected nodes to centres (cx, cy) before the next leg (kept inside the core)."""
        v = self.v.clone()
        v[0, sel.index] = torch.as_tensor(np.asarray(cx), dtype=v.dtype, device=v.device)
        v[1, sel.index] = torch.as_tensor(np.asarray(cy), dtype=v.dtype, device=v.device)
        self.v = self.project(v)

    def sizes(self, sel: Selection) -> np.ndarray:
        """Widths and heights [2, n] of the selected nodes (as this placer sees them: orientation N)."""
        return np.stack([self.w_np[sel.slots], self.h_np[sel.slots]])

    def inflate(self, sel: Selection, ratio: np.ndarray) -> float:
        """Multiply the selected nodes' density areas by ``ratio`` (>= 1 each; width and height by its
        square root) before the next leg; the fillers' widths shrink by as much area, so the total charge
        stays. Their real sizes (wirelength, bounds) do not change. The overflow is measured on the
        inflated areas from here, so the least-overflow record restarts. Returns the area added."""
        r = torch.as_tensor(np.sqrt(np.maximum(np.asarray(ratio, float), 1.0)), dtype=self.dtype, device=self.device)
        w, h = self.dens_w.clone(), self.dens_h.clone()
        grown = float(((r * r - 1.0) * w[sel.index] * h[sel.index]).sum())
        w[sel.index] *= r
        h[sel.index] *= r
        fill = float((w[self.n_mov:] * h[self.n_mov:]).sum())
        if fill > 0:
            w[self.n_mov:] *= max(0.0, 1.0 - grown / fill)
        self.dens.set_nodes(w, h, self.n_mov)
        self.dens_w, self.dens_h = w, h
        self.area_all = w * h
        self.pre_area = self.preconditioner_area(self.area_all)
        self.mov_area += grown
        self.best, self.least = None, (math.inf, self.iterations)
        return grown

    @property
    def movable_nodes(self) -> np.ndarray:
        """The design nodes this placer moves (sorted)."""
        return self.netlist.mov_sorted

    @property
    def spare_area(self) -> float:
        """The fillers' area: the room at the target density the movable nodes leave (0 without fillers)."""
        return float(self.area_all[self.n_mov:].sum()) if self.n_mov else 0.0

    @property
    def device(self) -> torch.device:
        return self.netlist.mov_w.device

    @property
    def dtype(self) -> torch.dtype:
        return self.netlist.mov_w.dtype

    @property
    def density_weight(self) -> float:
        return float(self.state["lam"])

    @property
    def overflow(self) -> float:
        return float(self.state["overflow"])

    @property
    def hpwl(self) -> float:
        """The WA model's HPWL at the last evaluation (the placer's own figure, not the exact one)."""
        return float(self.state["hpwl"])

    @property
    def converged(self) -> bool:
        return self.state["overflow"] <= self.params.stop_overflow and self.iterations >= self.params.min_iterations

    def run(self, iterations: int, bar=None, on_step=None) -> int:
        """Up to ``iterations`` more Nesterov iterations (fewer when the stop rule holds); returns how many.
        ``on_step(StepControl)`` runs after every step (the hook API: it may pull selected nodes)."""
        p, state = self.params, self.state
        if self.n_mov == 0 or iterations <= 0:
            return 0
        opt = Nesterov(self.v, self._grad_fn, self.project,
                       init_step=0.1 * self.bin_size * math.sqrt(2 * self.n_all), max_backtracks=p.max_backtracks,
                       points=self._points)
        done, restarted = 0, 0
        for _ in range(iterations):
            self.iterations = it = self.iterations + 1
            done += 1
            opt.step()
            ctrl = StepControl(opt, it, float(state["overflow"]), float(state["lam"]))
            if on_step is not None:
                on_step(ctrl)
            hp, ov = state["hpwl"], state["overflow"]
            if not math.isfinite(hp) or not math.isfinite(ov):
                raise PlacementError(f"global placement diverged at iteration {it} (HPWL {hp}, overflow {ov})")
            self.history.append((it, hp, ov, state["lam"]))
            if self.logf:
                self.logf.write(f"{it} {hp:.6g} {ov:.4f} {state['lam']:.4g} {state['gamma']:.4g} {opt.alpha:.4g} "
                                f"{opt.evaluations}\n")
            if bar is not None:
                bar.update(1)
                bar.set_postfix(hpwl=f"{hp:.4g}", overflow=f"{ov:.3f}")
            if ov < 0.3 and (self.best is None or ov < self.best[0]):
                self.best = (ov, opt.u.clone())
            if ov < self.least[0]:
                self.least = (ov, it)
            if ctrl.stopped or (ov <= p.stop_overflow and it >= p.min_iterations):
                break
            if p.stall_iterations and self.least[0] < 0.5 and it - self.least[1] >= p.stall_iterations:
                break  # stalled: the least-overflow iterate (under 0.3; else the last) is the result
            if p.stall_restart and self.least[0] < 0.5 and it - max(self.least[1], restarted) >= p.stall_restart:
                opt.restart()  # stalled: drop the momentum
                restarted = it
                self.restarts += 1
            # density weight (ePlace mu rule) and gamma (overflow driven)
            self.ramping = self.ramping and self.pull < p.density_ramp_ratio and ov > self.ramp_overflow
            # only while nothing spreads: the overflow moved under RAMP_STILL since the last iteration
            still = len(self.history) > 1 and abs(ov - self.history[-2][2]) < RAMP_STILL
            if self.ramping and still:
                state["lam"] *= p.density_ramp_step
            elif self.prev_hpwl is not None:
                # floored at the start: from a centre start on a 1M-cell design the HPWL grows for hundreds
                # of iterations as the clump spreads, and the rule alone cut the weight 360-fold in 200
                state["lam"] = max(state["lam"] * density_weight_step(p, hp - self.prev_hpwl, it), self.lam_floor)
            self.prev_hpwl = hp
            self._update_gamma(ov)
        self.v = opt.u
        return done

    def result(self) -> GPResult:
        """Lower-left positions of the movable nodes: the last iterate, or the least-overflow one
        when the stop rule never held."""
        nl, state = self.netlist, self.state
        if self.n_mov == 0:
            return GPResult(np.zeros(0), np.zeros(0), nl.mov_sorted, 0, 0.0, 0.0, 0.0, [])
        final = self.v if state["overflow"] <= self.params.stop_overflow or self.best is None else self.best[1]
        c = final.detach().cpu().numpy().astype(float)
        x = (c[0, : self.n_mov] - 0.5 * self.w_np)[nl.rank_slot]  # in design order
        y = (c[1, : self.n_mov] - 0.5 * self.h_np)[nl.rank_slot]
        secs = time.perf_counter() - self.t0
        log.info("GP: %d iterations, overflow %.4f, HPWL %.6g, %.2f s", self.iterations, state["overflow"],
                 state["hpwl"], secs)
        return GPResult(x, y, nl.mov_sorted, self.iterations, float(state["overflow"]), float(state["hpwl"]), secs,
                        self.history, float(state["lam"]))


RAMP_STILL = 5e-4  # the overflow's move an iteration under which the weight's ramp applies (see `run`)


def density_weight_step(p: PlacerParams, dh: float, iteration: int) -> float:
    """The factor on the density weight after an iteration whose HPWL changed by `dh` (ePlace's mu rule,
    in RePlAce's or DREAMPlace's form: `PlacerParams.mu_rule`)."""
    if dh < 0:
        return p.mu_upper * max(0.9999**iteration, 0.98)
    if p.mu_rule == "dreamplace":
        return p.mu_upper * min(max(p.mu_upper ** (-dh / p.ref_hpwl), p.mu_lower), p.mu_upper)
    return max(p.mu_lower, p.mu_upper * 2.0 ** (-dh / p.ref_hpwl))


def global_place(design: Design, placement: Placement, movable: np.ndarray, params: PlacerParams, *,
                 seed: int, device: torch.device, logf=None, progress: bool = False,
                 init: tuple[np.ndarray, np.ndarray] | None = None, lam_init: float | None = None,
                 on_step=None) -> GPResult:
    """Place the nodes of the bool mask `movable` in one leg of :class:`GlobalPlacer` (``on_step``: its
    hook, :meth:`GlobalPlacer.run`); every other node is fixed."""
    gp = GlobalPlacer(design, placement, movable, params, seed=seed, device=device, logf=logf, init=init,
                      lam_init=lam_init)
    bar = None
    if progress and gp.n_mov:
        from tqdm import tqdm

        bar = tqdm(total=params.max_iterations, desc="global place", unit="it", leave=False)
    gp.run(params.max_iterations, bar, on_step=on_step)
    if bar is not None:
        bar.close()
    return gp.result()


def second_leg(design: Design, placement: Placement, movable: np.ndarray, params: PlacerParams, *, seed: int,
               device: torch.device, density_weight: float | None, logf=None) -> GlobalPlacer:
    """A global placement that goes on from where ``placement`` has the nodes of ``movable`` (spread
    already: after a first leg, declustered, around macros just legalized) at ``density_weight``
    (None: the placer's own initial rule). Call ``run`` on it."""
    return GlobalPlacer(design, placement, movable, params, seed=seed, device=device, logf=logf,
                        init=(placement.x[movable], placement.y[movable]), lam_init=density_weight)
