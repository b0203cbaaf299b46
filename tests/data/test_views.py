"""The view head's training frames: rendered larger and downsampled, and the photo effects."""

import numpy as np
import torch

from sparsepose_lite.data.crops import resize_frames
from sparsepose_lite.data.views import photo_frames, view_batch

CATS = ("mug", "chair")


def test_render_scales_render_larger_and_downsample_as_resize_frames_does():
    small = view_batch(CATS, 16, 2, 2, seed=3, step=1, render_scales=(2,))
    big = view_batch(CATS, 32, 2, 2, seed=3, step=1)  # the same sequences and frames at 32
    images, K = resize_frames(big["images"], big["K"], (16, 16))
    assert small["images"].shape == (4, 3, 16, 16) and small["masks"].shape == (4, 16, 16)
    assert torch.equal(small["images"], images.float())
    assert torch.equal(small["K"], K.float())
    masks = resize_frames(big["masks"][:, None], big["K"], (16, 16))[0][:, 0]
    assert torch.equal(small["masks"], masks)
    direct = view_batch(CATS, 16, 2, 2, seed=3, step=1)
    assert torch.allclose(small["K"], direct["K"], atol=1e-5)  # the same field of view
    assert not torch.equal(small["images"], direct["images"])  # but other pixels
    assert torch.equal(small["R"], direct["R"]) and torch.equal(small["t"], direct["t"])


def test_render_scales_are_drawn_per_sequence():
    mixed = view_batch(CATS, 16, 6, 1, seed=0, step=0, render_scales=(1, 2))
    direct = view_batch(CATS, 16, 6, 1, seed=0, step=0)
    same = [torch.equal(a, b) for a, b in zip(mixed["images"], direct["images"], strict=True)]
    assert any(same) and not all(same)


def test_photo_blurs_and_compresses_the_images_only():
    plain = view_batch(CATS, 16, 2, 2, seed=1, step=0)
    photo = view_batch(CATS, 16, 2, 2, seed=1, step=0, photo=1.0)
    assert not torch.equal(photo["images"], plain["images"])
    assert (photo["images"] - plain["images"]).abs().mean() < 0.1
    for k in ("masks", "K", "R", "t", "ground_z"):
        assert torch.equal(photo[k], plain[k]), k
    assert torch.equal(photo["images"] * 255, (photo["images"] * 255).round())  # 8-bit JPEG


def test_photo_frames_are_reproducible_and_keep_the_shape():
    images = torch.rand(2, 3, 12, 12)
    a = photo_frames(images, np.random.default_rng(5))
    assert a.shape == images.shape and a.dtype == torch.float32
    assert torch.equal(a, photo_frames(images, np.random.default_rng(5)))
    assert 0 <= a.min() and a.max() <= 1
