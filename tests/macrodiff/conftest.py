"""Fixtures for the MacroDiff+ tests: small generated designs and a tiny model config."""

from __future__ import annotations

import pytest
import torch

from flow.generate import generate_design


@pytest.fixture(autouse=True, scope="session")
def _one_thread():
    torch.set_num_threads(1)


@pytest.fixture(scope="session")
def small_design():
    d, _ = generate_design(cells=400, macros=12, pads=20, seed=1, name="mdsmall")
    return d


@pytest.fixture(scope="session")
def other_design():
    d, _ = generate_design(cells=300, macros=7, pads=12, seed=2, name="mdother")
    return d


@pytest.fixture(scope="session")
def tiny_config():
    from macrodiff.model import ModelConfig

    return ModelConfig(hidden=16, gnn_layers=2, base_width=8, attn_heads=2)
