"""Strict Bookshelf parser of the stand-in (DREAMPlace's rules, see ../README.md). numpy only."""

from __future__ import annotations

import os
import re

import numpy as np

# Limbo's Bookshelf scanner (the parser DREAMPlace links): INTEGER [+-]?[0-9]+, DOUBLE [+-]?[0-9]+"."[0-9]*
# (no exponent, no leading dot), STRING [A-Za-z][A-Za-z0-9_,.$-[]/]* (a name starts with a letter)
_EXP = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$")
_NUM = re.compile(r"^[-+]?\d+(\.\d*)?$")
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_,.$\-\[\]/]*$")


class ParseError(Exception):
    pass


class CppAssert(Exception):
    """A dreamplaceAssertMsg in DREAMPlace's C++ reader: message on stderr, then abort()."""


def _warn(msg):
    # DREAMPlace's C++ reader warns (and goes on) where the stand-in's parser would otherwise stop
    print(f"[WARNING] {msg}", flush=True)


def _lines(path):
    with open(path, encoding="utf-8") as fh:
        for i, raw in enumerate(fh, 1):
            line = raw.split("#", 1)[0].strip()
            if line:
                yield i, line


def _num(tok, path, ln):
    if _EXP.match(tok):
        raise ParseError(f"{path}:{ln}: number with an exponent {tok!r} is not supported")
    if not _NUM.match(tok):
        raise ParseError(f"{path}:{ln}: expected a number, got {tok!r}")
    return float(tok)


def read_aux(aux):
    with open(aux, encoding="utf-8") as fh:
        text = fh.read()
    if ":" not in text:
        raise ParseError(f"{aux}: bad .aux")
    files = text.split(":", 1)[1].split()
    base = os.path.dirname(aux)
    out = {}
    for f in files:
        out[f.rsplit(".", 1)[-1]] = os.path.join(base, f)
    for ext in ("nodes", "nets", "pl", "scl"):
        if ext not in out:
            raise ParseError(f"{aux}: no .{ext} file listed")
    return out


def read_nodes(path):
    names, w, h, term = [], [], [], []
    for ln, line in _lines(path):
        tok = line.split()
        if tok[0] in ("UCLA", "NumNodes", "NumTerminals"):
            continue
        if len(tok) < 3:
            raise ParseError(f"{path}:{ln}: bad node line")
        if not _NAME.match(tok[0]):
            raise ParseError(f"{path}:{ln}: node name {tok[0]!r} is not a Bookshelf STRING token")
        names.append(tok[0])
        w.append(_num(tok[1], path, ln))
        h.append(_num(tok[2], path, ln))
        term.append(len(tok) > 3 and tok[3] in ("terminal", "terminal_NI"))
    return names, np.array(w), np.array(h), np.array(term, bool)


def read_nets(path, index):
    net_names, starts, pin_node, dx, dy = [], [], [], [], []
    expect = 0
    for ln, line in _lines(path):
        tok = line.split()
        if tok[0] in ("UCLA", "NumNets", "NumPins"):
            continue
        if tok[0] == "NetDegree":
            if expect:
                raise ParseError(f"{path}:{ln}: previous net has {expect} pins missing")
            if len(tok) < 4 or tok[1] != ":":
                raise ParseError(f"{path}:{ln}: NetDegree line without a net name")
            expect = int(tok[2])
            net_names.append(tok[3])
            starts.append(len(pin_node))
            continue
        if not expect:
            raise ParseError(f"{path}:{ln}: pin outside a net")
        if len(tok) < 5 or tok[2] != ":":
            raise ParseError(f"{path}:{ln}: pin line without ': dx dy'")
        if tok[0] not in index:  # place_io: a pin of an unknown node is dropped with a warning
            _warn(f"Pin not found: {tok[0]}.")
            expect -= 1
            continue
        pin_node.append(index[tok[0]])
        dx.append(_num(tok[3], path, ln))
        dy.append(_num(tok[4], path, ln))
        expect -= 1
    starts.append(len(pin_node))
    return net_names, np.array(starts), np.array(pin_node, np.int64), np.array(dx), np.array(dy)


def read_wts(path, net_index, node_index):
    weights = {}
    for ln, line in _lines(path):
        tok = line.split()
        if tok[0] == "UCLA":
            continue
        if tok[0] not in net_index:  # place_io asserts that a weight names a net
            raise CppAssert(f"PlaceDB.cpp: set_bookshelf_net_weight: Assertion `found != "
                            f"m_mNetName2Index.end()' failed: failed to find net {tok[0]}")
        weights[net_index[tok[0]]] = _num(tok[1], path, ln)
    return weights


def read_pl(path, index, n):
    x, y = np.zeros(n), np.zeros(n)
    orient = ["N"] * n
    fixed = np.zeros(n, bool)
    tags = [""] * n
    for ln, line in _lines(path):
        tok = line.split()
        if tok[0] == "UCLA":
            continue
        if tok[0] not in index:  # place_io: warned and skipped
            _warn(f"component not found from .pl file: {tok[0]}")
            continue
        i = index[tok[0]]
        x[i] = _num(tok[1], path, ln)
        y[i] = _num(tok[2], path, ln)
        if len(tok) >= 5 and tok[3] == ":":
            orient[i] = tok[4]
        fixed[i] = tok[-1] in ("/FIXED", "/FIXED_NI")
        tags[i] = tok[-1] if fixed[i] else ""
    return x, y, orient, fixed, tags


def read_scl(path):
    rows, cur = [], {}
    for ln, line in _lines(path):
        tok = line.replace(":", " : ").split()
        key = tok[0].lower()
        if key == "corerow":
            cur = {}
        elif key == "coordinate":
            cur["y"] = _num(tok[2], path, ln)
        elif key == "height":
            cur["h"] = _num(tok[2], path, ln)
        elif key == "sitespacing":
            cur["s"] = _num(tok[2], path, ln)
        elif key == "subroworigin":
            cur["x0"] = _num(tok[2], path, ln)
            cur["n"] = int(tok[5])
        elif key == "end":
            rows.append(cur)
    if not rows:
        raise ParseError(f"{path}: no rows")
    return rows


# PyPlaceDB::convertOrient: a fixed node in orientation O is turned to N (rotation, then a flip about the
# Y axis); written here on centre-relative pin offsets. Rotated ones (E, W, FE, FW) swap width and height.
_TURN = {
    "S": lambda dx, dy: (-dx, -dy), "E": lambda dx, dy: (dy, -dx), "W": lambda dx, dy: (-dy, dx),
    "FN": lambda dx, dy: (-dx, dy), "FS": lambda dx, dy: (dx, -dy), "FE": lambda dx, dy: (-dy, -dx),
    "FW": lambda dx, dy: (dy, dx),
}


def convert_orient(w, h, pin_node, dx, dy, orient, fixed):
    """Footprints and pin offsets of the fixed nodes turned to N (movable nodes' orientations are ignored)."""
    w, h, dx, dy = w.copy(), h.copy(), dx.copy(), dy.copy()
    orient = np.asarray(orient, dtype=object)
    for name, turn in _TURN.items():
        nodes = fixed & (orient == name)
        if not nodes.any():
            continue
        pins = nodes[pin_node]
        dx[pins], dy[pins] = turn(dx[pins], dy[pins])
        if name in ("E", "W", "FE", "FW"):
            w[nodes], h[nodes] = h[nodes], w[nodes]
    return w, h, dx, dy


def read_design(aux):
    f = read_aux(aux)
    names, w, h, term = read_nodes(f["nodes"])
    index = {nm: i for i, nm in enumerate(names)}
    net_names, starts, pin_node, dx, dy = read_nets(f["nets"], index)
    weights = np.ones(len(net_names))
    if "wts" in f and os.path.exists(f["wts"]):
        for k, v in read_wts(f["wts"], {nm: i for i, nm in enumerate(net_names)}, index).items():
            weights[k] = v
    x, y, orient, fixed, tags = read_pl(f["pl"], index, len(names))
    w, h, dx, dy = convert_orient(w, h, pin_node, dx, dy, orient, fixed | term)
    rows = read_scl(f["scl"])
    return {
        "names": names, "w": w, "h": h, "terminal": term, "x": x, "y": y, "orient": orient, "fixed": fixed,
        "fixed_tag": tags,
        "net_start": starts, "pin_node": pin_node, "dx": dx, "dy": dy, "net_weight": weights, "rows": rows,
    }
