"""Hostile inputs (issue rows): a design name that is a path, an --out that cannot be written, a scheduler
file that does not exist, a negative seed, out-of-range placer parameters. Each a one-line error naming
what is wrong, before any work, nothing written outside --out."""

from __future__ import annotations

import os
import shutil

import pytest
from click.testing import CliRunner

from flow.cli import cli
from flow.errors import FlowError
from flow.placer.params import PlacerParams


def _invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=True)


def _dotdot_design(gen_aux, where):
    """The generated design under the name `..` (its .aux is `...aux`)."""
    where.mkdir()
    text = []
    for line in gen_aux.read_text().splitlines():
        if ":" in line:
            head, files = line.split(":", 1)
            names = []
            for f in files.split():
                ext = f[len(gen_aux.stem):]
                shutil.copy(gen_aux.parent / f, where / f"..{ext}")
                names.append(f"..{ext}")
            line = f"{head}: {' '.join(names)}"
        text.append(line)
    (where / "...aux").write_text("\n".join(text) + "\n")
    return where / "...aux"


def test_a_design_name_is_never_a_path(gen_aux, tmp_path):
    aux = _dotdot_design(gen_aux, tmp_path / "d")
    out = tmp_path / "box" / "runs"
    r = _invoke("run", aux, "--method", "random", "--out", out, "--no-plots", "--placer", "builtin")
    assert isinstance(r.exception, FlowError) and "design name '..'" in str(r.exception)
    assert not (tmp_path / "box" / "random").exists()  # nothing beside --out


def test_a_method_name_is_never_a_path(gen_aux, tmp_path):
    r = _invoke("run", gen_aux, "--method", "random@../../x", "--out", tmp_path / "runs", "--no-plots")
    assert isinstance(r.exception, FlowError) and "random@../../x" in str(r.exception)
    from flow.stages.runner import seed_dir

    with pytest.raises(FlowError, match="method name"):
        seed_dir(tmp_path, "d", "..", 0)


def test_out_that_cannot_be_written(gen_aux, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    r = _invoke("run", gen_aux, "--method", "random", "--out", blocker / "runs", "--no-plots")
    assert isinstance(r.exception, FlowError) and "cannot write there" in str(r.exception)
    assert str(blocker / "runs") in str(r.exception)
    if os.geteuid() != 0:  # root writes anyway
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        r = _invoke("run", gen_aux, "--method", "random", "--out", ro, "--no-plots")
        assert isinstance(r.exception, FlowError) and "cannot write there" in str(r.exception)


def test_missing_scheduler_file_fails_at_once(gen_aux, tmp_path):
    r = _invoke("run", gen_aux, "--method", "random", "--out", tmp_path / "runs", "--no-plots",
                "--scheduler", tmp_path / "nope.json")
    assert isinstance(r.exception, FlowError) and "no such scheduler file" in str(r.exception)


def test_negative_seed_base_is_refused(gen_aux, tmp_path):
    r = _invoke("run", gen_aux, "--method", "random", "--out", tmp_path / "runs", "--seed-base", "-1")
    assert r.exit_code == 2 and "--seed-base" in r.output
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("key,value", [("max_iterations", -5), ("target_density", 0), ("stop_overflow", 2.0),
                                       ("dp_rounds", -1), ("gamma", 0), ("lg_order", "diagonal"),
                                       ("detailed", "yes"), ("bins_x", 1.5e9)])
def test_every_placer_parameter_is_range_checked(key, value):
    with pytest.raises(FlowError, match=f"placer parameter {key}"):
        PlacerParams.from_dict({key: value})


def test_out_of_range_placer_params_fail_the_command(gen_aux, tmp_path):
    r = _invoke("run", gen_aux, "--method", "random", "--out", tmp_path / "runs", "--no-plots",
                "--placer", "builtin", "--placer-params", '{"max_iterations": -5}')
    assert isinstance(r.exception, FlowError) and "max_iterations = -5" in str(r.exception)


def test_a_movable_node_of_zero_width_is_a_read_error(gen_aux, tmp_path):
    from flow.bookshelf import read_design

    case = tmp_path / "zero"
    shutil.copytree(gen_aux.parent, case)
    nodes = case / gen_aux.with_suffix(".nodes").name
    lines = nodes.read_text().splitlines()
    d = read_design(gen_aux)
    name = str(d.node_names[(d.macro_mask & d.movable)][0])
    k = next(i for i, ln in enumerate(lines) if ln.split()[:1] == [name])
    parts = lines[k].split()
    lines[k] = "\t".join([parts[0], "0", *parts[2:]])
    nodes.write_text("\n".join(lines) + "\n")
    with pytest.raises(FlowError, match=rf"{nodes.name}:{k + 1}: node {name} is movable .* zero width"):
        read_design(case / gen_aux.name)
    r = _invoke("run", case / gen_aux.name, "--method", "random", "--out", tmp_path / "runs", "--no-plots")
    assert isinstance(r.exception, FlowError) and f"node {name}" in str(r.exception)


def test_pl_coordinates_beyond_any_core_are_an_error(gen_aux, tmp_path):
    from flow.bookshelf import read_design
    from flow.methods.from_pl import import_pl

    d = read_design(gen_aux)
    name = str(d.node_names[(d.macro_mask & d.movable)][0])
    bad = tmp_path / "far.pl"
    bad.write_text(f"UCLA pl 1.0\n\n{name} -1e308 1e308 : N\n")
    with pytest.raises(FlowError, match=rf"far.pl:3: node {name} .* core spans"):
        import_pl(bad, d)
    r = _invoke("run", gen_aux, "--method", f"pl:{bad}", "--out", tmp_path / "runs", "--no-plots",
                "--placer", "builtin")
    assert r.exception is not None  # the seed fails with the reason (no metrics.json with Infinity)
    met = tmp_path / "runs" / "tiny" / "pl-far" / "seed0" / "metrics.json"
    import json

    m = json.loads(met.read_text())  # strict JSON
    assert m["status"] == "failed" and "core spans" in m["reason"]
    with pytest.raises(FlowError, match="a folder, not a placement file"):
        import_pl(tmp_path, d)


def test_a_second_writer_of_a_seed_folder_is_refused(gen_aux, tmp_path):
    """Two runs of the same seed folder at once: the second touches nothing and names the holder."""
    from flow.stages.dispatch import run_tasks
    from flow.stages.runner import RunConfig, resolve, seed_dir, seed_lock

    cfg = resolve(RunConfig(method="random", seeds=1, placer="builtin", device="cpu", out=tmp_path / "runs",
                            plots=False,
                            placer_params={"max_iterations": 30, "detailed": False, "gp_fail_overflow": 1.0}))
    folder = seed_dir(cfg.out, "tiny", "random", 0)
    with seed_lock(folder) as holder:
        assert holder is None
        (busy,) = run_tasks([(str(gen_aux), cfg, 0)])
        assert busy.status == "busy" and f"pid {os.getpid()}" in busy.reason
        assert sorted(p.name for p in folder.iterdir()) == [".lock"]  # no run.log, no metrics.json
    (done,) = run_tasks([(str(gen_aux), cfg, 0)])
    assert done.status == "ok"
    r = _invoke("run", gen_aux, "--method", "random", "--out", tmp_path / "runs", "--no-plots", "--placer",
                "builtin", "--placer-params", '{"max_iterations": 30, "detailed": false, "gp_fail_overflow": 1.0}')
    assert r.exit_code == 0, r.output


def test_builtin_placement_stopped_early_on_purpose_fails_the_seed(gen_aux, tmp_path):
    """A built-in global placement cut at 15 iterations ends far above its stop overflow: retried, then
    the seed fails with the reason; metrics.json says why. Converged runs record gp_converged."""
    import json

    from flow.stages.dispatch import run_tasks
    from flow.stages.runner import RunConfig, resolve

    cfg = resolve(RunConfig(method="random", seeds=1, placer="builtin", device="cpu", out=tmp_path / "runs",
                            plots=False, placer_params={"max_iterations": 15, "min_iterations": 5,
                                                        "detailed": False}))
    (out,) = run_tasks([(str(gen_aux), cfg, 0)])
    assert out.status == "failed" and "far above its stop overflow" in out.reason and "retry from seed" in out.reason
    m = json.loads((out.folder / "metrics.json").read_text())
    assert m["status"] == "failed" and m["stage"] == "place"
    good = resolve(RunConfig(method="random", seeds=1, placer="builtin", device="cpu", out=tmp_path / "ok",
                             plots=False, placer_params={"detailed": False}))
    (ok,) = run_tasks([(str(gen_aux), good, 0)])
    assert ok.status == "ok" and ok.metrics["gp_converged"] is True and ok.metrics["gp_overflow"] <= 0.14


def test_partial_ispd2005_names_what_to_do(tmp_path):
    """The shared ISPD2005 copies have no .nets: the error says `flow fetch ispd2005` or the ICCAD04 designs."""
    from tests.conftest import bench_aux

    aux = bench_aux("ispd2005-partial/adaptec1/adaptec1.aux")
    r = _invoke("run", aux, "--method", "initial", "--out", tmp_path / "runs", "--no-plots")
    assert isinstance(r.exception, FlowError)
    assert ".nets file it names is missing" in str(r.exception) and "flow fetch ispd2005" in str(r.exception)
    assert "--designs ibm01" in str(r.exception)
