"""DREAMPlace stand-in: `python dreamplace/Placer.py params.json` (see ../README.md). numpy only."""

import json
import logging
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402
from bookshelf import ParseError, read_design  # noqa: E402
from place import AssertFailure, hpwl, place  # noqa: E402

REQUIRED = ("aux_input", "global_place_stages")
DEFAULTS = {"gpu": 1, "result_dir": "results", "random_seed": 1000, "num_threads": 8, "stop_overflow": 0.1,
            "legalize_flag": 1, "detailed_place_flag": 1, "num_bins_x": 0, "num_bins_y": 0}


def fmt(v):
    return str(int(v)) if float(v).is_integer() else f"{v:.6f}"


def write_pl(path, db, x, y, orient):
    lines = ["UCLA pl 1.0", "# Created by the DREAMPlace stand-in", ""]
    for i, name in enumerate(db["names"]):
        tag = " /FIXED" if db["fixed"][i] else ""
        lines.append(f"{name} {fmt(x[i])} {fmt(y[i])} : {orient[i]}{tag}")
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    os.replace(tmp, path)


def iteration_line(it, step, hp, overflow, dw):
    return (f"iteration {it:4d}, ({step:4d}, {0:2d}, {0:2d}), Obj {hp * 1.05:.6E}, WL {hp * 1.02:.3E}, "
            f"Density {hp * overflow * 0.1:.3E}, DensityWeight {dw:.6E}, wHPWL {hp:.6E}, Overflow {overflow:.6E}, "
            f"MaxDensity {1 + 10 * overflow:.3E}, gamma {4.0 * (1 + overflow) * 10:.6E}, time {1.234:.3f}ms")


def main(argv):
    logging.root.name = "DREAMPlace"
    logging.basicConfig(level=logging.INFO, format="[%(levelname)-7s] %(name)s - %(message)s", stream=sys.stdout)
    print("========================================================")
    print("                 DREAMPlace (stand-in)                  ")
    print("========================================================")
    if len(argv) != 2:
        logging.error("One input parameters in json format in required")
        return 1
    with open(argv[1]) as fh:
        params = {**DEFAULTS, **json.load(fh)}
    for k in REQUIRED:
        if k not in params:
            logging.error("parameter %s is required", k)
            return 1
    logging.info("parameters = %s", params)
    mode = os.environ.get("DREAMPLACE_STANDIN_MODE", "")
    if params["gpu"]:
        logging.warning("stand-in: no CUDA, running on the CPU")
    t0 = time.time()
    try:
        db = read_design(params["aux_input"])
    except (ParseError, OSError) as exc:
        logging.error("%s", exc)
        return 1
    name = os.path.splitext(os.path.basename(params["aux_input"]))[0]
    logging.info("reading database takes %.2f seconds", time.time() - t0)
    if mode == "crash":
        raise RuntimeError("stand-in crash requested (DREAMPLACE_STANDIN_MODE=crash)")
    if mode == "hang":
        time.sleep(3600)
    try:
        x, y, orient, ok, overlaps = place(db, int(params["random_seed"]))
    except AssertFailure as exc:
        print(f"[ASSERT ] {exc}", file=sys.stderr)
        return 134
    final = hpwl(db, x, y)
    n_iter = 40
    gp = final * 0.97
    for it in range(n_iter):
        frac = it / (n_iter - 1)
        overflow = 1.0 - (1.0 - params["stop_overflow"] * 0.95) * frac
        hp = gp * (0.4 + 0.6 * frac)
        if mode == "nan" and it >= n_iter - 5:
            logging.info(iteration_line(it, it, float("nan"), float("nan"), 8e-5))
            continue
        logging.info(iteration_line(it, it, hp, overflow, 8e-5 * (1.05**it)))
    if mode == "diverge":
        logging.error("possible DIVERGENCE detected, roll back to the best position recorded")
    logging.info("optimizer nesterov takes %.3f seconds", time.time() - t0)
    it = n_iter
    if params["legalize_flag"]:
        if not ok or mode == "illegal":
            logging.error("legality check failed in greedy legalization, return illegal results after greedy "
                          "legalization.")
        if mode == "row_overlap":
            print("[ERROR  ] row 77 (1232, 1248), overlap node 16589 (1225, 1232, 1240, 1248) with node 21745 "
                  "(1238, 1232, 1250, 1248) site (1238, 1250), gap 2", flush=True)
        for i, j in overlaps:  # movable macros are not moved by the stand-in: report them as DREAMPlace does
            box = lambda k: f"{fmt(x[k])}, {fmt(y[k])}, {fmt(x[k] + db['w'][k])}, {fmt(y[k] + db['h'][k])}"  # noqa: E731
            print(f"[WARNING] macro {i} ({box(i)}) overlaps with macro {j} ({box(j)}) fixed: {int(db['fixed'][j])}",
                  flush=True)
        if mode == "macro_overlap":
            print("[WARNING] macro 32255 (1120, 1136, 1500, 1400) overlaps with macro 32263 (1400, 1200, 1600, 1500)"
                  " fixed: 0", flush=True)
        if mode == "legal0":
            logging.info("legal = 0")
        logging.info("legalization takes %.3f seconds", 0.01)
        logging.info(f"iteration {it:4d}, wHPWL {final * 1.01:.6E}, time {0.5:.3f}ms")
        it += 1
    if params["detailed_place_flag"]:
        logging.info("detailed placement takes %.3f seconds", 0.01)
        logging.info(f"iteration {it:4d}, wHPWL {final:.6E}, time {0.5:.3f}ms")
    logging.info("non-linear placement takes %.2f seconds", time.time() - t0)
    if mode != "nooutput":
        out = os.path.join(params["result_dir"], name)
        os.makedirs(out, exist_ok=True)
        path = os.path.join(out, f"{name}.gp.pl")
        write_pl(path, db, x, y, orient)
        logging.info("write placement solution to %s takes %.3f seconds", path, 0.01)
    logging.info("placement takes %.3f seconds", time.time() - t0)
    return 0


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main(sys.argv))
