"""Every knob of the built-in placer, with DREAMPlace-like defaults."""

from __future__ import annotations

from dataclasses import dataclass

from flow.config import StrictConfig
from flow.errors import FlowError


@dataclass
class PlacerParams(StrictConfig):
    """Placer settings; `to_dict` / `from_dict` round-trip (unknown keys rejected)."""

    what = "placer parameter"  # class attribute (no annotation): not a field

    # global placement
    bins_x: int = 0  # 0: automatic (power of two near sqrt(#movable), 256 for ICCAD04-sized designs)
    bins_y: int = 0
    target_density: float = 1.0
    # the fixed macros' density footprint grows by this many bins on each side: the bin-smoothed density
    # lets cells straddle a macro's edge, and legalization then drags them off it (ICCAD04 with
    # DREAMPlace's macros: at 0, 2.2 % of ibm01's cell area on macros after GP, legalization +9.7 / +5.6 /
    # +6.3 % HPWL on ibm01 / 02 / 06; at 0.25 +3.7 / +2.4 / +4.7 %, the final HPWL of ibm01-04, 06 lower by
    # 2.9 / 1.2 / 1.6 / 0.1 / 1.0 %)
    macro_halo: float = 0.25
    # 0.1 gains 0.13-0.29 % on ICCAD04 fixed macros (seeds 0-1) but loses 0.52 % on the adaptec1-like design
    # (benchmarks/results/fixed_screen/); DREAMPlace gets 0.07 too, its ISPD2005 test settings
    stop_overflow: float = 0.07
    # a cell placement whose global placement ends above this overflow (and above twice stop_overflow) has
    # not spread its cells: the flow retries it once from another start, then fails the seed (DREAMPlace's
    # early stop on ICCAD04 ibm06 ended at 0.967; converged runs end at or near stop_overflow)
    gp_fail_overflow: float = 0.25
    # a cells-only leg stops at stop_overflow long before this on ICCAD04 (500-600) and ISPD2005 scale (about
    # 800); a 1M-cell design needs about 1,400
    max_iterations: int = 2000
    # stop when the overflow, once under 0.5, has made no new low for this many iterations (0: never; on
    # ICCAD04 mixed-size the first leg's plateau at overflow 0.35 still gains 3 % HPWL, so off); the
    # result is then what it is at max_iterations: the least-overflow iterate under 0.3, else the last
    stall_iterations: int = 0
    # restart Nesterov's momentum (flow.placer.nesterov.Nesterov.restart) when the overflow, once under 0.5,
    # has made no new low for this many iterations (0: never). It ends the mixed-size plateau, but the
    # plateau's result is the better one: ICCAD04 ibm06 mixed, seed 0, 1 thread, the first leg 1,000 / 697 /
    # 773 iterations at 0 / 50 / 100, final HPWL 5.5449e6 / 5.7216e6 / 5.8247e6 (DREAMPlace's own mixed-size
    # run, converged at 460 iterations: 5.6928e6), so off
    stall_restart: int = 0
    min_iterations: int = 30
    density_weight: float = 8e-5  # lambda0 = density_weight * |grad WL|_1 / |grad D|_1
    # the weight's ramp: in a leg started by the lambda0 rule, on an iteration whose overflow moved under
    # 5e-4 (`flow.placer.global_place.RAMP_STILL`) and while the density's pull is under this share of the
    # wirelength's (lambda |grad D|_1 / |grad WL|_1), the weight grows by `density_ramp_step` instead of by
    # the mu rule (0: off); it ends for good once the pull reaches the share or the overflow is 10 % under
    # its start. From a centre start ICCAD04's cells and macros sit in one clump whose HPWL and overflow do
    # not move while the pull is small (ibm06 mixed: 8e-5 at iteration 0, 0.0078 at 30, 0.3 at 80, 1 at
    # 110; the overflow falls from 170). The generated designs' clump spreads from the first iteration (no
    # still iteration: the same placement as without the ramp); ungated, the ramp cost g60k mixed 26 %.
    # `flow place`, 1 thread, ICCAD04 ibm01 / 02 / 03 / 04 / 06, against 0, side by side (2026-12-24):
    # --mixed seeds 0-2: HPWL +0.2 / -0.3 / -2.5 / -1.0 / +3.1 %, 58-76 iterations fewer, CPU 0.79-0.92x;
    # fixed macros seeds 0-1: +0.2 / -0.2 / +0.6 / 0.0 / +0.1 %, 0-134 fewer (benchmarks/results/README.md)
    density_ramp_ratio: float = 0.3
    density_ramp_step: float = 1.2
    gamma: float = 4.0  # base gamma in bins: gamma = gamma * bin * 10^(k*overflow + b)
    gamma_k: float = 20.0 / 9.0
    gamma_b: float = -11.0 / 9.0
    mu_upper: float = 1.05
    mu_lower: float = 0.95
    ref_hpwl: float = 3.5e5
    # density-weight step when HPWL grew by dh: "replace": max(mu_lower, mu_upper * 2^(-dh/ref_hpwl));
    # "dreamplace" (DREAMPlace 4.x PlaceObj): mu_upper * clamp(mu_upper^(-dh/ref_hpwl), mu_lower, mu_upper);
    # either way the weight never falls below its start (flow.placer.global_place.GlobalPlacer.run)
    mu_rule: str = "replace"
    # the density term of the Jacobi preconditioner (grad / (pins + lambda * a)): "area": a is each node's
    # area; "charge": its charge as the density gradient counts it (area / bin area), DREAMPlace's balance of
    # the two terms in this placer's units (DREAMPlace's density weight is the bin area times smaller). Not
    # the mixed-size plateau's cause: ibm06 mixed seed 0 plateaus at overflow 0.35 either way (5.5449e6
    # "area", 5.4948e6 "charge", one seed: not enough to change the default every table stands on)
    precond_density: str = "area"
    ignore_net_degree: int = 100
    init_noise: float = 0.001  # std of the centre init, fraction of the core size
    enable_fillers: bool = True
    max_backtracks: int = 10
    # the operators' backend (flow.placer.ops.backend.pick_backend): "numba": the CPU kernels everywhere;
    # "torch": each stage's other backend (global placement's torch, the only GPU path; legalization's and
    # detailed placement's numpy and Python reference paths); "auto": numba on the CPU in global placement
    # from 10,000 movable nodes (about 2x faster per iteration at 210k cells, 20 % at ICCAD04's 27k; the
    # results agree with torch to float32 rounding, not bit for bit), in legalization and detailed
    # placement from 5,000 cells (the same moves as numpy: the ISM and reorder costs are whole millionths
    # on both, so ties break alike), the other backend below
    kernels: str = "auto"
    # global placement's numbering of the movable nodes and nets (flow.placer.netlist.build_netlist):
    # "design": the design's; "netlist": reverse Cuthill-McKee, so a net's pins sit near each other in
    # memory; "auto": netlist from flow.placer.netlist.AUTO_NETLIST_ORDER movable nodes. The same problem,
    # its float32 sums in another order. One gradient evaluation, netlist over design order, 1 / 2 threads
    # (benchmarks/node_order_profile.py): adaptec1-like 0.866 / 0.729 (the WA kernel 0.756 / 0.647),
    # the generated 1M-cell design 0.489 / 0.426 (WA 0.366 / 0.293)
    node_order: str = "auto"
    # legalization
    lg_row_search: int = 40  # rows tried on each side of a cell's row at most
    # Abacus row choice (flow.placer.legalize.legalize_cells): "quadratic": the rise of the row's
    # width-weighted squared displacement, pushed cells included, + width * (lg_dy_weight * dy)^2;
    # "displacement": the cell's own |dx| + lg_dy_weight * |dy| (weight 1 against 2: ICCAD04 -0.4 % to
    # +0.35 %, the adaptec1-like design -4.6 %)
    lg_cost: str = "quadratic"
    lg_dy_weight: float = 1.0
    # cells taken in the x order of their "center" or "left" edge; "best": both, the lower HPWL kept
    lg_order: str = "best"
    # detailed placement
    detailed: bool = True
    # at most; a round that gains under `dp_min_gain` of the HPWL ends it. 5e-4 with 2 ISM passes a round
    # (was 2e-4 with 4), detailed placement alone from the same legal placements of ICCAD04 ibm01-04, 06,
    # seeds 0-2, 1 thread (benchmarks/dp_screen.py): mixed-size HPWL +0.13 % at 0.52x its CPU, fixed macros
    # +0.09 % at 0.42x; 2 ISM passes alone +0.04 / +0.02 % at 0.84 / 0.79x, 1e-4 -0.06 % at 1.58x (fixed).
    # ICCAD04 gains 0.8 % in its first round, then 0.2 / 0.1 / 0.04 / 0.03 % (ibm04 mixed, seed 0)
    dp_rounds: int = 16
    dp_min_gain: float = 5e-4
    dp_ism_size: int = 128
    dp_ism_passes: int = 2
    # a round whose ISM saved under this share of what the round saved is followed by one ISM pass (the
    # adaptec1-like design: 1-3 % after its first round, four passes costing as much as the rest of the
    # round: DP 34.7 s against 53.1 s, HPWL 9.4126e6 against 9.4187e6)
    dp_ism_min_share: float = 0.05
    dp_reorder_passes: int = 1
    # windows of k cells one after the other, every k // 2 (or 1) cells, DREAMPlace's K-reorder way (from a
    # legalized adaptec1-like design one pass of windows of 3 saved 2.0 % in 0.46 s, four passes of the
    # batched kind that 0 used to pick, windows of 3 in net-independent batches, 0.7 % in 0.95 s; removed)
    dp_reorder_window: int = 3
    dp_shift_passes: int = 4
    dp_swap_passes: int = 3
    # mixed-size: the first leg (cells and macros) stops here at most: it plateaus near overflow 0.3 on
    # ICCAD04 (the stop below ends it)
    mixed_max_iterations: int = 1000
    # mixed-size: the first leg's plateau begins at the iteration its overflow first falls under this
    # (ICCAD04: iterations 340-420); the leg stops `mixed_plateau_iterations` later (0: at
    # mixed_max_iterations) and the cells' leg starts from its density weight there (below). 0: no
    # plateau, the former rule (the leg runs to mixed_max_iterations, the cells' leg from its final weight)
    mixed_plateau_overflow: float = 0.4
    # (benchmarks/mixed_stop_screen.py, ICCAD04 seeds 0 / 1, 1 thread, 2026-12-24: the first leg snapshotted
    # from 400 to 1,000 iterations, each finished by the flow: past 550 the final HPWL moves within 2-3 %
    # from snapshot to snapshot, none better on average; later iterates blow up on ibm04 (12e6 at 900).
    # `flow place --mixed`, seeds 0-2, against the former default: HPWL -6.4 / -3.0 / +2.7 / +0.9 / +0.9 %
    # on ibm01 / 02 / 03 / 04 / 06, CPU 0.97 / 0.74 / 0.71 / 0.71 / 0.77x; at 0 (the low weight only)
    # -6.4 / -5.0 / -1.1 / -0.5 / -0.6 % at the former CPU: benchmarks/results/README.md)
    mixed_plateau_iterations: int = 200
    # mixed-size: the cells' GP leg after macro legalization
    mixed_cells_restart: bool = False  # True: it starts with the initial density weight
    mixed_density_weight_factor: float = 0.5  # else: at this times the first leg's weight at its
    # plateau's start (or at its end when it never reached it). The cells' leg is better from a low weight:
    # ICCAD04 seed 0, the first leg stopped at 600, the cells' leg from 3e-6 / 6.6e-6 against half the
    # weight at 600: ibm02 4.4637e6 against 4.5184e6, ibm04 7.0894e6 against 7.1923e6; from ibm02's
    # converged iterate 850, 4.4610e6 against 4.6893e6 (benchmarks/mixed_stop_screen.py)
    # mixed-size: `macro_halo` of the cells' leg around the legalized macros (ICCAD04 ibm01 / ibm02: 0
    # 2.2062e6 / 4.6203e6, 0.1 2.2058e6 / 4.6386e6, 0.25 2.2145e6 / 4.6779e6, 0.5 2.2444e6 / 4.7539e6)
    mixed_macro_halo: float = 0.0
    dtype: str = "float32"

    def __post_init__(self) -> None:
        """Every number in its range, every choice one of its names; the error names the parameter."""
        for name, (lo, hi, lo_open) in RANGES.items():
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or v != v:
                raise FlowError(f"placer parameter {name}: expected a number, got {v!r}")
            if (v <= lo if lo_open else v < lo) or v > hi:
                left = "(" if lo_open else "["
                raise FlowError(f"placer parameter {name} = {v!r} is outside {left}{lo}, {hi}]")
        for name, allowed in CHOICES.items():
            if getattr(self, name) not in allowed:
                raise FlowError(f"placer parameter {name} = {getattr(self, name)!r}: expected one of {allowed}")
        for name in ("enable_fillers", "detailed", "mixed_cells_restart"):
            if not isinstance(getattr(self, name), bool):
                raise FlowError(f"placer parameter {name}: expected true or false, got {getattr(self, name)!r}")


INF = float("inf")
# name -> (lowest, highest, lowest excluded)
RANGES: dict[str, tuple[float, float, bool]] = {
    "bins_x": (0, 8192, False), "bins_y": (0, 8192, False), "target_density": (0.0, 1.0, True),
    "macro_halo": (0.0, 16.0, False), "stop_overflow": (0.0, 1.0, False),
    "gp_fail_overflow": (0.0, 1.0, True), "max_iterations": (1, 10**6, False),
    "stall_iterations": (0, 10**6, False), "stall_restart": (0, 10**6, False), "min_iterations": (0, 10**6, False),
    "density_weight": (0.0, INF, True), "density_ramp_ratio": (0.0, INF, False),
    "density_ramp_step": (1.0, 10.0, False),
    "gamma": (0.0, INF, True), "gamma_k": (-INF, INF, False), "gamma_b": (-INF, INF, False),
    "mu_upper": (1.0, 10.0, False), "mu_lower": (0.0, 1.0, True), "ref_hpwl": (0.0, INF, True),
    "ignore_net_degree": (2, 10**9, False), "init_noise": (0.0, 1.0, False), "max_backtracks": (0, 1000, False),
    "lg_row_search": (1, 10**6, False), "lg_dy_weight": (0.0, INF, False), "dp_rounds": (0, 10**4, False),
    "dp_min_gain": (0.0, 1.0, False),
    "dp_ism_size": (2, 10**6, False), "dp_ism_passes": (0, 10**4, False), "dp_ism_min_share": (0.0, 1.0, False),
    "dp_reorder_passes": (0, 10**4, False), "dp_reorder_window": (1, 8, False), "dp_shift_passes": (0, 10**4, False),
    "dp_swap_passes": (0, 10**4, False), "mixed_max_iterations": (1, 10**6, False),
    "mixed_density_weight_factor": (0.0, INF, True), "mixed_plateau_overflow": (0.0, 1.0, False),
    "mixed_plateau_iterations": (0, 10**6, False),
    "mixed_macro_halo": (0.0, 16.0, False),
}
CHOICES: dict[str, tuple[str, ...]] = {
    "mu_rule": ("replace", "dreamplace"), "precond_density": ("area", "charge"), "kernels": ("auto", "numba", "torch"),
    "lg_cost": ("quadratic", "displacement"), "lg_order": ("best", "center", "left"),
    "dtype": ("float32", "float64"), "node_order": ("auto", "design", "netlist"),
}
