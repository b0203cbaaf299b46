"""Shared fixtures of the model tests: tiny configs and a synthetic canonical batch."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from sparsepose_lite.cameras import canonicalize, intrinsics_matrix, look_at
from sparsepose_lite.model.config import SparsePoseConfig

torch.set_num_threads(1)  # the 2 cores are shared: one thread is faster under contention


def tiny_config(**changes) -> SparsePoseConfig:
    """A model small enough for many forward/backward passes in a test."""
    base = dict(
        image_size=32,
        cnn_channels=(8, 16, 32, 32),
        feature_dim=16,
        global_dim=32,
        init_dim=32,
        init_layers=1,
        init_heads=2,
        init_ff_dim=64,
        init_mlp_hidden=32,
        init_mlp_layers=2,
        refine_steps=3,
        n_points=16,
        point_dim=8,
        refine_dim=32,
        refine_layers=1,
        refine_heads=2,
        refine_ff_dim=64,
        lstm_dim=32,
        pose_mlp_hidden=32,
        pose_mlp_layers=2,
        n_freqs_point=2,
        n_freqs_pose=2,
    )
    base.update(changes)
    return SparsePoseConfig(**base)


def nan_model_checkpoint(path: Path) -> Path:
    """A checkpoint at ``path`` of a :func:`tiny_config` model whose weights are all NaN."""
    from sparsepose_lite.model import SparsePose, save_model

    model = SparsePose(tiny_config(), load_encoder_weights=False)
    with torch.no_grad():
        for p in model.parameters():
            p.fill_(float("nan"))
    save_model(model, path)
    return path


def make_batch(B: int = 2, C: int = 4, size: int = 32, seed: int = 0) -> dict[str, torch.Tensor]:
    """Cameras on a sphere of radius ~2.5 looking at the origin, canonicalised; random images."""
    g = torch.Generator().manual_seed(seed)
    eye = torch.randn(B, C, 3, generator=g)
    eye = eye / eye.norm(dim=-1, keepdim=True) * (2.5 + 0.3 * torch.rand(B, C, 1, generator=g))
    target = 0.1 * torch.randn(B, 1, 3, generator=g).expand(B, C, 3)
    up = torch.tensor([0.0, 0.0, 1.0]).expand(B, C, 3)
    R, t = look_at(eye, target, up)
    R, t = canonicalize(R, t)
    f = 1.2 * size
    K = intrinsics_matrix(f, f, (size - 1) / 2, (size - 1) / 2).expand(B, C, 3, 3)
    return {
        "images": torch.rand(B, C, 3, size, size, generator=g),
        "K": K.clone(),
        "R": R.float(),
        "t": t.float(),
        "mask": torch.ones(B, C, dtype=torch.bool),
    }


@pytest.fixture
def batch() -> dict[str, torch.Tensor]:
    return make_batch()
