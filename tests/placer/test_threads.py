"""The placer's threads: the same placement at every thread count, and the count set in one place."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

from flow.errors import FlowError
from flow.generate import generate_design
from flow.placer import PlacerParams, place
from flow.placer.threads import configured_threads, current_threads, placer_threads, resolve_threads

# a pool larger than most CI machines' cores: the kernels must not depend on how many threads run
POOL = 3


def _generated(tmp_path: Path, cells: int = 2500) -> Path:
    from flow.generate import write_generated

    d, ref = generate_design(cells=cells, macros=6, pads=24, seed=11, name="thr")
    return Path(write_generated(tmp_path / "thr", d, ref))


def _flow_place(aux: Path, out: Path, threads: int, *extra: str) -> dict:
    env = dict(os.environ, NUMBA_NUM_THREADS=str(POOL))
    cmd = [sys.executable, "-c", "from flow.cli import main; main()", "place", str(aux), "--out", str(out),
           "--quiet", "--json", "--threads", str(threads), "--param", "kernels=numba", "--param", "dp_rounds=3",
           *extra]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout)


@pytest.mark.parametrize(("mixed", "order"), [(False, "design"), (True, "design"), (False, "netlist")],
                         ids=["fixed-macros", "mixed-size", "fixed-macros-netlist-order"])
def test_flow_place_is_the_same_at_every_thread_count(tmp_path, mixed, order):
    """`flow place --threads 1`, `--threads 2` and `--threads 3` (numba's pool at 3 whatever the cores) write the
    same .pl, byte for byte: global placement's wirelength (at 2 threads its x|y halves kernel) and density
    kernels and detailed placement's cost kernels all run on the threads here (kernels=numba), in the
    design's numbering and in the netlist's (node_order, the large designs' default)."""
    aux = _generated(tmp_path)
    extra = ("--mixed",) if mixed else ("--fixed-macros", str(aux.with_name("thr.ref.pl")))
    extra += ("--param", f"node_order={order}")
    texts, infos = [], []
    for n in (1, 2, POOL):
        out = tmp_path / f"t{n}.pl"
        infos.append(_flow_place(aux, out, n, *extra))
        texts.append(out.read_text())
    assert [i["threads"] for i in infos] == [1, 2, POOL]
    assert infos[0]["legal"] and infos[0]["hpwl"] == infos[1]["hpwl"] == infos[2]["hpwl"]
    assert texts[0] == texts[1] == texts[2]


def test_wirelength_kernels_give_the_same_bits_at_every_thread_count():
    """The WA operator's three numba paths (one pass at 1 thread, the x|y halves at 2, the chunked kernel
    above) return the same value, HPWL and gradient, bit for bit, on a generated design's netlist."""
    import torch

    from flow.placer.netlist import build_netlist
    from flow.placer.ops.wirelength import FlatNets, wirelength_grad

    d, _ = generate_design(cells=3000, macros=6, pads=24, seed=13)
    movable = (d.cell_mask | d.macro_mask) & d.movable
    nl = build_netlist(d, d.placement, movable, ignore_degree=100, device=torch.device("cpu"), dtype=torch.float32)
    fn = FlatNets(nl, "numba")
    assert fn.backend == "numba" and fn.np_work.halves  # the flat x|y problem splits into its halves
    gen = torch.Generator().manual_seed(0)
    cx = torch.rand(nl.n_mov, generator=gen, dtype=torch.float32) * float(d.core[2])
    cy = torch.rand(nl.n_mov, generator=gen, dtype=torch.float32) * float(d.core[3])
    results = []
    for n in range(1, numba.config.NUMBA_NUM_THREADS + 1):
        with placer_threads(n):
            results.append(wirelength_grad(fn, cx, cy, 5.0))
    assert len(results) >= 2, "numba's pool has one thread here: nothing to compare"
    for val, gx, gy, hp in results[1:]:
        assert float(val) == float(results[0][0]) and hp == results[0][3]
        assert torch.equal(gx, results[0][1]) and torch.equal(gy, results[0][2])


def test_placer_threads_sets_numba_and_keeps_torch_on_one():
    import torch

    before = numba.get_num_threads(), torch.get_num_threads()
    n = min(2, numba.config.NUMBA_NUM_THREADS)
    with placer_threads(n) as got:
        assert got == n == current_threads() == configured_threads()
        assert torch.get_num_threads() == 1
    assert (numba.get_num_threads(), torch.get_num_threads()) == before


def test_resolve_threads(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert resolve_threads(0) == resolve_threads(None) == 3 and resolve_threads(5) == 5
    monkeypatch.delenv("OMP_NUM_THREADS")
    assert resolve_threads(0) >= 1
    with pytest.raises(FlowError, match="--threads"):
        resolve_threads(-1)


def test_in_process_kernels_agree_across_threads(tmp_path):
    """The same generated design placed in this process on 1 thread and on numba's whole pool."""
    d, ref = generate_design(cells=2500, macros=6, pads=24, seed=12)
    p = d.placement.copy()
    p.fixed_flag[d.macro_mask] = True
    p.x[d.macro_mask], p.y[d.macro_mask] = ref.x[d.macro_mask], ref.y[d.macro_mask]
    params = PlacerParams(kernels="numba", dp_rounds=2, max_iterations=300)
    runs = []
    for n in (1, numba.config.NUMBA_NUM_THREADS):
        with placer_threads(n):
            runs.append(place(d, p, seed=0, device="cpu", params=params, progress=False))
    assert runs[0].hpwl == runs[1].hpwl
    np.testing.assert_array_equal(runs[0].placement.x, runs[1].placement.x)
    np.testing.assert_array_equal(runs[0].placement.y, runs[1].placement.y)


def test_density_solve_gives_the_same_bits_at_every_thread_count():
    """The density's FFT passes share their lines among the placer's count of pocketfft threads (scipy.fft's
    workers): at 512 x 512 bins the fields and the potential are the same bits on 1, 2 and 3 threads."""
    import torch

    from flow.placer.ops.density import ElectroDensity

    dens = ElectroDensity((0.0, 0.0, 512.0, 512.0), 512, 512, 1.0, np.zeros((0, 4)), torch.device("cpu"),
                          torch.float32)
    rho = torch.rand(512, 512, generator=torch.Generator().manual_seed(5))
    runs = []
    for n in (1, 2, POOL):
        with placer_threads(n) as got:
            assert got == min(n, numba.config.NUMBA_NUM_THREADS) and torch.get_num_threads() == 1
            runs.append(dens.solve(rho, potential=True))
    for res in runs[1:]:
        assert all(torch.equal(a, b) for a, b in zip(res, runs[0], strict=True))
