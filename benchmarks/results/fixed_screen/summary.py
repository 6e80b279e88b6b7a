"""Per design and knob: HPWL of each seed, the mean (x1e6), total wall and detailed-placement seconds.
    python benchmarks/results/fixed_screen/summary.py [fixed|mixed]"""
import collections
import json
import sys
from pathlib import Path

rows = collections.defaultdict(list)
for f in (Path(__file__).parent / (sys.argv[1] if len(sys.argv) > 1 else "fixed")).glob("*.json"):
    design, rest = f.stem.split(".", 1)
    knob, seed = rest.rsplit(".", 1)
    j = json.loads(f.read_text())
    rows[(design, knob)].append((int(seed), j["hpwl"], j["times"]["total"], j["times"]["detailed"]))
for (design, knob), v in sorted(rows.items()):
    v.sort()
    mean = sum(r[1] for r in v) / len(v) / 1e6
    print(design, knob, " ".join(f"{h / 1e6:.4f}" for _, h, _, _ in v), f"mean {mean:.4f}",
          f"wall {sum(r[2] for r in v):.1f} dp {sum(r[3] for r in v):.1f}")
