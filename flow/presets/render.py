"""A preset's tables as text: Markdown and LaTeX from one context (ours beside the paper's, per metric)."""

from __future__ import annotations

import math

import pandas as pd

from flow.presets.definitions import Preset
from flow.tables import REPAIRED_MARK, STAGE_NAMES, congestion_cell

# metric -> (label, exponent of its unit, whether the cell shows the best seed)
METRIC_UNITS = {"hpwl": ("HPWL", 6, True), "displacement": ("Macro displacement", 3, False),
                "sample_seconds": ("Sample stage s", 0, False)}
CONGESTION_HEAD = "Top-10 % ACE (RUDY)"  # flow table's congestion figure (summarize's ace_10_mean / ace_10_std)


def _bad(v) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def num(v, scale: float = 1.0) -> str:
    """Two decimals, or three significant digits for a small number; `-` for none."""
    if _bad(v):
        return "-"
    x = float(v) / scale
    return f"{x:.2f}" if abs(x) >= 0.1 or x == 0 else f"{x:.3g}"


def ratio(v) -> str:
    return "-" if _bad(v) else f"{float(v):.3f}"


def secs(v) -> str:
    return "-" if _bad(v) else f"{float(v):.2f}"


def stat_cell(mean, std, best, scale: float, with_best: bool) -> str:
    if _bad(mean):
        return "-"
    text = num(mean, scale) + ("" if _bad(std) else f" ± {num(std, scale)}")
    return text + (f" ({num(best, scale)})" if with_best and not _bad(best) else "")


def _count(r: dict, key: str) -> int:
    v = r.get(key)
    return 0 if _bad(v) else int(v)


def _not_run(r: dict) -> str | None:
    """`failed` / `not run` for a row without a successful seed, None for one with."""
    if _count(r, "n"):
        return None
    return "failed" if _count(r, "failures") else "not run"


def _ours(r: dict, k: str, scale: float, with_best: bool) -> str:
    return _not_run(r) or stat_cell(r.get(f"{k}_mean"), r.get(f"{k}_std"), r.get(f"{k}_best"), scale, with_best)


def _paper(r: dict, k: str, scale: float, with_best: bool) -> str:
    if r.get(f"paper_{k}_timeout") is True:
        return "T/O"
    return stat_cell(r.get(f"paper_{k}_mean"), r.get(f"paper_{k}_std"), r.get(f"paper_{k}_best"), scale,
                     with_best)


def _pct(v) -> str:
    return "-" if _bad(v) else f"{float(v):+.1f}"


def ours_best(metric: str, has_ref: bool) -> bool:
    """Whether a table shows `÷ our best`: for HPWL, where no reference row gives Degr. % instead."""
    return metric == "hpwl" and not has_ref


def _metric_head(k: str, has_ref: bool) -> list[str]:
    """A metric's header cells: ours, the paper's, Degr. % (with a reference row), the ratios."""
    if k == "congestion":
        return [CONGESTION_HEAD]
    label, exp, _ = METRIC_UNITS[k]
    unit = f" x1e{exp}" if exp else ""
    head = [f"{label}{unit}", f"{label} (paper)"]
    head += [f"{label} Degr. %", f"{label} Degr. % (paper)"] if has_ref else []
    head += [f"{label} ÷ our best"] if ours_best(k, has_ref) else []
    return head + [f"{label} ÷ paper's best"] + ([] if has_ref else [f"{label} (paper) ÷ paper's best"])


def _metric_cells(r: dict, k: str, has_ref: bool) -> list[str]:
    """One row's cells of a metric, as `_metric_head` names them; congestion as flow table prints it."""
    if k == "congestion":
        return [_not_run(r) or congestion_cell(r.get("ace_10_mean"), r.get("ace_10_std"))]
    _, exp, best = METRIC_UNITS[k]
    mark = f" {REPAIRED_MARK}" if k == "hpwl" and _count(r, "repaired") else ""
    cells = [_ours(r, k, 10.0**exp, best) + mark, _paper(r, k, 10.0**exp, best)]
    cells += [_pct(r.get(f"degr_{k}_pct")), _pct(r.get(f"paper_{k}_degr_pct"))] if has_ref else []
    cells += [ratio(r.get(f"{k}_to_our_best"))] if ours_best(k, has_ref) else []
    cells += [ratio(r.get(f"{k}_to_paper_best"))]
    return cells + ([] if has_ref else [ratio(r.get(f"paper_{k}_to_paper_best"))])


def main_table(preset: Preset, summary: pd.DataFrame, latex: bool) -> tuple[list[str], list[list[str]]]:
    """Header and rows: Design, Config, n, then per metric ours | (paper) | Degr. % | ÷ the paper's best
    (congestion: ours only, top-10 % ACE mean ± std, flow table's cell)."""
    has_ref = preset.reference() is not None
    head = ["Design", "Config", "n"] + [h for k in preset.metrics for h in _metric_head(k, has_ref)]
    rows = [[r["design"], r["column"], str(_count(r, "n"))] + [c for k in preset.metrics
                                                              for c in _metric_cells(r, k, has_ref)]
            for r in summary.to_dict("records")]
    if latex:
        head, rows = [_tex(h) for h in head], [[_tex(c) for c in row] for row in rows]
    return head, rows


def stage_table(summary: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    """Per (design, column) run: device, threads, 1-min load, each stage's mean wall / CPU seconds."""
    head = ["Design", "Config", "n", "device", "threads", "load (1 min)"]
    head += [f"{st} wall / CPU s" for st in STAGE_NAMES] + ["total wall / CPU s"]
    rows = []
    for r in summary.to_dict("records"):
        if not _count(r, "n"):
            continue
        loads = [r.get(f"load1_{st}_mean") for st in STAGE_NAMES]
        loads = [v for v in loads if not _bad(v)]
        cells = [r["design"], r["column"], str(_count(r, "n")), str(r.get("device", "-")),
                 str(r.get("threads", "-")), secs(sum(loads) / len(loads)) if loads else "-"]
        walls = [r.get(f"wall_{st}_mean") for st in STAGE_NAMES]
        cpus = [r.get(f"cpu_{st}_mean") for st in STAGE_NAMES]
        cells += [f"{secs(w)} / {secs(c)}" for w, c in zip(walls, cpus, strict=True)]
        total = [sum(v for v in vs if not _bad(v)) for vs in (walls, cpus)]
        cells.append(f"{secs(total[0])} / {secs(total[1])}")
        rows.append(cells)
    return head, rows


def _tex(text: str) -> str:
    """LaTeX for a cell or a note (our text has no backslashes)."""
    for a, b in (("_", r"\_"), ("%", r"\%"), ("&", r"\&"), ("#", r"\#"), ("±", r"$\pm$"), ("÷", r"$\div$"),
                 (REPAIRED_MARK, r"$^\dagger$")):
        text = str(text).replace(a, b)
    return text


def context(preset: Preset, summary: pd.DataFrame, notes: list[str], latex: bool) -> dict:
    head, rows = main_table(preset, summary, latex)
    s_head, s_rows = stage_table(summary)
    if latex:
        s_head = [_tex(h) for h in s_head]
        s_rows = [[_tex(c) for c in row] for row in s_rows]
    return {"title": preset.title, "preset": preset.name, "head": head, "rows": rows, "stage_head": s_head,
            "stage_rows": s_rows, "notes": [_tex(n) for n in notes] if latex else notes,
            "caption": _tex(f"{preset.title}: ours beside the paper's figures (paper)") if latex else ""}


def render_preset(preset: Preset, summary: pd.DataFrame, notes: list[str], fmt: str) -> str:
    from flow.stages.render import render

    latex = fmt == "tex"
    return render(f"preset.{fmt}.j2", **context(preset, summary, notes, latex))
