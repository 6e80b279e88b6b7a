"""Issue-21 summary of a `macrodiff bench` runs folder: per design, each method's mean final HPWL, worst seed
over mean, and CPU seconds (all five stages, from the stage manifests, every candidate included), the CPU
ratio to one mixed-size run, the model's share (guidance-only mean / macrodiff mean - 1) and the control:
the best of as many mixed-size seeds as fit in macrodiff's CPU (mean over every subset of that size).

    python benchmarks/macrodiff_summary.py --runs runs/bench22 --out benchmarks/results/macrodiff_issue21.md

``--variant macrodiff@model2`` adds that method folder's mean, worst seed over mean and share over
guidance-only (e.g. ``centre_candidates=0``: every candidate from the model, guidance-only's CPU).
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics as st
from pathlib import Path

STAGES = ("01-sample", "02-legalize", "03-place", "04-finalize", "05-evaluate")
METHODS = ("macrodiff", "guidance-only", "dreamplace-mixed")


def seeds(runs: Path, design: str, method: str) -> list[tuple[float, float]]:
    """(final HPWL, CPU seconds) of every finished seed."""
    out = []
    for folder in sorted((runs / design / method).glob("seed*")):
        met = folder / "metrics.json"
        if not met.is_file():
            continue
        m = json.loads(met.read_text())
        if m.get("status") != "ok" or not m.get("legal"):
            continue
        cpu = 0.0
        for tag in STAGES:
            man = folder / f"{tag}.manifest.json"
            cpu += (json.loads(man.read_text()).get("cpu_seconds") or 0.0) if man.is_file() else 0.0
        out.append((float(m["hpwl"]), cpu))
    return out


def best_of(values: list[float], m: int) -> float:
    """Mean over every m-subset of its minimum (m clipped to 1..len)."""
    m = max(1, min(m, len(values)))
    return st.mean(min(c) for c in itertools.combinations(values, m))


def row(runs: Path, design: str, variant: str | None = None) -> dict | None:
    got = {meth: seeds(runs, design, meth) for meth in METHODS}
    if not (got["macrodiff"] and got["dreamplace-mixed"]):
        return None
    nan = float("nan")  # no guidance-only column (the paper's protocol tables): its figures are NaN
    mean = {k: st.mean(h for h, _ in v) if v else nan for k, v in got.items()}
    cpu = {k: st.mean(c for _, c in v) if v else nan for k, v in got.items()}
    md = [h for h, _ in got["macrodiff"]]
    fit = int(cpu["macrodiff"] // cpu["dreamplace-mixed"])
    return {"design": design, "n": len(md), "per_seed": md, "macrodiff": mean["macrodiff"],
            "worst_over_mean": max(md) / mean["macrodiff"],
            "guidance_only": mean["guidance-only"], "mixed": mean["dreamplace-mixed"],
            "md_vs_mixed": mean["macrodiff"] / mean["dreamplace-mixed"],
            "model_share_pct": 100.0 * (mean["guidance-only"] / mean["macrodiff"] - 1.0),
            "cpu_md": cpu["macrodiff"], "cpu_go": cpu["guidance-only"], "cpu_mixed": cpu["dreamplace-mixed"],
            "cpu_ratio": cpu["macrodiff"] / cpu["dreamplace-mixed"], "mixed_fit": fit,
            "best_of_mixed": best_of([h for h, _ in got["dreamplace-mixed"]], fit),
            **variant_columns(seeds(runs, design, variant) if variant else [], mean["guidance-only"])}


def variant_columns(got: list[tuple[float, float]], guidance_only: float) -> dict:
    """A variant's mean, worst seed over mean, CPU and share over guidance-only (empty when not run)."""
    if not got:
        return {}
    h = [v for v, _ in got]
    mean = st.mean(h)
    return {"variant_n": len(h), "variant": mean, "variant_worst_over_mean": max(h) / mean,
            "variant_cpu": st.mean(c for _, c in got), "variant_share_pct": 100.0 * (guidance_only / mean - 1.0)}


def _fmt(v: float, spec: str, unit: str = "") -> str:
    """``v`` formatted, or ``-`` where the column was not run (NaN)."""
    return "-" if v != v else f"{v:{spec}}{unit}"


def markdown(rows: list[dict]) -> str:
    head = ("| design | n | macrodiff | worst / mean | guidance-only | model share | mixed (one run) "
            "| macrodiff / mixed | CPU s md / go / mixed (x) | best of m mixed (m) |\n"
            "|---|---|---|---|---|---|---|---|---|---|\n")
    lines = [f"| {r['design']} | {r['n']} | {r['macrodiff'] / 1e6:.4f} | {r['worst_over_mean']:.3f} | "
             f"{_fmt(r['guidance_only'] / 1e6, '.4f')} | {_fmt(r['model_share_pct'], '+.2f', ' %')} | "
             f"{r['mixed'] / 1e6:.4f} | {r['md_vs_mixed']:.4f} | {r['cpu_md']:.1f} / {_fmt(r['cpu_go'], '.1f')} / "
             f"{r['cpu_mixed']:.1f} ({r['cpu_ratio']:.2f}) | {r['best_of_mixed'] / 1e6:.4f} ({r['mixed_fit']}) |"
             for r in rows]
    text = head + "\n".join(lines) + "\n"
    with_variant = [r for r in rows if "variant" in r]
    if with_variant:
        text += ("\n| design | n | variant | worst / mean | share over guidance-only | CPU s variant / go |\n"
                 "|---|---|---|---|---|---|\n" + "\n".join(
                     f"| {r['design']} | {r['variant_n']} | {r['variant'] / 1e6:.4f} | "
                     f"{r['variant_worst_over_mean']:.3f} | {r['variant_share_pct']:+.2f} % | "
                     f"{r['variant_cpu']:.1f} / {_fmt(r['cpu_go'], '.1f')} |" for r in with_variant) + "\n")
    return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", required=True, type=Path)
    ap.add_argument("--designs", default=None, help="Default: every design folder of the runs folder.")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--variant", default=None, help="Another method folder (e.g. macrodiff@model2) beside them.")
    a = ap.parse_args()
    names = a.designs.split(",") if a.designs else sorted(p.name for p in a.runs.iterdir() if p.is_dir())
    rows = [r for d in names if (r := row(a.runs, d, a.variant))]
    text = markdown(rows)
    print(text)
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(text)
        a.out.with_suffix(".json").write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
