"""The seed grid on Dask distributed: a LocalCluster of 2 workers gives the `--jobs 1` table; a worker
killed mid-grid loses nothing; a worker that cannot see a design says so. Real designs (generated), real
methods (initial, random) and the built-in placer."""

from __future__ import annotations

import importlib
import json
import os
import signal
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

pytest.importorskip("distributed")


from flow.bookshelf import read_design  # noqa: E402
from flow.cli import cli  # noqa: E402
from flow.errors import FlowError  # noqa: E402
from flow.generate import generate_design, write_generated  # noqa: E402
from flow.stages.dispatch import run_tasks
from flow.stages.grid import grid_client, preflight  # noqa: E402
from flow.stages.grid_worker import seed_task  # noqa: E402
from flow.stages.runner import RunConfig, resolve, seed_dir  # noqa: E402
from flow.tables import run_missing  # noqa: E402

FAST = '{"max_iterations": 40, "min_iterations": 10, "detailed": false, "gp_fail_overflow": 1.0}'
STAGES = ["01-sample", "02-legalize", "03-place", "04-finalize", "05-evaluate"]


@pytest.fixture(scope="module")
def small_aux(tmp_path_factory) -> Path:
    d, ref = generate_design(cells=300, macros=6, pads=20, seed=3, name="gridsmall")
    return write_generated(tmp_path_factory.mktemp("gridsmall"), d, ref)


@pytest.fixture(scope="module")
def client():
    """The LocalCluster `--jobs 2` starts (flow's own grid_client), shared by the tests through its address."""
    with grid_client(2) as c:
        c.run(importlib.import_module, "torch")  # each worker imports torch once, here
        yield c


def _table(aux: Path, runs: Path, out: Path, *grid: str) -> tuple[pd.DataFrame, pd.DataFrame, str]:
    res = CliRunner().invoke(cli, ["table", "--designs", str(aux), "--methods", "initial,random", "--seeds", "2",
                                    "--placer", "builtin", "--placer-params", FAST, "--no-plots", "--device", "cpu",
                                    "--runs", str(runs), "--out", str(out), *grid])
    assert res.exit_code == 0, res.output
    return pd.read_csv(out), pd.read_csv(out.with_suffix(".seeds.csv")), res.output


def test_local_cluster_table_equals_jobs1(client, small_aux, tmp_path):
    one, one_seeds, _ = _table(small_aux, tmp_path / "r1", tmp_path / "t1.csv", "--jobs", "1")
    two, two_seeds, out = _table(small_aux, tmp_path / "r2", tmp_path / "t2.csv", "--scheduler",
                                 client.scheduler.address)
    env = client.run(lambda: (os.environ.get("OMP_NUM_THREADS"), "MALLOC_TRIM_THRESHOLD_" in os.environ))
    assert list(env.values()) == [("1", False)] * 2  # one thread; glibc's own malloc trimming (grid.NO_TRIM)
    assert "Dask dashboard: http" in out and "done 4, running 0, failed 0" in out
    timing = [c for c in one.columns if c.startswith("time_") or c.startswith("total_seconds")]
    assert len(one) == 2 and (one["n"] == 2).all() and one["legal_all"].all()
    pd.testing.assert_frame_equal(one.drop(columns=timing), two.drop(columns=timing))
    cols = ["design", "method", "seed", "status", "hpwl", "hpwl_weighted", "macro_hpwl", "legal", "placer"]
    pd.testing.assert_frame_equal(one_seeds[cols], two_seeds[cols])


def test_in_process_seeds_run_on_one_torch_thread(gen_aux, ref_pl, tmp_path):
    """As on a worker, so that a seed's numbers do not depend on --jobs (torch's reductions do on threads)."""
    import torch

    from flow.bookshelf import read_placement
    from flow.stages.placers import register_placer

    ref, seen = None, []

    def place(design, placement, *, mixed, seed, device, work_dir, placer_params, timeout):
        seen.append(torch.get_num_threads())
        out = placement.copy()
        out.x[design.cell_mask], out.y[design.cell_mask] = ref.x[design.cell_mask], ref.y[design.cell_mask]
        return out, {}, {}

    register_placer("threads-probe", place)
    cfg = resolve(RunConfig(method=f"pl:{ref_pl}", seeds=2, placer="threads-probe", device="cpu",
                            out=tmp_path, plots=False))
    ref = read_placement(ref_pl, read_design(gen_aux))
    torch.set_num_threads(2)
    res = run_tasks([(str(gen_aux), cfg, s) for s in cfg.seed_list()])
    assert [r.status for r in res] == ["ok", "ok"] and seen == [1, 1] and torch.get_num_threads() == 2


def test_worker_that_cannot_see_a_design_says_so(client, small_aux, tmp_path):
    missing = tmp_path / "elsewhere" / "gridsmall.aux"
    with pytest.raises(FlowError) as err:
        preflight(client, [str(small_aux), str(missing)], [str(tmp_path)])
    msg = str(err.value)
    assert str(missing) in msg and "worker tcp://" in msg and "shared filesystem" in msg
    assert str(small_aux) not in msg and msg.count("cannot see") == 2  # each of the 2 workers, that path
    cfg = resolve(RunConfig(method="initial", placer="builtin", device="cpu", out=tmp_path, plots=False))
    r = client.submit(seed_task, str(missing), cfg, 0, [str(missing)], pure=False).result()
    assert r.status == "failed" and str(missing) in r.reason and "worker tcp://" in r.reason


def _kill_one_mid_place(client, runs: Path, seeds: list[tuple[str, int]]) -> tuple[str, int]:
    """Wait until a seed has finished legalize but not place, then SIGKILL the worker running it."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        for method, s in seeds:
            folder = seed_dir(runs, "gridsmall", method, s)
            if (folder / "02-legalize.manifest.json").exists() and not (folder / "03-place.manifest.json").exists():
                tag = f"gridsmall/{method}/seed{s}-"
                for worker, keys in client.processing().items():
                    if any(tag in str(k) for k in keys):
                        pid = client.run(os.getpid, workers=[worker])[worker]
                        os.kill(pid, signal.SIGKILL)
                        return method, s
        time.sleep(0.02)
    raise AssertionError("no seed was caught inside its place stage")


def test_killed_worker_loses_nothing(client, small_aux, tmp_path):
    runs = tmp_path / "runs"
    cfg = resolve(RunConfig(method="random", seeds=3, placer="builtin", device="cpu", out=runs, plots=False))
    tasks = [(str(small_aux), cfg, s) for s in cfg.seed_list()]  # the built-in placer's defaults: ~1 s a seed
    got: dict = {}
    grid = threading.Thread(target=lambda: got.update(r=run_tasks(tasks, scheduler=client.scheduler.address)))
    grid.start()
    method, seed = _kill_one_mid_place(client, runs, [("random", s) for s in cfg.seed_list()])
    grid.join(timeout=120)
    assert not grid.is_alive()
    res = got["r"]
    assert sorted((r.method, r.seed) for r in res) == [("random", 0), ("random", 1), ("random", 2)]
    assert all(r.status == "ok" for r in res), [r.reason for r in res]
    assert not list(runs.rglob("*.tmp"))
    for r in res:
        m = json.loads((r.folder / "metrics.json").read_text())
        assert m["status"] == "ok" and m["legal"] is True and m["seed"] == r.seed
        for st in STAGES:
            man = json.loads((r.folder / f"{st}.manifest.json").read_text())
            assert man["status"] == "done"
    # the killed seed ran again and resumed after its last finished stage
    log = (seed_dir(runs, "gridsmall", method, seed) / "run.log").read_text()
    second = log.split("=== ")[2]
    assert log.count("=== ") == 2 and "sample: skipped" in second and "legalize: skipped" in second
    assert "place: running" in second
    # a rerun of the grid finds every seed finished
    assert run_missing([str(small_aux)], ["random"], cfg, jobs=2, progress=False) == []
