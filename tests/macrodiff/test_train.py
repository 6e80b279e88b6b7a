"""Training: one step lowers the loss on a fixed batch; dataset build + train CLI + resumable checkpoint."""

from __future__ import annotations

import torch
from click.testing import CliRunner

from flow.generate import generate_design, write_generated
from macrodiff.checkpoint import load_checkpoint
from macrodiff.cli import main
from macrodiff.graph import build_graph, collate
from macrodiff.model import MacroDiffModel
from macrodiff.scheduler import DDIMScheduler


def test_one_step_lowers_loss(small_design, other_design, tiny_config):
    torch.manual_seed(0)
    model = MacroDiffModel(tiny_config)
    sched = DDIMScheduler()
    batch = collate([build_graph(small_design), build_graph(other_design)])
    mov = batch["cell"].movable
    x0 = batch["cell"].pos[mov]
    gb = batch["cell"].batch[mov]
    t = torch.tensor([20, 120])
    noise = torch.randn(x0.shape)
    x_t = sched.add_noise(x0, noise, t[gb])
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)

    def loss() -> torch.Tensor:
        return torch.nn.functional.mse_loss(model(batch, x_t, t), noise)

    before = loss()
    opt.zero_grad()
    before.backward()
    opt.step()
    with torch.no_grad():
        after = loss()
    assert after < before


def test_dataset_train_cli_and_resume(tmp_path):
    d, ref = generate_design(cells=300, macros=6, pads=12, seed=4, name="mdcli")
    aux = write_generated(tmp_path / "design", d, ref)
    runner = CliRunner()
    data = tmp_path / "data"
    r = runner.invoke(main, ["dataset", "build", "--designs", str(aux), "--variants", "2", "--out", str(data),
                             "--reference", "pl"])
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in (data / "mdcli").glob("*.pt")) == ["v0000.pt", "v0001.pt"]
    r = runner.invoke(main, ["dataset", "build", "--designs", str(aux), "--variants", "2", "--out", str(data),
                             "--reference", "pl"])
    assert "2 cached" in r.output
    ckpt = tmp_path / "m.pt"
    r = runner.invoke(main, ["train", "--data", str(data), "--out", str(ckpt), "--steps", "2", "--batch-size", "2",
                             "--device", "cpu", "--noise", "cell", "--branches", "gnn"])
    assert r.exit_code == 0, r.output
    assert ckpt.with_suffix(".loss.png").exists()
    model, sched, ck = load_checkpoint(ckpt)
    assert ck["step"] == 2 and ck["config"]["model"]["branches"] == "gnn"
    assert sched.config.num_train_timesteps == 200
    r = runner.invoke(main, ["train", "--data", str(data), "--out", str(ckpt), "--steps", "3", "--batch-size", "2",
                             "--device", "cpu"])
    assert r.exit_code == 0 and "resuming" in r.output, r.output
    assert load_checkpoint(ckpt)[2]["step"] == 3


def test_synthetic_and_clustered_references(tmp_path):
    """Synthetic variants carry the generator's legal reference; clustered references are legal and
    independent of the design's own .pl; the held-out design is refused."""
    import pytest

    from flow.metrics.legality import check_legality
    from macrodiff.dataset import build_dataset, clustered_reference, load_dataset, synthetic_design
    from macrodiff.errors import MacroDiffError

    res = build_dataset(["synthetic"], 2, tmp_path / "syn", log=lambda *_: None)
    assert all(r["reference"] == "generated" for r in res)
    graphs = load_dataset(tmp_path / "syn")
    assert [g.name for g in graphs] == ["synth00000", "synth00001"]
    d, ref = synthetic_design(0)
    assert 10 <= int((d.macro_mask & d.movable).sum()) <= 400
    assert check_legality(d, ref).legal
    d, _ = generate_design(cells=400, macros=8, pads=16, seed=5, name="mdref")
    moved = d.placement.copy()
    moved.x[d.macro_mask] = d.core[0]  # the .pl's macros play no part in the reference
    a = clustered_reference(d, seed=0)
    b = clustered_reference(d.with_placement(moved), seed=0)
    m = d.macro_mask & d.movable
    assert (a.x[m] == b.x[m]).all()
    rep = check_legality(d, a)
    assert rep.macro_macro_overlaps == 0 and rep.outside_core == 0
    with pytest.raises(MacroDiffError, match="ibm06 is held out"):
        build_dataset(["ibm06"], 1, tmp_path / "x", log=lambda *_: None)


def test_train_writes_the_holdout_curve(tmp_path, tiny_config, small_design):
    from flow.bookshelf import write_design
    from macrodiff.dataset import build_dataset
    from macrodiff.train import TrainConfig, train

    build_dataset(["synthetic"], 2, tmp_path / "syn", log=lambda *_: None)
    aux = write_design(small_design, tmp_path / "held")
    ckpt = tmp_path / "m.pt"
    train([tmp_path / "syn"], ckpt, model_config=tiny_config, device="cpu", log=lambda *_: None,
          config=TrainConfig(steps=2, batch_size=2, holdout=str(aux), eval_every=2, save_every=2))
    rows = ckpt.with_suffix(".eval.csv").read_text().splitlines()
    assert rows[0].startswith("step,design,unguided_macro_hpwl,guided_macro_hpwl")
    assert [r.split(",")[0] for r in rows[1:]] == ["0", "2"]


def test_expert_reference_keeps_the_better_placement(tmp_path, small_design):
    """Expert iteration's reference: the pipeline's best candidate or the placer's reference, whichever
    places better by the place proxy; it needs a checkpoint; the CLI builds it."""
    import pytest

    from flow.bookshelf import write_design
    from flow.metrics.legality import check_legality
    from macrodiff.dataset import build_dataset, expert_reference
    from macrodiff.errors import MacroDiffError
    from macrodiff.method import DEFAULT_CKPT
    from macrodiff.sampler import placed_proxy

    base = small_design.placement  # the generator's legal placement
    ref, won, scores = expert_reference(small_design, base, seed=0, ckpt=str(DEFAULT_CKPT), candidates=1)
    assert won in ("base", "macrodiff")
    assert scores["base_proxy"] == pytest.approx(placed_proxy(small_design, base, 0, None, "cpu"))
    assert placed_proxy(small_design, ref, 0, None, "cpu") == pytest.approx(min(scores.values()))
    rep = check_legality(small_design, ref)
    assert rep.macro_macro_overlaps == 0 and rep.outside_core == 0
    aux = write_design(small_design, tmp_path / "d")
    with pytest.raises(MacroDiffError, match="needs a checkpoint"):
        build_dataset([str(aux)], 1, tmp_path / "x", reference="expert", log=lambda *_: None)
    r = CliRunner().invoke(main, ["dataset", "build", "--designs", str(aux), "--variants", "1", "--reference",
                                  "expert", "--ckpt", str(DEFAULT_CKPT), "--candidates", "1",
                                  "--out", str(tmp_path / "e")])
    assert r.exit_code == 0, r.output
    meta = torch.load(next((tmp_path / "e").glob("*/v0000.pt")), weights_only=True)["meta"]
    assert meta["reference"] in ("expert:placer", "expert:macrodiff")
    assert meta["hpwl"] == min(meta["base_proxy"], meta["macrodiff_proxy"])


def test_training_resumes_from_an_exported_checkpoint(tmp_path, tiny_config):
    """Fine-tuning starts from a shipped (exported, EMA-only) checkpoint."""
    from macrodiff.checkpoint import export_checkpoint
    from macrodiff.dataset import build_dataset
    from macrodiff.train import TrainConfig, train

    build_dataset(["synthetic"], 2, tmp_path / "syn", log=lambda *_: None)
    train([tmp_path / "syn"], tmp_path / "a.pt", model_config=tiny_config, device="cpu", log=lambda *_: None,
          config=TrainConfig(steps=2, batch_size=2))
    export_checkpoint(tmp_path / "a.pt", tmp_path / "small.pt")
    res = train([tmp_path / "syn"], tmp_path / "small.pt", device="cpu", log=lambda *_: None,
                config=TrainConfig(steps=4, batch_size=2))
    assert res["step"] == 4
    assert load_checkpoint(tmp_path / "small.pt")[2]["optimizer"]
