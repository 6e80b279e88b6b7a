"""Fixtures for the flow tests: a small generated design and an internal trivial cell placer.

The trivial placer puts every std cell at the generator's hidden legal reference position: with the
reference macro positions (method `pl:<ref.pl>`) the result is legal, so the runner's machinery is
tested end to end without the (slow) real placer.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from flow.bookshelf import read_design, read_placement
from flow.generate import generate_design, write_generated
from flow.stages.placers import register_placer


@pytest.fixture(scope="session")
def gen_aux(tmp_path_factory) -> Path:
    d, ref = generate_design(cells=1500, macros=8, pads=30, seed=3, name="tiny")
    return write_generated(tmp_path_factory.mktemp("gen"), d, ref)


@pytest.fixture(scope="session")
def gen_design(gen_aux):
    return read_design(gen_aux)


@pytest.fixture(scope="session")
def ref_pl(gen_aux) -> Path:
    return gen_aux.parent / "tiny.ref.pl"


@pytest.fixture(scope="session")
def trivial_placer(gen_design, ref_pl) -> str:
    ref = read_placement(ref_pl, gen_design)
    calls = {"n": 0}

    def place(design, placement, *, mixed, seed, device, work_dir, placer_params, timeout):
        from flow.errors import PlacementError

        if placer_params.get("fail_seed") == seed:
            raise PlacementError(f"trivial placer told to fail seed {seed}")
        calls["n"] += 1
        out = placement.copy()
        c = design.cell_mask
        out.x[c], out.y[c] = ref.x[c] + placer_params.get("jitter", 0.0), ref.y[c]
        return out, {"rule": "cells at the generator's reference", **placer_params}, {"calls": calls["n"]}

    register_placer("trivial", place)
    return "trivial"
