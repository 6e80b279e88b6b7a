"""Cell-aware guidance (beyond the paper): the std cells take part, flat or as clusters.

The std cells (flat, or folded into METIS clusters, :mod:`macrodiff.clusters`) and the movable macros
form one mixed-size global-placement problem solved by the flow's own placer through its hook API
(:class:`flow.placer.global_place.GlobalPlacer`: WA wirelength, electrostatic density with fillers,
Nesterov).

Default (``clusters`` -1, ``start`` x0, ``start_scale`` 0.03, ``anchor`` 0): the model's arrangement as the
start of a mixed-size placement. The DDIM steps before the last leave the model's x0-hat as it is; at the
last step one mixed-size global placement of the flat netlist (every std cell and movable macro, the flow's
own mixed-size first leg) runs once, uninterrupted: the cells start at the core centre, as a mixed-size
placement's do, and the macros there too, but each offset from it by 3 % of where the model put it, so the
density's spreading expands the model's arrangement instead of one that the start's noise picks. The former
default (``start_scale`` 1, ``anchor`` 1, ``anchor_iterations`` 150: the macros pinned where the model put them,
released linearly over 150 iterations) lost what a good start held: from the best-known ibm06 macros it
ended at 5.79e6, the collapsed start (0.01) at 5.50e6 (benchmarks/results/README.md, the oracle starts).
The macros come back in orientation N, the orientation the flat placement optimised their pins in (keeping
the design's own orientation there cost ibm01 7 %: 2.38 / 2.43e6 against 2.23 / 2.23e6 in N), at the
least-overflow iterate when the stop rule never held (as the flow's mixed-size first leg). Without a model
(``guidance-only``) the same placement starts at the core centre, no pull.

The former default (``clusters`` 0, ``start`` centre, ``anchor`` 0.05 over 300 iterations, ``edge_pull``
0.01): std cells folded into METIS clusters, the placer from the core centre, the macros pulled 5 % toward
the sample for 300 iterations and the big ones (``edge_macro_area``) toward their nearest core edge, then
the flat finish below. Trial figures of both are in ``benchmarks/results/README.md``.

``iterations_per_step`` > 0 with ``start`` x0 is an older scheme still: at every DDIM step the placer's
macros are set to x0-hat (or moved toward it by the weight ((i + 1) / n) ** ``model_weight_power`` at
step i of n, when that is > 0) and the placer runs one leg (clusters, density weight and gamma carry
over). Either way the last step runs until the stop rule (overflow <= stop_overflow) or
``max_iterations`` in all, then (``flat_finish``) declusters: every std cell starts at its cluster's
centre and the flat netlist (cells and macros) is placed on, from the clustered run's density weight,
until the stop rule holds again. Movable macros are placed in orientation N by the flat leg (as the
flow's mixed-size mode does); the method keeps each macro's orientation, so a rotated macro's centre
is what carries over.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
import torch
from torch_geometric.data import HeteroData

from flow.config import StrictConfig
from flow.design import Design, Placement
from flow.placer.global_place import GlobalPlacer, Selection, StepControl, second_leg
from flow.placer.mixed import PlateauStop
from flow.placer.params import PlacerParams
from macrodiff.clusters import cluster_design
from macrodiff.errors import MacroDiffError
from macrodiff.graph import core_scale
from macrodiff.physics import clamp_to_core


@dataclass
class CellGuidanceConfig(StrictConfig):
    what = "cell guidance key"  # class attributes (no annotation): not fields
    error_type = MacroDiffError

    # -1 (the default): no clusters, the flat netlist throughout, as the flow's mixed-size first leg places
    # it (macros in orientation N); 0: about 5 cells a cluster, 64..4,000 (the former default); > 0: that many
    clusters: int = -1
    iterations_per_step: int = 0  # placer iterations at each DDIM step before the last (0: none)
    max_iterations: int = 1000
    # x0 (the default): the macros start from the model's sample (scaled toward the centre by start_scale);
    # centre: the placer starts collapsed at the core centre, as a mixed-size placer does (guidance-only's)
    start: str = "x0"
    # pull toward the (scaled) sample after iteration i < anchor_iterations: anchor * (1 - i / anchor_iterations)
    # of the way (1.0: pinned at the start, released linearly over 150 iterations, the former default with
    # start_scale 1; 0: none, the default)
    anchor: float = 0.0
    anchor_iterations: int = 150
    # start x0: the macros start at the core centre plus this fraction of their offsets from it (1: where the
    # model put them; small: the collapsed start of a mixed-size placement, its cells within 0.1 % of the core
    # of the centre, with the model's arrangement for the density's spreading to expand). Screened on the
    # model's own candidates (warm proxy, ibm02 / ibm06, seeds 0-4, benchmarks/results/README.md): 0.003 /
    # 0.01 / 0.03 / 0.1 gave 4.50 / 4.59 / 4.48 / 4.55 and 5.59 / 5.56 / 5.57 / 5.60e6, the former pinned
    # start (1, anchor 1) 4.76 / 5.62e6, the centre start 4.49 / 5.63e6
    start_scale: float = 0.03
    # big macros (area >= edge_macro_area x the core's) pulled this fraction of the way to their nearest
    # core edge after every iteration of the clustered leg (0: no pull). Why: every outlier seed of the
    # trials (final HPWL 20 % above the others) had a giant macro left inside the cell region, an empty
    # pocket behind it that the flow's cells, started at the core centre, never reach (trial figures in
    # benchmarks/results/README.md)
    edge_pull: float = 0.0  # the former default 0.01 (with clusters)
    edge_macro_area: float = 0.05
    target_density: float = 1.0  # the clustered leg's density target
    flat_target_density: float = 1.0  # the flat leg's
    clique_limit: int = 16
    flat_finish: bool = True
    flat_density_factor: float = 1.0  # the flat leg starts at this times the clustered leg's density weight
    # True: the flat leg starts from the placer's own initial density-weight rule instead, with
    # flat_max_iterations 1000 (trial, 1 seed each: ibm06 guidance-only 6.31 / 6.33 -> 5.85 / 5.68,
    # but with the model 6.34 / 6.56 -> 7.52 / 7.58, ibm02 with the model 4.93 / 4.80 -> 4.99 / 4.84)
    flat_restart: bool = False
    flat_max_iterations: int = 500
    # how far the placer's macros follow the model's x0-hat at DDIM step i of n: weight
    # ((i + 1) / n) ** model_weight_power blends x0-hat with where the placer has them (0: always x0-hat;
    # > 0: the early, noisy x0-hats only nudge a placement that starts collapsed at the core centre).
    # Trial (shipped checkpoint, 4,000 clusters, seeds 0 / 1, final HPWL x1e6): power 0: ibm02 4.69 /
    # 4.68, ibm06 6.13 / 6.11; 1: 4.78 / 4.73, 6.25; 2: 5.02 / 5.28, 5.92 / 5.94. The held-out ibm06
    # gains from trusting the model less, the trained-on ibm02 loses more: 0 is the default.
    model_weight_power: float = 0.0
    # the flat mode (clusters -1) returns the least-overflow iterate when the stop rule never held, as the
    # flow's mixed-size first leg does (flow.placer.global_place.GlobalPlacer.result)
    least_overflow: bool = True
    # the flat mode's leg stops this many iterations into its plateau, as the flow's mixed-size first leg
    # (flow.placer.mixed.PlateauStop: from the first iteration its overflow is under the placer's
    # mixed_plateau_overflow; 0: at max_iterations; one plateau over the inflation legs). The paper's protocol,
    # 5 seeds (runs/dp8 against runs/dp7): the CPU over DREAMPlace's mixed-size run 2.77-3.39x on ICCAD04
    # (was 2.75-4.31x), the worst seed at most 1.017x its mean (was 1.041x), the mean HPWL +2.5 / +2.3 /
    # +0.1 / -0.5 % on ibm02 / 03 / 04 / 06 (ibm01 converges first: the same)
    plateau_iterations: int = 200
    # routability (off by default): rounds of DREAMPlace-style cell inflation (flow.placer.routability) by the
    # RUDY congestion of the placement in progress, in the last leg: each round when the overflow first falls
    # to congestion_overflow (DREAMPlace's node_area_adjust_overflow 0.15; at most 3 rounds there), its growth
    # at most congestion_budget of the fillers' area then (DREAMPlace: 10 % of the whitespace); none (and no
    # further round) when the map asks for less than 1 % of the cells' area (its route_area_adjust_stop_ratio),
    # and then the leg goes on undisturbed.
    # Figures in benchmarks/results/README.md (Routability beside HPWL)
    congestion_rounds: int = 0
    congestion_overflow: float = 0.15
    congestion_exponent: float = 2.0
    congestion_max_rate: float = 2.0
    congestion_budget: float = 0.1
    congestion_tracks: float = 20.0  # routing tracks per row height and direction (flow.metrics.congestion)

    def __post_init__(self) -> None:
        self.check_types()
        rules = ((self.congestion_rounds >= 0, "congestion_rounds >= 0", self.congestion_rounds),
                 (0.0 < self.congestion_overflow < 1.0, "0 < congestion_overflow < 1", self.congestion_overflow),
                 (self.congestion_budget >= 0, "congestion_budget >= 0", self.congestion_budget),
                 (self.congestion_max_rate >= 1.0, "congestion_max_rate >= 1", self.congestion_max_rate),
                 (self.congestion_tracks > 0, "congestion_tracks > 0", self.congestion_tracks),
                 (self.plateau_iterations >= 0, "plateau_iterations >= 0", self.plateau_iterations),
                 (0.0 < self.start_scale <= 1.0, "0 < start_scale <= 1", self.start_scale))
        broken = [f"{rule} (got {value!r})" for ok, rule, value in rules if not ok]
        if broken:
            raise MacroDiffError("cell guidance: " + "; ".join(broken))


class CellGuidance:
    """Callable ``(data, x0, step, num_steps) -> (x0_guided, info)`` for one design."""

    def __init__(self, design: Design, data: HeteroData, placement: Placement | None = None,
                 config: CellGuidanceConfig | None = None, *, seed: int = 0, device: str | torch.device = "cpu",
                 placer_params: PlacerParams | None = None):
        self.config = cfg = config or CellGuidanceConfig()
        if cfg.start not in ("centre", "x0"):
            raise MacroDiffError(f"cell guidance start must be 'centre' or 'x0', not {cfg.start!r}")
        self.design = design
        self.placement = design.placement if placement is None else placement
        macro_nodes = data["cell"].node[data["cell"].movable].numpy()
        # the user's placer settings (``--placer-params``), with this guidance's own iterations and density
        self.placer_params = placer_params or PlacerParams()
        params = replace(self.placer_params, max_iterations=cfg.max_iterations, target_density=cfg.target_density)
        if cfg.clusters < 0:  # the flat netlist throughout: every std cell moves with the macros
            self.clustered = None
            c, c_nodes = design, macro_nodes
            start = self.placement.copy()
            start.orient[macro_nodes] = 0
            movable = design.cell_mask & design.movable
            movable[macro_nodes] = True
        else:
            cd = self.clustered = cluster_design(design, placement, clusters=cfg.clusters or None, seed=seed,
                                                 clique_limit=cfg.clique_limit)
            c, start = cd.design, cd.design.placement
            c_nodes = cd.node_of[macro_nodes]
            movable = np.zeros(c.num_nodes, dtype=bool)
            movable[cd.cluster_nodes] = True
            movable[c_nodes] = True
        self.placer = GlobalPlacer(c, start, movable, params, seed=seed, device=torch.device(device))
        self.placed_design, self.placed_start = c, start  # the placer's netlist (for the congestion map)
        self.inflations: list[dict] = []  # one entry per inflation round
        self.area_ratio: np.ndarray | float = 1.0  # the std cells' density-area ratios so far
        # the flat netlist throughout places the macros in orientation N (their pins as N): keep N
        self.macros_in_n = cfg.clusters < 0
        self.macros: Selection = self.placer.select(c_nodes)
        self.scale = core_scale(design)
        self.macro_nodes = macro_nodes
        self.seed, self.device = seed, torch.device(device)
        self.flat: GlobalPlacer | None = None
        self.plateau: PlateauStop | None = None  # the flat mode's plateau stop, once its last leg ran
        self.cpu: dict[str, float] = {}  # CPU seconds of the clustered and the flat legs
        self.summary: dict = {}  # the last step's info, with the CPU seconds

    def to_core(self, x: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
        xl, yl, w, h = self.scale
        a = x.detach().cpu().double().numpy()
        return xl + (a[:, 0] + 1.0) * 0.5 * w, yl + (a[:, 1] + 1.0) * 0.5 * h

    def from_core(self, cx: np.ndarray, cy: np.ndarray, like: torch.Tensor) -> torch.Tensor:
        xl, yl, w, h = self.scale
        out = np.stack([2.0 * (cx - xl) / w - 1.0, 2.0 * (cy - yl) / h - 1.0], 1)
        return torch.as_tensor(out, dtype=like.dtype, device=like.device)

    def __call__(self, data: HeteroData, x0: torch.Tensor, step: int = 0, num_steps: int = 1
                 ) -> tuple[torch.Tensor, dict]:
        cfg, gp = self.config, self.placer
        last = step >= num_steps - 1
        budget = cfg.max_iterations - gp.iterations if last else cfg.iterations_per_step
        if budget <= 0 and not last:  # no leg at this step: the model's x0-hat goes on as it is
            return clamp_to_core(data, x0), {"steps": 0, "iterations": gp.iterations}
        tx, ty = self.target(x0, step, num_steps)
        if cfg.start == "x0":
            gp.move(self.macros, tx, ty)
        pull = self.pulls(tx, ty) if cfg.anchor > 0 or cfg.edge_pull > 0 else None
        t0 = time.process_time()
        if last and cfg.congestion_rounds > 0:
            ran = self.run_inflating(max(budget, 1), pull)
        else:  # a leg here has budget > 0 unless it is the last
            ran = gp.run(max(budget, 1), on_step=self.with_plateau_stop(pull) if last else pull)
        self.cpu["clustered_s"] = self.cpu.get("clustered_s", 0.0) + time.process_time() - t0
        flat_result = last and self.clustered is None and cfg.least_overflow  # as the flow's mixed-size first leg
        c = self.least_overflow_centres() if flat_result else gp.positions(self.macros)
        info = {"steps": ran, "iterations": gp.iterations, "overflow": round(gp.overflow, 4),
                "clusters": self.clustered.num_clusters if self.clustered else 0}
        if self.inflations:
            info["inflation"] = self.inflations
        if last and cfg.flat_finish and self.clustered is not None:
            t0 = time.process_time()
            cx, cy, flat_its = self.finish_flat(c[0], c[1])
            self.cpu["flat_s"] = time.process_time() - t0
            c = np.stack([cx, cy])
            info.update(flat_iterations=flat_its, flat_overflow=round(self.flat.overflow, 4),
                        flat_hpwl=self.flat.hpwl)
        if last:
            self.summary = {**info, "cpu": {k: round(v, 3) for k, v in self.cpu.items()}}
        return self.from_core(c[0], c[1], x0), info

    def continue_to(self, max_iterations: int, like: torch.Tensor) -> torch.Tensor:
        """Successive halving's second half: the flat placement of a screened candidate goes on to
        ``max_iterations`` in all (a fresh Nesterov from where it stopped, density weight and gamma carried
        over); returns the macros' centres (normalized, as ``like``) at its least-overflow iterate."""
        if self.clustered is not None:
            raise MacroDiffError("only the flat cell guidance (clusters -1) can go on after a screen")
        gp = self.placer
        if max_iterations > gp.iterations and not gp.converged:
            t0 = time.process_time()
            gp.run(max_iterations - gp.iterations)
            self.cpu["continued_s"] = time.process_time() - t0
        c = self.least_overflow_centres() if self.config.least_overflow else gp.positions(self.macros)
        self.summary.update(iterations=gp.iterations, overflow=round(gp.overflow, 4),
                            cpu={k: round(v, 3) for k, v in self.cpu.items()})
        return self.from_core(c[0], c[1], like)

    def run_inflating(self, budget: int, pull) -> int:
        """The last leg with up to ``congestion_rounds`` inflation rounds. Once the overflow falls to
        ``congestion_overflow`` the RUDY map of the placement there is read: when it asks for 1 % of the
        cells' area or more (DREAMPlace's stop ratio) the leg ends, the cells inflate and the next leg goes
        on; else no round follows and the leg goes on as it was, so a design without congested g-cells is
        placed as without the option. Returns the iterations."""
        gp, ran = self.placer, 0
        self.pending, self.checks_done = None, False
        hook = self.with_plateau_stop(pull)  # one plateau over the legs
        while ran < budget:
            armed = len(self.inflations) < self.config.congestion_rounds and not self.checks_done
            ran += gp.run(budget - ran, on_step=self.inflation_check(hook) if armed else hook)
            if self.pending is None:
                break
            gp.inflate(*self.pending)
            self.pending = None
        return ran

    def inflation_check(self, pull):
        """``pull`` (may be None), then at the overflow trigger one check of the congestion map; a round
        it grants ends the leg (:meth:`run_inflating` applies it)."""
        cfg, gp = self.config, self.placer

        def step(ctrl: StepControl) -> None:
            if pull is not None:
                pull(ctrl)
            if self.checks_done or gp.overflow > cfg.congestion_overflow:
                return
            sel, ratio, wanted, granted = self.congested_inflation(ctrl)
            applied = wanted >= 0.01
            self.inflations.append({"iteration": ctrl.iteration, "wanted": round(wanted, 4),
                                    "granted": round(granted if applied else 0.0, 4)})
            if applied:
                self.pending = (sel, ratio)
                self.area_ratio = self.area_ratio * ratio
                ctrl.stop()
            else:
                self.checks_done = True

        return step

    def congested_inflation(self, ctrl: StepControl):
        """The std cells (clusters) and their area ratios from the RUDY map of the placement at this
        iteration (flow.placer.routability), with what they asked for and got, as shares of their area."""
        from flow.metrics.congestion import congestion_maps
        from flow.placer.routability import inflation

        cfg, gp = self.config, self.placer
        mov = gp.select(gp.movable_nodes)
        p = self.placed_start.copy()
        c, size = ctrl.centres(mov).detach().cpu().double().numpy(), gp.sizes(mov)
        p.x[mov.nodes], p.y[mov.nodes] = c[0] - 0.5 * size[0], c[1] - 0.5 * size[1]
        maps = congestion_maps(self.placed_design, p, tracks=cfg.congestion_tracks)
        cells = ~np.isin(mov.nodes, self.macros.nodes)
        sel = gp.select(mov.nodes[cells])
        area = size[0, cells] * size[1, cells] * self.area_ratio
        inf = inflation(maps.congestion, maps.box, c[0, cells], c[1, cells], area,
                        budget=cfg.congestion_budget * gp.spare_area, exponent=cfg.congestion_exponent,
                        max_rate=cfg.congestion_max_rate)
        total = float(area.sum())
        return sel, inf.ratio, inf.wanted / total, inf.granted / total

    def placed_cells(self, placement: Placement) -> Placement:
        """A copy of ``placement`` (of the design) with its movable std cells where the flat placement has
        them at its least-overflow iterate (lower-left corners)."""
        if self.clustered is not None:
            raise MacroDiffError("only the flat cell guidance (clusters -1) places the design's own cells")
        res = self.placer.result()
        d, p = self.design, placement.copy()
        cells = d.cell_mask[res.mov_idx] & d.movable[res.mov_idx]
        p.x[res.mov_idx[cells]], p.y[res.mov_idx[cells]] = res.x[cells], res.y[cells]
        return p

    def warm_cells(self, placement: Placement) -> tuple[Placement, float]:
        """The flat placement's std cells in ``placement`` (:meth:`placed_cells`) and the density weight
        the flow's cells' global placement goes on from, by the flow's mixed-size rule
        (:func:`flow.placer.mixed.place_mixed`): the weight at its plateau's start, else its last."""
        last = self.placer.density_weight
        weight = last if self.plateau is None else self.plateau.weight_or(last)
        return self.placed_cells(placement), float(weight)

    def least_overflow_centres(self) -> np.ndarray:
        """The macros' centres at the placer's least-overflow iterate (GlobalPlacer.result's rule)."""
        res = self.placer.result()
        idx = np.searchsorted(res.mov_idx, self.macro_nodes)
        size = self.placer.sizes(self.macros)
        return np.stack([res.x[idx] + 0.5 * size[0], res.y[idx] + 0.5 * size[1]])

    def with_plateau_stop(self, hook):
        """``hook`` (or None) followed by the flow's plateau stop in the flat mode with
        ``plateau_iterations`` set; else ``hook`` itself."""
        cfg = self.config
        if self.clustered is not None or cfg.plateau_iterations <= 0:
            return hook
        stop = self.plateau = PlateauStop(self.placer_params.mixed_plateau_overflow, cfg.plateau_iterations)

        def both(step: StepControl) -> None:
            if hook is not None:
                hook(step)
            stop(step)

        return both

    def pulls(self, tx: np.ndarray, ty: np.ndarray):
        """The placer's ``on_step``: after iteration i < ``anchor_iterations`` the macros move the
        fraction ``anchor * (1 - i / anchor_iterations)`` of the way to centres (tx, ty); after every
        iteration the big ones move toward the core edge (:meth:`edge_step`)."""
        cfg, gp = self.config, self.placer
        goal = torch.as_tensor(np.stack([tx, ty]), dtype=gp.dtype, device=gp.device)
        edge = self.edge_step() if cfg.edge_pull > 0 else None

        def pull(step: StepControl) -> None:
            if cfg.anchor > 0 and step.iteration < cfg.anchor_iterations:
                step.pull(self.macros, goal, cfg.anchor * (1.0 - step.iteration / cfg.anchor_iterations))
            if edge is not None:
                edge(step)

        return pull

    def edge_step(self):
        """A step that moves each big macro (``edge_macro_area``) ``edge_pull`` of the way to the
        nearest core edge, along that edge's axis only; None when there is no big macro."""
        gp, cfg = self.placer, self.config
        xl, yl, xh, yh = (float(v) for v in self.design.core)
        size = gp.sizes(self.macros)
        big = self.macros.nodes[size[0] * size[1] >= cfg.edge_macro_area * (xh - xl) * (yh - yl)]
        if len(big) == 0:
            return None
        sel = gp.select(big)
        dev, dt = gp.device, gp.dtype
        col = torch.arange(len(big), device=dev)
        half = torch.as_tensor(gp.sizes(sel) * 0.5, dtype=dt, device=dev)
        lo = torch.tensor([[xl], [yl]], dtype=dt, device=dev) + half  # centre flush with the left / bottom edge
        hi = torch.tensor([[xh], [yh]], dtype=dt, device=dev) - half  # ... right / top edge

        def nearest_edge(c: torch.Tensor) -> torch.Tensor:
            """Each centre moved onto its nearest core edge, along that edge's axis only."""
            side = torch.cat([c - lo, hi - c]).argmin(0)  # 0 left, 1 bottom, 2 right, 3 top
            axis = side % 2
            goal = c.clone()
            goal[axis, col] = torch.where(side < 2, lo[axis, col], hi[axis, col])
            return goal

        def step(ctrl: StepControl) -> None:
            ctrl.pull(sel, nearest_edge, cfg.edge_pull)

        return step

    def target(self, x0: torch.Tensor, step: int, num_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Core centres the placer's macros are set to before a leg: x0-hat, blended with their current
        centres by ``model_weight_power`` (weight 1 on x0-hat at the last step)."""
        cx, cy = self.to_core(x0)
        if self.config.start_scale != 1.0:
            xl, yl, w, h = self.scale
            cx = xl + 0.5 * w + self.config.start_scale * (cx - xl - 0.5 * w)
            cy = yl + 0.5 * h + self.config.start_scale * (cy - yl - 0.5 * h)
        p = self.config.model_weight_power
        if p <= 0:
            return cx, cy
        w = ((step + 1) / max(num_steps, 1)) ** p
        cur = self.placer.positions(self.macros)
        return w * cx + (1 - w) * cur[0], w * cy + (1 - w) * cur[1]

    def cells_proxy(self, legal: Placement, max_iterations: int = 600) -> float:
        """Exact HPWL of the clustered netlist once its clusters are placed from the core centre around
        the macros of ``legal`` (fixed): a cheap stand-in for the flow's cell placement of a candidate,
        pockets the cells do not reach included."""
        from flow.metrics import hpwl

        cd = self.clustered
        if cd is None:
            raise MacroDiffError("the cells proxy needs the clustered netlist (clusters >= 0)")
        c = cd.design
        p = c.placement.copy()
        macros = cd.node_of[self.macro_nodes]
        p.x[macros], p.y[macros] = legal.x[self.macro_nodes], legal.y[self.macro_nodes]
        movable = np.zeros(c.num_nodes, dtype=bool)
        movable[cd.cluster_nodes] = True
        params = replace(self.placer_params, max_iterations=max_iterations, target_density=self.config.target_density)
        gp = GlobalPlacer(c, p, movable, params, seed=self.seed, device=self.device)
        gp.run(max_iterations)
        res = gp.result()
        p.x[res.mov_idx], p.y[res.mov_idx] = res.x, res.y
        return hpwl(c, p)

    def finish_flat(self, mcx: np.ndarray, mcy: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """Decluster and place the flat netlist on (:func:`second_leg`); returns the macros' centres
        and the iterations."""
        d, cd, gp = self.design, self.clustered, self.placer
        cl = gp.positions(gp.select(cd.cluster_nodes))
        p = self.placement.copy()
        cells = cd.cells
        p.x[cells] = cl[0, cd.cell_cluster] - 0.5 * d.width[cells]
        p.y[cells] = cl[1, cd.cell_cluster] - 0.5 * d.height[cells]
        macros = self.macro_nodes
        p.orient[macros] = 0
        p.x[macros] = mcx - 0.5 * d.width[macros]
        p.y[macros] = mcy - 0.5 * d.height[macros]
        movable = np.zeros(d.num_nodes, dtype=bool)
        movable[cells] = True
        movable[macros] = True
        cfg = self.config
        params = replace(self.placer_params, max_iterations=cfg.flat_max_iterations,
                         target_density=cfg.flat_target_density)
        lam = None if cfg.flat_restart else gp.density_weight * cfg.flat_density_factor
        self.flat = second_leg(d, p, movable, params, seed=self.seed, device=self.device, density_weight=lam)
        its = self.flat.run(params.max_iterations)
        c = self.flat.positions(self.flat.select(macros))
        return c[0], c[1], its
