"""Training: one step lowers the loss on a fixed batch; dataset build + train CLI + resumable checkpoint."""

from __future__ import annotations

import torch
from click.testing import CliRunner

from flow.generate import generate_design, write_generated
from macrodiff.cli import main
from macrodiff.graph import build_graph, collate
from macrodiff.model import MacroDiffModel
from macrodiff.scheduler import DDIMScheduler
from macrodiff.train import load_checkpoint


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
