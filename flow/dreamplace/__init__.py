"""DREAMPlace subprocess adapter: find an install, write a normalized Bookshelf copy, render the
params JSON, run `python dreamplace/Placer.py params.json`, read the result back, check its log."""

from flow.dreamplace.adapter import DreamPlaceResult, run_dreamplace
from flow.dreamplace.locate import UPSTREAM_COMMIT, dreamplace_version, find_dreamplace
from flow.dreamplace.log import LogReport, parse_log
from flow.dreamplace.params import bins_for, design_name, render_params, result_path

__all__ = [
    "UPSTREAM_COMMIT",
    "DreamPlaceResult",
    "LogReport",
    "bins_for",
    "design_name",
    "dreamplace_version",
    "find_dreamplace",
    "parse_log",
    "render_params",
    "result_path",
    "run_dreamplace",
]
