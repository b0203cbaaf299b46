"""Encoder pretraining: exact correspondences, a tiny run, and loading the result for training."""

import torch

from sparsepose_lite.train.pretrain import (
    ENCODER_VERSION,
    PretrainConfig,
    correspondences,
    dense_correspondence_loss,
    pretext_batch,
    pretrain_encoder,
    sample_at,
)
from sparsepose_lite.world import TRAIN_CATEGORIES

CFG = PretrainConfig(image_size=48, views_per_sequence=4)


def test_batch_labels_are_camera_frame_directions():
    b = pretext_batch(0, list(TRAIN_CATEGORIES[:2]), CFG, 2)
    assert b["images"].shape == (8, 3, 48, 48) and b["depth"].shape == (8, 48, 48)
    # up = R e_z is a unit vector; cameras orbit above the ground looking down: up has y < 0
    assert torch.allclose(b["up"].norm(dim=-1), torch.ones(8), atol=1e-5)
    assert (b["up"][:, 1] < 0).all()
    assert torch.allclose(b["light"].norm(dim=-1), torch.ones(8), atol=1e-5)


def test_correspondences_see_the_same_surface_colour():
    # Lambertian shading does not depend on the viewpoint: a visible correspondence shows the
    # same colour in both views (up to bilinear sampling at texture edges)
    b = pretext_batch(1, list(TRAIN_CATEGORIES[:3]), CFG, 3)
    a, bb, uv_a, uv_b, vis = correspondences(b, 4, 200, torch.Generator().manual_seed(0))
    assert vis.float().mean() > 0.1
    ca = sample_at(b["images"][a], uv_a, 48)
    cb = sample_at(b["images"][bb], uv_b, 48)
    err = (ca - cb).abs().mean(1)[vis]  # mean over RGB
    ok = (err < 0.08).float().mean()
    # a wrong correspondence (shifted by 5 pixels) agrees far less often
    shifted = sample_at(b["images"][bb], uv_b + 5.0, 48)
    ok_shift = ((ca - shifted).abs().mean(1)[vis] < 0.08).float().mean()
    assert ok > 0.7 and ok > ok_shift + 0.2, (float(ok), float(ok_shift))


def test_dense_loss_is_low_for_perfect_features_and_high_for_constant_ones():
    b = pretext_batch(2, list(TRAIN_CATEGORIES[:2]), CFG, 2)
    # "perfect" features: a fine encoding of each pixel's 3D point is view-invariant
    from sparsepose_lite.cameras import unproject
    from sparsepose_lite.encoding import fourier_encode

    S = 48
    v, u = torch.meshgrid(torch.arange(S).float(), torch.arange(S).float(), indexing="ij")
    uv = torch.stack([u, v], -1).reshape(1, -1, 2).expand(8, -1, -1)
    X = unproject(uv, b["depth"].flatten(1), b["K"], b["R"], b["t"])
    feats = fourier_encode(X * 3, 4).permute(0, 2, 1).reshape(8, -1, S, S)
    loss_good, top1_good = dense_correspondence_loss(
        feats, b, 4, 32, 0.05, torch.Generator().manual_seed(0)
    )
    loss_bad, top1_bad = dense_correspondence_loss(
        torch.ones_like(feats), b, 4, 32, 0.05, torch.Generator().manual_seed(0)
    )
    assert top1_good > 0.6 and top1_bad < 0.2 and loss_good < loss_bad


def test_tiny_pretraining_run_writes_a_loadable_encoder(tmp_path):
    cfg = PretrainConfig(
        image_size=32,
        steps=2,
        sequences_per_batch=2,
        views_per_sequence=3,
        eval_every=100,
        eval_sequences=2,
        dense_weight=1.0,
    )
    out = tmp_path / "enc.pt"
    r = pretrain_encoder(cfg, out, progress=False, log=lambda *_: None)
    assert r["step"] == 2 and 0 <= r["match_top1"] <= 1
    state = torch.load(out, weights_only=True)
    assert state["version"] == ENCODER_VERSION
    # the trainer's --encoder path: the model config's encoder_weights, frozen
    from sparsepose_lite.model import SparsePose
    from sparsepose_lite.model.config import get_preset

    model = SparsePose(
        get_preset("cpu").replace(image_size=32, encoder_weights=str(out), freeze_encoder=True)
    )
    for k, v in state["encoder"].items():
        assert torch.equal(model.encoder.state_dict()[k], v), k
    assert not any(p.requires_grad for p in model.encoder.parameters())
