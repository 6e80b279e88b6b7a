"""The paper's own figures, per (design, configuration, metric), in base units (HPWL and displacement as
numbers, seconds as seconds), from the CSVs shipped in `flow/data/` (copies of ../shared/reference)."""

from __future__ import annotations

from importlib import resources
from io import StringIO

import numpy as np
import pandas as pd

from flow.errors import FlowError

COLUMNS = ["design", "paper", "metric", "mean", "std", "best", "degr_pct", "timeout"]
# the ablations' caption says HPWL x1e5, but the values are Table 1's x1e6 figures (bigblue3 299.3 in both)
ABLATION_DESIGN = "bigblue3"
SOURCES = {
    "table1": "the paper's Table 1 (ISPD2005 MMS, mean ± std (best) of 10 runs; DREAMPlace one run)",
    "architecture": "the paper's Table 2 (bigblue3; HPWL printed as x1e5, the same figures as Table 1's x1e6)",
    "guidance": "the paper's Table 3 (bigblue3; HPWL printed as x1e5, the same figures as Table 1's x1e6)",
    "runtime": "the paper's runtime table (appendix): macro placement generation on an NVIDIA RTX A6000 GPU "
               "(AMD EPYC 7513 CPU)",
}


def _read(name: str) -> pd.DataFrame:
    text = resources.files("flow").joinpath("data", name).read_text()
    return pd.read_csv(StringIO(text), dtype=str)


def _num(s: pd.Series, scale: float = 1.0) -> pd.Series:
    return pd.to_numeric(s, errors="coerce") * scale


def _table1() -> pd.DataFrame:
    df = _read("paper_table1_hpwl.csv")
    out = pd.DataFrame({"design": df["design"], "paper": df["method"], "metric": "hpwl",
                        "mean": _num(df["mean"], 1e6), "std": _num(df["std"], 1e6), "best": _num(df["best"], 1e6),
                        "degr_pct": np.nan, "timeout": df["mean"].str.strip().eq("T/O")})
    return out


def _ablation(table: str) -> pd.DataFrame:
    df = _read("paper_ablations_bigblue3.csv")
    df = df[df["table"] == table]
    rows = []
    for r in df.itertuples():
        rows.append({"design": ABLATION_DESIGN, "paper": r.config, "metric": "displacement",
                     "mean": float(r.displacement_1e3) * 1e3, "std": np.nan, "best": np.nan,
                     "degr_pct": pd.to_numeric(r.displacement_degradation_pct), "timeout": False})
        rows.append({"design": ABLATION_DESIGN, "paper": r.config, "metric": "hpwl",
                     "mean": float(r.hpwl_mean_1e5) * 1e6, "std": float(r.hpwl_std_1e5) * 1e6, "best": np.nan,
                     "degr_pct": pd.to_numeric(r.hpwl_degradation_pct), "timeout": False})
    return pd.DataFrame(rows, columns=COLUMNS)


def _runtime() -> pd.DataFrame:
    df = _read("paper_runtime_seconds.csv")
    long = df.melt(id_vars="design", var_name="paper", value_name="mean")
    return pd.DataFrame({"design": long["design"], "paper": long["paper"], "metric": "sample_seconds",
                         "mean": _num(long["mean"]), "std": np.nan, "best": np.nan, "degr_pct": np.nan,
                         "timeout": False})


def paper_figures(source: str) -> pd.DataFrame:
    """The paper's figures of one of its tables (SOURCES), long form (COLUMNS)."""
    if source == "table1":
        df = _table1()
    elif source in ("architecture", "guidance"):
        df = _ablation(source)
    elif source == "runtime":
        df = _runtime()
    else:
        raise FlowError(f"no paper figures called {source!r} (known: {', '.join(SOURCES)})")
    return df[COLUMNS].reset_index(drop=True)


def paper_best(figures: pd.DataFrame, design: str, metric: str) -> float:
    """The paper's best (lowest) mean for `metric` on `design` over its configurations (NaN: none)."""
    sel = figures[(figures["design"] == design) & (figures["metric"] == metric) & ~figures["timeout"]]
    return float(sel["mean"].min()) if len(sel) else float("nan")
