"""Texture banks: content, splits, mip levels, mirrored bilinear lookups."""

import numpy as np
import pytest
import torch

from sparsepose_lite.world.textures import LEVELS, layer_names, n_layers, sample_bank, texture_bank


@pytest.mark.parametrize("split", ["train", "test"])
def test_banks_are_rich_and_well_exposed(split):
    atlas = texture_bank(split, 128)
    L = n_layers(split)
    assert atlas.shape == (1, 3, L * 128, 128)
    layers = atlas[0].view(3, L, 128, 128).transpose(0, 1)
    assert layers.min() >= 0 and layers.max() <= 1
    lum = layers.mean(1)
    assert ((lum.mean((1, 2)) - 0.5).abs() < 0.15).all()  # no black or white layers
    assert (lum.std((1, 2)) > 0.08).all()  # real contrast everywhere
    # local structure (not smooth gradients): mean absolute horizontal difference
    grad = (lum[:, :, 1:] - lum[:, :, :-1]).abs().mean((1, 2))
    assert (grad > 0.01).all()
    # no layer is a tiled copy of itself: halves differ
    half = (lum[:, :, :64] - lum[:, :, 64:]).abs().mean((1, 2))
    assert (half > 0.05).all()


def test_levels_are_box_filtered():
    fine, coarse = texture_bank("train", 64), texture_bank("train", 32)
    pooled = torch.nn.functional.avg_pool2d(fine, 2)
    assert torch.allclose(pooled, coarse, atol=1e-5)
    with pytest.raises(ValueError, match="level"):
        texture_bank("train", 100)
    with pytest.raises(ValueError, match="split"):
        layer_names("validation")
    assert LEVELS[0] == 512


def test_lookup_hits_texel_centres_and_mirrors():
    atlas = texture_bank("test", 32)
    S = 32
    layer = torch.tensor([3, 3, 3, 0])
    i, j = 5, 20  # row, column of a texel
    u = torch.tensor([(j + 0.5) / S, 2 - (j + 0.5) / S, -(j + 0.5) / S, (j + 0.5) / S])
    v = torch.tensor([(i + 0.5) / S] * 4)
    out = sample_bank(atlas, layer, u, v)
    expect = atlas[0, :, 3 * S + i, j]
    for k in range(3):
        assert torch.allclose(out[k], expect, atol=1e-5)
    assert torch.allclose(out[3], atlas[0, :, i, j], atol=1e-5)


def test_banks_are_deterministic():
    a = texture_bank("train", 32).clone()
    from sparsepose_lite.world import textures

    textures._atlas.cache_clear()
    b = texture_bank("train", 32)
    assert torch.equal(a, b)
    assert np.isfinite(b.numpy()).all()
