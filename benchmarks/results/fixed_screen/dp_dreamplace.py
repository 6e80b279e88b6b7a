"""DREAMPlace's detailed placement alone on a given legal placement (its std cells movable, the rest fixed):
global placement off, its legalization (the adapter keeps it on) and detailed placement on.

    python benchmarks/results/fixed_screen/dp_dreamplace.py ibm02 LEGAL.pl WORK_DIR
"""

import json
import sys
import time
from pathlib import Path

from flow.bookshelf import read_placement
from flow.bookshelf.locate import load_design
from flow.dreamplace.adapter import run_dreamplace
from flow.metrics import hpwl
from flow.metrics.legality import check_legality

design = load_design(sys.argv[1])
placed = read_placement(sys.argv[2], design)
t0 = time.perf_counter()
res = run_dreamplace(design, placed, fixed=~(design.cell_mask & design.movable), work_dir=Path(sys.argv[3]), seed=0,
                     device="cpu", timeout=600, overrides={"global_place_flag": 0, "detailed_place_flag": 1})
print(json.dumps({"in": hpwl(design, placed), "out": hpwl(design, res.placement),
                  "legal": bool(check_legality(design, res.placement).legal),
                  "s": round(time.perf_counter() - t0, 1)}))
