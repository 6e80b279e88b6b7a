"""DREAMPlace stand-in: `python dreamplace/Placer.py params.json` (see ../README.md). numpy only."""

import json
import logging
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402
from bookshelf import CppAssert, ParseError, read_design  # noqa: E402
from place import AssertFailure, hpwl, place  # noqa: E402

# defaults of the keys the stand-in reads, as in upstream dreamplace/params.json (4.x); like upstream, any
# other key in the JSON is accepted and ignored
DEFAULTS = {"aux_input": "", "def_input": "", "gpu": 1, "result_dir": "results", "random_seed": 1000,
            "num_threads": 8, "stop_overflow": 0.1, "legalize_flag": 1, "abacus_legalize_flag": 1,
            "detailed_place_flag": 0, "global_place_flag": 1, "num_bins_x": 0, "num_bins_y": 0,
            "global_place_stages": None}
MODES = ("illegal", "abacus_fallback", "macro_overlap", "macro_recovered", "legal0", "ism_overlap", "diverge", "nan",
         "crash", "hang", "nooutput", "write_fail", "abort", "early_stop", "early_stop_seed0")


class CppOut:
    """The C++ ops print with C stdio, which is block-buffered on a pipe: their lines reach the log only at
    the next fflush (the legality check flushes on entry) or at exit, after Python lines printed later."""

    def __init__(self):
        self.buf = []

    def __call__(self, level, msg):
        prefix = {"INFO": "[INFO   ] ", "WARNING": "[WARNING] ", "ERROR": "[ERROR  ] ", "DEBUG": "[DEBUG  ] "}[level]
        self.buf.append(prefix + msg)

    def flush(self):
        for line in self.buf:
            sys.stdout.write(line + "\n")
        self.buf.clear()
        sys.stdout.flush()


cpp = CppOut()


def fmt_int(v):
    return str(int(round(float(v))))


def design_name(aux):
    return os.path.basename(aux).replace(".aux", "").replace(".AUX", "")


def write_pl(path, db, x, y, orient):
    """The result as DREAMPlace's C++ Bookshelf writer lays it out: header, blank line, integer positions."""
    lines = ["UCLA pl 1.0", ""]
    for i, name in enumerate(db["names"]):
        tag = f" {db['fixed_tag'][i]}" if db["fixed"][i] else ""
        lines.append(f"{name} {fmt_int(x[i])} {fmt_int(y[i])} : {orient[i]}{tag}")
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    os.replace(tmp, path)


def iteration_line(it, step, obj, dw, hp, overflow, gamma):
    """EvalMetrics' line in global placement (the fields DREAMPlace's Nesterov loop fills)."""
    return (f"iteration {it:4d}, ({step:4d}, {0:2d}, {0:2d}), Obj {obj:.6E}, DensityWeight {dw:.6E}, "
            f"wHPWL {hp:.6E}, Overflow {overflow:.6E}, MaxDensity {1 + 10 * overflow:.3E}, gamma {gamma:.6E}, "
            f"time {1.234:.3f}ms")


def box(db, x, y, k):
    return f"{x[k]:g}, {y[k]:g}, {x[k] + db['w'][k]:g}, {y[k] + db['h'][k]:g}"


def legality_check(failing_lines):
    """The C++ check: flush what is buffered, print the violations (buffered), return the verdict."""
    cpp.flush()
    for line in failing_lines:
        cpp("ERROR", line)
    cpp("INFO", "Legality check takes 0.5 ms")
    return not failing_lines


ROW_OVERLAP = ("row 77 (1232, 1248), overlap node 16589 (1225, 1232, 1240, 1248) with node 21745 "
               "(1238, 1232, 1250, 1248) site (1238, 1250), gap 2")


def overlap_a_macro(db, x, y):
    """Put the first movable row-height cell on the lower-left corner of the first multi-row object (as
    DREAMPlace's ISM left ICCAD04 ibm06); the C++ check's line for it."""
    rh = db["rows"][0]["h"]
    cells = np.flatnonzero(~db["fixed"] & (np.abs(db["h"] - rh) < 1e-9))
    macros = np.flatnonzero((db["h"] > rh + 1e-9) & (db["w"] > 0))
    i, j = int(cells[0]), int(macros[0])
    x[i], y[i] = x[j], y[j]
    row = int(round((y[j] - db["rows"][0]["y"]) / rh))
    return (f"row {row} ({fmt_int(y[j])}, {fmt_int(y[j] + rh)}), overlap node {j} ({box(db, x, y, j)}) with node {i} "
            f"({box(db, x, y, i)}) site ({fmt_int(x[i])}, {fmt_int(x[i] + db['w'][i])}), gap 0")


def abort_like_cpp(msg):
    """dreamplaceAssert: the message on stderr, then abort() (the parent sees SIGABRT)."""
    import resource
    import signal

    cpp.flush()
    sys.stderr.write(f"[ASSERT ] {msg}\n")
    sys.stderr.flush()
    try:
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))  # no core file in the stand-in's folder
    except (ValueError, OSError):
        pass
    os.kill(os.getpid(), signal.SIGABRT)


def place_flow(params, mode):
    if params["gpu"]:
        # a CPU-only build given gpu 1 (Placer.place asserts on its compile configuration)
        raise AssertionError("CANNOT enable GPU without CUDA compiled")
    np.random.seed(params["random_seed"])
    t0 = time.time()
    try:
        db = read_design(params["aux_input"])
    except (ParseError, OSError) as exc:
        logging.error("%s", exc)
        return 1
    except CppAssert as exc:
        abort_like_cpp(str(exc))
    name = design_name(params["aux_input"])
    logging.info("reading database takes %.2f seconds", time.time() - t0)
    if mode == "crash":
        raise RuntimeError("stand-in crash requested (DREAMPLACE_STANDIN_MODE=crash)")
    if mode == "hang":
        time.sleep(3600)
    if mode == "abort":
        abort_like_cpp("abacus_legalize.cpp:101: abacusLegalizeRowCPU: Assertion `...' failed (stand-in)")
    try:
        x, y, orient, ok, overlaps = place(db, int(params["random_seed"]))
    except AssertFailure as exc:
        abort_like_cpp(str(exc))
    ism_bad = overlap_a_macro(db, x, y) if mode == "ism_overlap" else None
    final = hpwl(db, x, y)
    n_iter = 40
    gp = final * 0.97
    logging.info("use nesterov optimizer")
    for it in range(n_iter):
        frac = it / (n_iter - 1)
        overflow = 1.0 - (1.0 - params["stop_overflow"] * 0.95) * frac
        hp = gp * (0.4 + 0.6 * frac)
        dw = 8e-5 * (1.05**it)
        if mode == "nan" and it >= n_iter - 5:
            hp = overflow = float("nan")
        early = mode == "early_stop" or (mode == "early_stop_seed0" and int(params["random_seed"]) == 1000)
        if early and it > 10:  # DREAMPlace's own early stop (NonLinearPlace.py): no message, overflow still high
            break
        logging.info(iteration_line(it, it, hp * 1.05, dw, hp, 0.967 if early else overflow, 40.0 * (1 + overflow)))
        if mode == "diverge" and it == n_iter - 3:
            logging.warning("Divergence detected: overflow plateau (0.0004 < 0.0010)")
            logging.error("possible DIVERGENCE detected, roll back to the best position recorded")
            break
    logging.info("optimizer nesterov takes %.3f seconds", time.time() - t0)
    it = n_iter
    legal = True
    if params["legalize_flag"]:
        logging.info("Start legalization")
        macro_ids = sorted({i for pair in overlaps for i in pair if not db["fixed"][i]})
        cpp("INFO", f"Macro legalization: regard {len(macro_ids)} cells as dummy fixed (movable macros)")
        if mode in ("macro_recovered", "macro_overlap") or overlaps:
            # the intermediate fast check (after the LP round) prints WARNINGs; Hannan grid rounds may repair it
            i, j = overlaps[0] if overlaps else (32255, 32263)
            cpp("WARNING", f"macro {i} (1120, 1136, 1500, 1400) var 0 overlaps with macro {j} "
                           f"(1400, 1200, 1600, 1500) var 1, fixed: 0")
        bad_macros = list(overlaps) if overlaps else ([(32255, 32263)] if mode == "macro_overlap" else [])
        for k, (i, j) in enumerate(bad_macros):  # the final check prints ERRORs
            cpp("ERROR", f"macro {i} ({box(db, x, y, i) if i < len(x) else '1120, 1136, 1500, 1400'}) var {k} "
                         f"overlaps with macro {j} ({box(db, x, y, j) if j < len(x) else '1400, 1200, 1600, 1500'}) "
                         f"var {k + 1}, fixed: {int(j < len(x) and db['fixed'][j])}")
        if bad_macros:
            cpp("ERROR", "Macro legality check FAILED")
        cpp("INFO", "Macro legalization takes 1.2 ms")
        greedy_bad = (not ok) or bool(bad_macros) or mode == "illegal"
        legal = legality_check([ROW_OVERLAP] if greedy_bad else [])
        if not legal:
            logging.error("legality check failed in greedy legalization, return illegal results after greedy "
                          "legalization.")
        elif params["abacus_legalize_flag"]:
            if not legality_check([ROW_OVERLAP] if mode == "abacus_fallback" else []):
                logging.error("legality check failed in abacus legalization, return legal results after greedy "
                              "legalization.")
        logging.info("legalization takes %.3f seconds", 0.01)
        logging.info(f"iteration {it:4d}, wHPWL {final * 1.01:.6E}, time {0.5:.3f}ms")
        it += 1
    if params["detailed_place_flag"]:
        logging.info("Start ABCDPlace for refinement")
        legal = legality_check([] if legal else [ROW_OVERLAP])
        logging.info("ABCDPlace input legal flag = %d", legal)
        if legal:
            for step in ("K-Reorder", "Independent set matching", "Global swap", "K-Reorder"):
                flag = 0 if mode == "legal0" or (ism_bad and step == "Independent set matching") else 1
                legality_check([ism_bad or ROW_OVERLAP] if flag == 0 else [])
                logging.info("%s legal flag = %d", step, flag)
                if not flag:
                    break
        logging.info("detailed placement takes %.3f seconds", 0.01)
        logging.info(f"iteration {it:4d}, wHPWL {final:.6E}, time {0.5:.3f}ms")
    logging.info("non-linear placement takes %.2f seconds", time.time() - t0)
    if mode != "nooutput":
        out = os.path.join(params["result_dir"], name)
        if not os.path.exists(out):
            os.makedirs(out, exist_ok=True)
        path = os.path.join(out, f"{name}.gp.pl")
        logging.info("writing to %s", path)
        cpp("INFO", f"writing placement to {path}")
        if mode == "write_fail":
            cpp("ERROR", f"unable to open {path} for write")
        else:
            write_pl(path, db, x, y, orient)
        logging.info("write PL takes %.3f seconds", 0.01)
    return 0


def main(argv):
    logging.root.name = "DREAMPlace"
    logging.basicConfig(level=logging.INFO, format="[%(levelname)-7s] %(name)s - %(message)s", stream=sys.stdout)
    print("==============================================")
    print("  DREAMPlace stand-in (tests of flow.dreamplace)")
    print("==============================================")
    if len(argv) == 1 or "-h" in argv[1:] or "--help" in argv[1:]:
        print("usage: python dreamplace/Placer.py params.json")
        return 0  # upstream prints its parameter table and exits 0
    if len(argv) != 2:
        logging.error("One input parameters in json format in required")
        return 0  # upstream calls exit(): status 0
    with open(argv[1]) as fh:
        params = {**DEFAULTS, **json.load(fh)}
    logging.info("parameters = %s", params)
    mode = os.environ.get("DREAMPLACE_STANDIN_MODE", "")
    if mode and mode not in MODES:
        raise SystemExit(f"unknown DREAMPLACE_STANDIN_MODE {mode!r} ({', '.join(MODES)})")
    # upstream takes the first stage's learning rate before placing
    params["global_place_stages"][0]["learning_rate"]  # noqa: B018
    t0 = time.time()
    try:
        return place_flow(params, mode)
    finally:
        cpp.flush()
        logging.info("placement takes %.3f seconds", time.time() - t0)


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main(sys.argv))
