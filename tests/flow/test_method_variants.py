"""Method variants (`METHOD@TAG`: the method with other options, in its own folder) and the stage manifests'
CPU seconds, threads and load."""

from __future__ import annotations

import json

import pytest

from flow.errors import FlowError
from flow.methods.registry import get_method, method_slug, register, split_variant
from flow.stages.dispatch import run_tasks
from flow.stages.runner import RunConfig, resolve, seed_dir


def test_split_variant():
    assert split_variant("macrodiff-paper@overlap") == ("macrodiff-paper", "overlap")
    assert split_variant("macrodiff") == ("macrodiff", None)
    assert split_variant("pl:/a/b@c.pl") == ("pl:/a/b@c.pl", None)  # a path is never split
    for bad in ("@x", "macrodiff@", "macrodiff@a/b"):
        with pytest.raises(FlowError):
            split_variant(bad)
    assert get_method("initial@twin").name == "initial"
    assert method_slug("initial@twin") == "initial@twin"
    with pytest.raises(FlowError):
        register("mine@x", lambda: get_method("initial"))


def test_variant_runs_in_its_own_folder_with_its_options(gen_aux, trivial_placer, tmp_path):
    runs = tmp_path / "runs"
    plain = resolve(RunConfig(method="initial", placer=trivial_placer, device="cpu", out=runs, plots=False))
    twin = resolve(RunConfig(method="initial@twin", placer=trivial_placer, device="cpu", out=runs, plots=False,
                             options={"note": "twin"}))
    res = run_tasks([(str(gen_aux), plain, 0), (str(gen_aux), twin, 0)])
    assert [r.status for r in res] == ["ok", "ok"]
    folders = {r.method: r.folder for r in res}
    assert folders["initial@twin"] == seed_dir(runs, "tiny", "initial@twin", 0) != folders["initial"]
    sample = json.loads((folders["initial@twin"] / "01-sample.manifest.json").read_text())
    assert sample["params"]["options"] == {"note": "twin"}
    assert json.loads((folders["initial"] / "01-sample.manifest.json").read_text())["params"]["options"] == {}
    metrics = json.loads((folders["initial@twin"] / "metrics.json").read_text())
    assert metrics["method"] == "initial@twin" and metrics["status"] == "ok"
    for f in folders["initial"].glob("0*.manifest.json"):
        man = json.loads(f.read_text())
        assert man["cpu_seconds"] >= 0 and len(man["load_avg"]) == 3, f.name
