import pytest
import torch

from sparsepose_lite.model import SparsePose
from sparsepose_lite.model.config import ABLATIONS
from sparsepose_lite.rotations import is_rotation_matrix

from .conftest import make_batch, tiny_config

# the paper's ablations (one table, in the config module) and the other switches
SWITCHES = {
    **{name: changes for name, (_, changes) in ABLATIONS.items()},
    "paired_input": dict(encoder_input="paired"),
    "direct_translation": dict(init_translation="direct"),
    "frobenius": dict(rotation_loss="frobenius", translation_residual="l2"),
    "loss_on_all_steps": dict(loss_on_all_steps=True),
}


def _gen(seed=0):
    return torch.Generator().manual_seed(seed)


def test_output_shapes_and_canonical_frame(batch):
    torch.manual_seed(0)
    model = SparsePose(tiny_config())
    out = model(batch, generator=_gen())
    B, C = batch["mask"].shape
    T = model.cfg.refine_steps
    assert out["R_steps"].shape == (T + 1, B, C, 3, 3) and out["t_steps"].shape == (T + 1, B, C, 3)
    assert out["R_init"].shape == (B, C, 3, 3) and out["q_init"].shape == (B, C, 4)
    assert torch.equal(out["R_steps"][0], out["R_init"]) and torch.equal(
        out["R"], out["R_steps"][-1]
    )
    assert bool(is_rotation_matrix(out["R_steps"], atol=1e-4).all())
    assert torch.allclose(out["q_init"].norm(dim=-1), torch.ones(B, C))
    # camera 0 is the reference: exactly identity and zero at every step
    assert torch.equal(out["R_steps"][:, :, 0], torch.eye(3).expand(T + 1, B, 3, 3))
    assert torch.equal(out["t_steps"][:, :, 0], torch.zeros(T + 1, B, 3))


@pytest.mark.parametrize("mode", ["train", "eval", "eval_no_grad"])
def test_padded_cameras_do_not_change_real_ones(mode):
    torch.manual_seed(0)
    model = SparsePose(tiny_config()).train(mode == "train")
    real = make_batch(B=1, C=3, seed=1)
    outs = []
    with torch.set_grad_enabled(mode != "eval_no_grad"):  # no_grad: attention's fast path
        for garbage_seed in (2, 3):
            g = torch.Generator().manual_seed(garbage_seed)
            padded = {
                "images": torch.cat([real["images"], torch.rand(1, 2, 3, 32, 32, generator=g)], 1),
                "K": torch.cat([real["K"], 50 * torch.rand(1, 2, 3, 3, generator=g)], 1),
                "mask": torch.tensor([[True, True, True, False, False]]),
            }
            outs.append(model(padded, generator=_gen()))
        ref = model(real, generator=_gen())
    for out in outs:
        for key in ("R_steps", "t_steps"):
            torch.testing.assert_close(out[key][:, :, :3], ref[key], atol=1e-5, rtol=1e-5)
        pad_R, pad_t = out["R_steps"][:, :, 3:], out["t_steps"][:, :, 3:]
        assert torch.equal(pad_R, torch.eye(3).expand_as(pad_R))
        assert torch.equal(pad_t, torch.zeros_like(pad_t))


def test_mixed_view_counts_in_one_batch():
    torch.manual_seed(0)
    model = SparsePose(tiny_config())
    batch = make_batch(B=3, C=5)
    batch["mask"] = torch.tensor(
        [[1, 1, 1, 1, 1], [1, 1, 1, 0, 0], [1, 1, 0, 0, 0]], dtype=torch.bool
    )
    out = model(batch, generator=_gen())
    loss, logs = model.loss_fn(out, batch)
    assert torch.isfinite(loss) and torch.isfinite(out["R_steps"]).all()


def test_gradients_reach_every_trainable_parameter(batch):
    torch.manual_seed(0)
    model = SparsePose(tiny_config())
    out = model(batch, generator=_gen())
    loss, _ = model.loss_fn(out, batch)
    loss.backward()
    names = [n for n, p in model.named_parameters() if p.requires_grad]
    assert any(n.startswith("loss_fn.") for n in names)  # alpha, c of the adaptive kernels
    for name, p in model.named_parameters():
        assert p.grad is not None, name
        assert torch.isfinite(p.grad).all(), name
        assert float(p.grad.abs().max()) > 0, name


def test_frozen_encoder_gets_no_gradient_and_stays_in_eval(batch):
    model = SparsePose(tiny_config(freeze_encoder=True)).train()
    assert not model.encoder.training
    loss, _ = model.loss_fn(model(batch), batch)
    loss.backward()
    assert all(p.grad is None for p in model.encoder.parameters())
    assert model.initializer.index_embedding.grad is not None


@pytest.mark.parametrize("name", sorted(SWITCHES))
def test_every_ablation_switch_runs_and_trains(name, batch):
    torch.manual_seed(0)
    model = SparsePose(tiny_config(**SWITCHES[name]))
    out = model(batch, generator=_gen())
    n_steps = 1 if name == "init_only" else model.cfg.refine_steps + 1
    assert out["R_steps"].shape[0] == n_steps
    loss, logs = model.loss_fn(out, batch)
    loss.backward()
    assert torch.isfinite(loss)
    assert all(p.grad is not None for p in model.parameters() if p.requires_grad)


def test_same_seed_same_output(batch):
    torch.manual_seed(0)
    model = SparsePose(tiny_config()).eval()
    a = model(batch, generator=_gen(5))["R"]
    b = model(batch, generator=_gen(5))["R"]
    c = model(batch, generator=_gen(6))["R"]
    assert torch.equal(a, b) and not torch.equal(a, c)


def test_bad_input_is_named(batch):
    model = SparsePose(tiny_config())
    with pytest.raises(ValueError, match="images"):
        model(batch["images"][0], batch["K"], batch["mask"])
    with pytest.raises(ValueError, match="K"):
        model(batch["images"], batch["K"][:, :2], batch["mask"])
    with pytest.raises(ValueError, match="view 0"):
        model(batch["images"], batch["K"], torch.tensor([[False, True, True, True]] * 2))
    with pytest.raises(ValueError, match="at least 2"):
        model(batch["images"], batch["K"], torch.tensor([[True, False, False, False]] * 2))


def test_overfits_one_batch():
    """A tiny model fits one fixed batch: the loss falls by a large factor in 100 steps."""
    torch.manual_seed(0)
    cfg = tiny_config(robust_loss=False, refine_steps=2)
    model = SparsePose(cfg)
    batch = make_batch(B=2, C=4, seed=3)
    opt = torch.optim.Adam(model.parameters(), lr=2e-3)
    losses = []
    for step in range(100):
        out = model(batch, generator=_gen(step))
        loss, logs = model.loss_fn(out, batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0] / 10, (losses[0], losses[-1])
    assert logs["rot_deg_final"] < 10.0, logs


@pytest.mark.parametrize(
    ("changes", "parts"),
    [
        ({}, ["encoder", "initializer", "refiner", "loss_fn"]),
        ({"init_only": True}, ["encoder", "initializer", "loss_fn"]),
    ],
)
def test_the_model_is_made_of_the_parts_train_only_names(changes, parts):
    """``train --train-only`` chooses among ``named_children()``: nothing else is there."""
    model = SparsePose(tiny_config(**changes))
    assert [name for name, _ in model.named_children()] == parts
    assert {key.split(".")[0] for key in model.state_dict()} == set(parts)


def test_paired_input_sees_the_reference_view():
    from sparsepose_lite.model import SparsePose

    from .conftest import tiny_config

    torch.manual_seed(0)
    model = SparsePose(tiny_config(encoder_input="paired", refine_steps=1)).eval()
    B, C = 1, 3
    images = torch.rand(B, C, 3, 32, 32)
    K = torch.tensor([[30.0, 0, 15.5], [0, 30.0, 15.5], [0, 0, 1]]).expand(B, C, 3, 3)
    mask = torch.ones(B, C, dtype=torch.bool)
    g = torch.Generator().manual_seed(0)
    a = model(images, K, mask, generator=g)["R_init"]
    # changing only the reference image changes the other views' features, hence their poses
    images2 = images.clone()
    images2[:, 0] = torch.rand(3, 32, 32)
    b = model(images2, K, mask, generator=torch.Generator().manual_seed(0))["R_init"]
    assert not torch.allclose(a[:, 1:], b[:, 1:])
    with pytest.raises(ValueError, match="paired"):
        tiny_config(encoder_input="paired", encoder="dino")


def test_rgb_refinement_samples_the_images_and_builds_no_feature_head(batch):
    torch.manual_seed(0)
    model = SparsePose(tiny_config(refine_features="rgb")).eval()
    fmap, _ = model.encode(batch["images"], batch["mask"])
    assert fmap is None and model.encoder.to_features is None
    assert model.refine_source(batch["images"], fmap) is batch["images"]
    # the refiner reads 3 colour channels where it would read D feature channels
    from_features = SparsePose(tiny_config()).refiner.e_refine.in_features
    assert from_features - model.refiner.e_refine.in_features == model.cfg.feature_dim - 3
    with pytest.raises(ValueError, match="refine_features"):
        tiny_config(refine_features="self")
