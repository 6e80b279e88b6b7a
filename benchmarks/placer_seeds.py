"""The placer bench over several seeds: the built-in placer and DREAMPlace side by side on each seed (as
`flow bench --suite placer --seed S`), then HPWL on the mean per design. One seed of either placer is one
draw of a chaotic process (ibm06 mixed-size: 5.45-5.68e6 over five built-in seeds), so the mean over
seeds is the comparison that holds.

    python benchmarks/placer_seeds.py run --mode fixed|mixed --designs ibm01,... --seeds 5 --work DIR
    python benchmarks/placer_seeds.py summary --work DIR [--csv OUT.csv]

`run` writes DIR/MODE.DESIGN.SEED.json (the bench's JSON) and skips the ones already there (resumable);
`summary` prints, per mode and design, over the seeds both placers placed legally: each one's mean HPWL,
the ratio of the means, the per-seed ratios' range, the CPU ratio's mean; and over every seed each placer
placed (`*_all`), with the seeds each failed (`flow place` writes no illegal placement: DREAMPlace's
mixed-size result with macros overlapping is a failed seed here).
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path


def run(mode: str, designs: list[str], seeds: int, work: Path, threads: int) -> None:
    work.mkdir(parents=True, exist_ok=True)
    for s in range(seeds):
        for d in designs:
            out = work / f"{mode}.{d}.{s}.json"
            if out.is_file():
                continue
            subprocess.run([sys.executable, "-c", "from flow.cli import main; main()", "bench", "--suite", "placer",
                            "--mode", mode, "--designs", d, "--seed", str(s), "--threads", str(threads),
                            "--work", str(work / "work"), "--json", str(out)], check=True, stdout=subprocess.DEVNULL)


def summary(work: Path) -> list[dict]:
    groups: dict[tuple[str, str], list[dict]] = {}
    for f in sorted(work.glob("*.*.*.json")):
        mode, design, seed = f.stem.split(".")
        row = json.loads(f.read_text())["results"][0]
        groups.setdefault((mode, design), []).append({"seed": int(seed), **row})
    out = []
    for (mode, design), rows in sorted(groups.items()):
        ok = [r for r in rows if r.get("ok") and r.get("dreamplace_ok")]  # both placed the seed
        b_all = [r["hpwl"] for r in rows if r.get("ok")]
        dp_all = [r["dreamplace_hpwl"] for r in rows if r.get("dreamplace_ok")]
        if not ok:
            continue
        b = sum(r["hpwl"] for r in ok) / len(ok)
        dp = sum(r["dreamplace_hpwl"] for r in ok) / len(ok)
        ratios = [r["hpwl"] / r["dreamplace_hpwl"] for r in ok]
        out.append({"mode": mode, "design": design, "seeds": len(rows), "both_ok": len(ok),
                    "builtin_failed": len(rows) - len(b_all), "dreamplace_failed": len(rows) - len(dp_all),
                    "builtin_mean": round(b, 1), "dreamplace_mean": round(dp, 1),
                    "hpwl_ratio_of_means": round(b / dp, 4),
                    "seed_ratio_min": round(min(ratios), 4), "seed_ratio_max": round(max(ratios), 4),
                    # every seed each placer placed (a failed seed, such as DREAMPlace's illegal mixed-size
                    # results on ibm06, drops out of its own mean only)
                    "builtin_mean_all": round(sum(b_all) / len(b_all), 1),
                    "dreamplace_mean_all": round(sum(dp_all) / len(dp_all), 1),
                    "hpwl_ratio_all": round(sum(b_all) / len(b_all) / (sum(dp_all) / len(dp_all)), 4),
                    "cpu_ratio_mean": round(sum(r["cpu_ratio"] for r in ok) / len(ok), 3),
                    "builtin_legal": all(r["legal"] for r in ok),
                    "dreamplace_legal": all(r["dreamplace_legal"] for r in ok)})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--mode", choices=("fixed", "mixed"), required=True)
    r.add_argument("--designs", default="ibm01,ibm02,ibm03,ibm04,ibm06")
    r.add_argument("--seeds", type=int, default=5)
    r.add_argument("--threads", type=int, default=1)
    r.add_argument("--work", type=Path, required=True)
    s = sub.add_parser("summary")
    s.add_argument("--work", type=Path, required=True)
    s.add_argument("--csv", type=Path)
    a = ap.parse_args(argv)
    if a.cmd == "run":
        run(a.mode, a.designs.split(","), a.seeds, a.work, a.threads)
        return 0
    rows = summary(a.work)
    for row in rows:
        print(json.dumps(row))
    if a.csv and rows:
        with open(a.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
