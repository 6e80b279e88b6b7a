"""DREAMPlace params.json: rendered from `flow/templates/dreamplace_params.json.j2` (ISPD2005 test
settings), then the flow's overrides, checked against the keys DREAMPlace knows.

Bins (`num_bins_x = num_bins_y`, also in the global-placement stage), see :func:`bins_for`:
- the eight ISPD2005 designs get their upstream test setting (512: adaptec1, bigblue1; 1024:
  adaptec2-4, bigblue2; 2048: bigblue3, bigblue4);
- any other design by node count: <= 100,000 nodes -> 256 (ICCAD04/ISPD02 IBM designs, as in the
  reference runs), <= 350,000 -> 512, <= 2,097,152 (2^21: where sqrt(nodes) is nearer 2048 than 1024)
  -> 1024, larger -> 2048. The last bound was 1,000,000 until the generated 1M-cell design (1,000,060
  nodes) was checked: at 2048 bins DREAMPlace ended at HPWL 3.0734e7 in 1,049 s CPU, at 1024 at 2.7616e7 in
  864 s (global placement converged at iteration 794 / 746, under the 1,000 cap, so that cap is no handicap).
Seed: `random_seed = 1000 + seed`, so flow seed 0 is DREAMPlace's own test seed 1000.
"""

from __future__ import annotations

import json
import os
from functools import lru_cache
from pathlib import Path

import jinja2

from flow.errors import FlowError

TEMPLATE = "dreamplace_params.json.j2"
TEMPLATES = Path(__file__).resolve().parents[1] / "templates"
SEED_BASE = 1000

ISPD2005_BINS = {
    "adaptec1": 512,
    "bigblue1": 512,
    "adaptec2": 1024,
    "adaptec3": 1024,
    "adaptec4": 1024,
    "bigblue2": 1024,
    "bigblue3": 2048,
    "bigblue4": 2048,
}
SIZE_BINS = ((100_000, 256), (350_000, 512), (2**21, 1024))

# keys the adapter manages itself: an override of these would break reading the result back
# (`aux_input` names the design and so the result file; a `def_input` that exists makes DREAMPlace write
# `<design>.gp.def` instead of `.gp.pl`; the adapter writes Bookshelf only)
MANAGED = ("aux_input", "result_dir", "lef_input", "def_input", "verilog_input")

# Every key of DREAMPlace 4.x `dreamplace/params.json` (stored upstream revision aea864d9, the newest stored
# one), beyond those the template sets. DREAMPlace's Params.fromJson accepts ANY key silently (a misspelled key
# is simply ignored and its default used), so the adapter checks overrides against this list (and the
# install's own params.json). `timer_engine` is read by NonLinearPlace.py of that revision in timing mode.
# Not keys: `design_name` and `solution_file_suffix` are Params METHODS; a JSON key of that name would
# replace the method and crash Placer.py.
EXTRA_KEYS = frozenset(
    """
    lef_input def_input verilog_input shift_factor RePlAce_ref_hpwl RePlAce_LOWER_PCOF RePlAce_UPPER_PCOF
    RePlAce_skip_energy_flag gift_init_scale dump_global_place_solution_flag dump_legalize_solution_flag
    routability_opt_flag route_num_bins_x route_num_bins_y node_area_adjust_overflow max_num_area_adjust
    adjust_nctugr_area_flag adjust_rudy_area_flag adjust_pin_area_flag area_adjust_stop_ratio
    route_area_adjust_stop_ratio pin_area_adjust_stop_ratio unit_horizontal_capacity unit_vertical_capacity
    unit_pin_capacity max_route_opt_adjust_rate route_opt_adjust_exponent pin_stretch_ratio
    max_pin_opt_adjust_rate timing_opt_flag early_lib_input late_lib_input lib_input sdc_input
    wire_resistance_per_micron wire_capacitance_per_micron net_weighting_scheme momentum_decay_factor
    enable_net_weighting max_net_weight use_bb two_stage_density_scaler macro_halo_x macro_halo_y timer_engine
    """.split()
)
PARAMS_METHODS = frozenset({"design_name", "solution_file_suffix", "printWelcome", "printHelp", "toJson",
                            "fromJson", "dump", "load", "toMarkdownTable", "params_dict"})
# what a global_place_stages entry must hold: Placer.py reads [0]["learning_rate"], NonLinearPlace.py
# "optimizer" and "learning_rate", PlaceObj.py "iteration" and "wirelength"
STAGE_REQUIRED = ("iteration", "learning_rate", "wirelength", "optimizer")


def design_name(aux_input: str | os.PathLike) -> str:
    """The design name DREAMPlace derives from `aux_input` (Params.design_name): the file's base name with
    every `.aux` and `.AUX` removed. Its result is `<result_dir>/<name>/<name>.gp.pl`."""
    return os.path.basename(str(aux_input)).replace(".aux", "").replace(".AUX", "")


def result_path(result_dir: str | os.PathLike, aux_input: str | os.PathLike) -> Path:
    """Where DREAMPlace writes its Bookshelf result (Placer.py: `<result_dir>/<name>/<name>.gp.pl`)."""
    name = design_name(aux_input)
    return Path(result_dir) / name / f"{name}.gp.pl"


def bins_for(name: str, num_nodes: int) -> int:
    """The density-grid size for a design (see the module docstring for the rule)."""
    if name in ISPD2005_BINS:
        return ISPD2005_BINS[name]
    for limit, bins in SIZE_BINS:
        if num_nodes <= limit:
            return bins
    return 2048


@lru_cache(maxsize=1)
def _env() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATES)), undefined=jinja2.StrictUndefined, autoescape=False
    )
    env.filters["j"] = lambda v: json.dumps(v)
    return env


def known_keys(root: Path | None = None) -> set[str]:
    """Keys an override may set: the template's, DREAMPlace 4.x extras, and those the install's own
    `dreamplace/params.json` defines (when readable)."""
    keys = set(render_params(aux_input="x.aux", result_dir="r", gpu=0, num_threads=1, seed=0, num_bins=256))
    keys |= EXTRA_KEYS
    if root is not None:
        spec = Path(root) / "dreamplace" / "params.json"
        try:
            keys |= set(json.loads(spec.read_text()))
        except (OSError, ValueError):
            pass
    return keys - PARAMS_METHODS


def render_params(
    *, aux_input: str, result_dir: str, gpu: int, num_threads: int, seed: int, num_bins: int
) -> dict:
    """The template rendered and parsed: the effective parameters before overrides."""
    text = _env().get_template(TEMPLATE).render(
        aux_input=aux_input,
        result_dir=result_dir,
        gpu=int(gpu),
        num_threads=int(num_threads),
        random_seed=SEED_BASE + int(seed),
        num_bins=int(num_bins),
    )
    return json.loads(text)


def apply_overrides(params: dict, overrides: dict | None, root: Path | None = None) -> dict:
    """`params` with `overrides` applied; unknown or adapter-managed keys are errors. A bins override
    without its own `global_place_stages` carries over to the stage entries."""
    out = json.loads(json.dumps(params))
    if not overrides:
        return out
    known = known_keys(root)
    bad = sorted(k for k in overrides if k not in known or k in PARAMS_METHODS)
    if bad:
        raise FlowError(f"unknown DREAMPlace parameter(s) {', '.join(map(repr, bad))} in overrides")
    managed = sorted(k for k in overrides if k in MANAGED)
    if managed:
        raise FlowError(f"DREAMPlace parameter(s) {', '.join(managed)} are set by the adapter and cannot be overridden")
    if "legalize_flag" in overrides and not overrides["legalize_flag"]:
        raise FlowError("legalize_flag cannot be turned off: DREAMPlace's legalization and its legality checks are "
                        "the only signal of a legal result the adapter has")
    if "global_place_stages" in overrides:
        _check_stages(overrides["global_place_stages"])
    for k, v in overrides.items():
        out[k] = v
        if k in ("num_bins_x", "num_bins_y") and "global_place_stages" not in overrides:
            for stage in out["global_place_stages"]:
                stage[k] = v
    return out


def _check_stages(stages: object) -> None:
    if not isinstance(stages, list) or not stages or not all(isinstance(s, dict) for s in stages):
        raise FlowError("global_place_stages must be a non-empty list of stage dicts")
    for i, stage in enumerate(stages):
        missing = [k for k in STAGE_REQUIRED if k not in stage]
        if missing:
            raise FlowError(f"global_place_stages[{i}] lacks {', '.join(missing)} (DREAMPlace needs them)")


def default_threads() -> int:
    """DREAMPlace's thread count: the flow's placer threads now (`--threads`, flow.placer.threads: 1 on a
    Dask worker; outside a seed, $OMP_NUM_THREADS when set, else every core)."""
    from flow.placer.threads import configured_threads

    return configured_threads()
