"""Checkpoints and dataset files are read with weights_only=True: a crafted pickle runs no code."""

from __future__ import annotations

import pickle

import pytest

from macrodiff.checkpoint import load_checkpoint
from macrodiff.dataset import load_dataset
from macrodiff.errors import CheckpointError, MacroDiffError


class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):  # unpickling would create the marker file
        return (open, (str(self.marker), "w"))


def test_crafted_checkpoint_is_refused(tmp_path):
    marker = tmp_path / "pwned"
    ck = tmp_path / "evil.pt"
    with open(ck, "wb") as f:
        pickle.dump({"format": "macrodiff-ckpt-1", "config": _Payload(marker)}, f)
    with pytest.raises(CheckpointError, match=r"evil\.pt: corrupt checkpoint: not a readable torch zip archive"):
        load_checkpoint(ck)
    assert not marker.exists()


def test_crafted_dataset_file_is_refused(tmp_path):
    marker = tmp_path / "pwned"
    (tmp_path / "d1").mkdir()
    f = tmp_path / "d1" / "v0000.pt"
    with open(f, "wb") as fh:
        pickle.dump({"graph": _Payload(marker)}, fh)
    with pytest.raises(MacroDiffError, match=r"v0000\.pt: corrupt dataset file"):
        load_dataset(tmp_path)
    assert not marker.exists()


def test_shipped_checkpoint_loads_safely():
    from macrodiff.method import DEFAULT_CKPT

    model, sched, ck = load_checkpoint(DEFAULT_CKPT)
    assert ck["step"] > 0 and model.num_parameters() > 0


def test_crafted_torch_archive_is_refused_without_torchs_advice(tmp_path):
    import torch

    marker = tmp_path / "pwned"
    ck = tmp_path / "evil.pt"
    torch.save({"format": "macrodiff-ckpt-1", "config": _Payload(marker)}, ck)
    with pytest.raises(CheckpointError, match=r"evil\.pt: refused: not a checkpoint of plain tensors") as e:
        load_checkpoint(ck)
    assert "weights_only" not in str(e.value) and not marker.exists()


def test_checkpoint_with_bytes_overwritten_inside_a_tensor_is_corrupt(tmp_path):
    """4 KB overwritten in the middle of the shipped checkpoint: its zip CRC fails, a clear error."""
    from macrodiff.method import DEFAULT_CKPT

    data = bytearray(DEFAULT_CKPT.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 4096] = bytes((b + 97) % 256 for b in data[mid:mid + 4096])
    bad = tmp_path / "bad.pt"
    bad.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match=r"bad\.pt: corrupt checkpoint: member .* fails its CRC check"):
        load_checkpoint(bad)
