"""Files the flow reads back, corrupted: metrics.json (truncated, `[1,2,3]`, `"hpwl": "abc"`), a garbage
table.csv, and random corruptions (truncation, byte flips, wrong JSON types) of every reader. Each gives a
clear error or a correct result, never a traceback, and nothing is written outside the run folder."""

from __future__ import annotations

import json
import random
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from flow.cli import cli
from flow.errors import FlowError
from flow.stages.dispatch import run_tasks
from flow.stages.manifest import read_metrics
from flow.stages.runner import RunConfig, resolve

FAST = {"max_iterations": 30, "min_iterations": 10, "detailed": False, "gp_fail_overflow": 1.0}


@pytest.fixture(scope="module")
def runs(gen_aux, tmp_path_factory) -> Path:
    """A runs folder with two finished seeds of `random` (built-in placer, few iterations)."""
    out = tmp_path_factory.mktemp("corrupt") / "runs"
    cfg = resolve(RunConfig(method="random", seeds=2, placer="builtin", device="cpu", out=out, plots=False,
                            placer_params=FAST))
    assert all(r.status == "ok" for r in run_tasks([(str(gen_aux), cfg, s) for s in (0, 1)]))
    return out


def _copy(runs: Path, tmp_path: Path) -> tuple[Path, Path]:
    dst = tmp_path / "runs"
    shutil.copytree(runs, dst)
    return dst, dst / "tiny" / "random" / "seed1" / "metrics.json"


BAD_METRICS = {
    "truncated": lambda t: t[: len(t) // 2],
    "a list": lambda t: "[1,2,3]",
    "hpwl a string": lambda t: json.dumps({**json.loads(t), "hpwl": "abc"}),
    "legal a number": lambda t: json.dumps({**json.loads(t), "legal": 1}),
    "status missing": lambda t: json.dumps({k: v for k, v in json.loads(t).items() if k != "status"}),
    "versions a list": lambda t: json.dumps({**json.loads(t), "versions": [1]}),
}


@pytest.mark.parametrize("kind", sorted(BAD_METRICS))
def test_report_and_table_count_a_corrupt_metrics_json(runs, tmp_path, kind):
    dst, met = _copy(runs, tmp_path)
    met.write_text(BAD_METRICS[kind](met.read_text()))
    got = read_metrics(met)
    assert got["status"] == "corrupt" and str(met) in got["reason"]
    r = CliRunner().invoke(cli, ["report", str(dst), "--out", str(tmp_path / "rep.html")], catch_exceptions=True)
    assert r.exit_code == 0 and r.exception is None, r.output
    html = (tmp_path / "rep.html").read_text()
    assert "corrupt metrics.json" in html
    from flow.tables import table_of_runs

    summary, per_seed, _ = table_of_runs(dst, ["tiny"], ["random"], [0, 1], tmp_path / "t.csv", [])
    row = summary.iloc[0]
    assert row["n"] == 1 and row["corrupt"] == 1


def test_report_on_a_garbage_table_csv(runs, tmp_path):
    dst, _ = _copy(runs, tmp_path)
    table = tmp_path / "table.csv"
    for text in ("\x00\x01garbage,,\n1,2\n", "a,b\n1,2\n", ""):
        table.write_text(text)
        r = CliRunner().invoke(cli, ["report", str(table), "--runs", str(dst), "--out", str(tmp_path / "r.html")])
        assert isinstance(r.exception, FlowError), (text, r.output, r.exception)
        assert "is not a table written by flow table" in str(r.exception)


def _flips(data: bytes, rng: random.Random, n: int) -> bytes:
    b = bytearray(data)
    for _ in range(n):
        i = rng.randrange(len(b))
        b[i] = rng.choice(b"0123456789 \n\t:-.eE+x\x00\xff")
    return bytes(b)


def _corruptions(data: bytes, rng: random.Random, k: int):
    for _ in range(k):
        kind = rng.choice(("truncate", "flip", "flip"))
        yield data[: rng.randrange(len(data))] if kind == "truncate" else _flips(data, rng, rng.randint(1, 20))


def _clear_or_correct(fn) -> None:
    try:
        fn()
    except FlowError:
        pass  # a clear error: fine


def test_random_corruptions_of_bookshelf_files(gen_aux, tmp_path):
    from flow.bookshelf import read_design, read_placement

    rng = random.Random(0)
    good = read_design(gen_aux)
    for ext in ("nodes", "nets", "pl", "scl", "aux"):
        src = gen_aux.with_suffix(f".{ext}")
        for i, data in enumerate(_corruptions(src.read_bytes(), rng, 8)):
            case = tmp_path / f"{ext}{i}"
            shutil.copytree(gen_aux.parent, case)
            case.joinpath(src.name).write_bytes(data)
            _clear_or_correct(lambda case=case: read_design(case / gen_aux.name))
            if ext == "pl":
                _clear_or_correct(lambda case=case, name=src.name: read_placement(case / name, good))
            assert {p.name for p in case.iterdir()} <= {p.name for p in gen_aux.parent.iterdir()}


def test_random_corruptions_of_metrics_manifests_and_checkpoints(runs, gen_aux, tmp_path):
    from macrodiff.checkpoint import load_checkpoint
    from macrodiff.method import DEFAULT_CKPT

    rng = random.Random(1)
    dst, met = _copy(runs, tmp_path)
    man = met.parent / "03-place.manifest.json"
    texts = {met: met.read_bytes(), man: man.read_bytes()}
    for path, data in texts.items():
        for bad in _corruptions(data, rng, 10):
            path.write_bytes(bad)
            got = read_metrics(met)
            assert got["status"] in ("ok", "corrupt")
        path.write_bytes(data)
        obj = json.loads(data)
        for key in list(obj)[:12]:  # wrong JSON types, one field at a time
            path.write_text(json.dumps({**obj, key: rng.choice([[1], "x", {"a": 1}, None, 1e308, True])}))
            assert read_metrics(met)["status"] in ("ok", "corrupt", "failed")
        path.write_bytes(data)
    # a rerun over the corrupted seed folder reruns what it cannot trust, and ends ok
    cfg = resolve(RunConfig(method="random", seeds=2, placer="builtin", device="cpu", out=dst, plots=False,
                            placer_params=FAST))
    met.write_text("[1,2,3]")
    man.write_text("{\"stage\": [")
    (out,) = run_tasks([(str(gen_aux), cfg, 1)])
    assert out.status == "ok" and read_metrics(met)["status"] == "ok"
    ck = DEFAULT_CKPT.read_bytes()
    for i, bad in enumerate(_corruptions(ck, rng, 6)):
        f = tmp_path / f"ck{i}.pt"
        f.write_bytes(bad)
        _clear_or_correct(lambda f=f: load_checkpoint(f))
