import math

import numpy as np
import pytest
import torch

from sparsepose_lite.cameras import intrinsics_matrix
from sparsepose_lite.model import (
    CHECKPOINT_VERSION,
    SparsePose,
    load_model,
    model_checkpoint,
    predict_poses,
    save_model,
)

from .conftest import tiny_config


@pytest.fixture
def model():
    torch.manual_seed(0)
    return SparsePose(tiny_config(image_size=32)).eval()


def _K(n, size=32.0):
    return (
        intrinsics_matrix(1.2 * size, 1.2 * size, (size - 1) / 2, (size - 1) / 2)
        .expand(n, 3, 3)
        .float()
    )


def test_save_load_round_trip(model, tmp_path):
    path = tmp_path / "m.pt"
    save_model(model, path, step=7)
    assert not list(tmp_path.glob("*.tmp"))  # atomic write left no temp file
    loaded = load_model(path)
    assert loaded.cfg == model.cfg and not loaded.training
    images = torch.rand(4, 3, 32, 32, generator=torch.Generator().manual_seed(0))
    a = predict_poses(model, images, _K(4), return_steps=True)
    b = predict_poses(loaded, images, _K(4), return_steps=True)
    for key in ("R", "t", "R_steps", "t_steps"):
        assert torch.equal(a[key], b[key])
    assert a["R_steps"].shape == (model.cfg.refine_steps + 1, 4, 3, 3)
    assert torch.equal(a["R_steps"][-1], a["R"])
    assert torch.load(path, weights_only=True)["step"] == 7


def test_checkpoints_from_elsewhere_are_refused(model, tmp_path):
    with pytest.raises(FileNotFoundError):
        load_model(tmp_path / "nope.pt")
    ckpt = model_checkpoint(model)
    bad = tmp_path / "bad.pt"
    torch.save(dict(ckpt, version="sparsepose-lite-model/0"), bad)
    with pytest.raises(ValueError, match="version"):
        load_model(bad)
    torch.save(dict(ckpt, config=dict(ckpt["config"], bogus_field=1)), bad)
    with pytest.raises(ValueError, match="bogus_field"):
        load_model(bad)
    torch.save(
        dict(ckpt, config=dict(ckpt["config"], n_points=8)), bad
    )  # weights of another config
    with pytest.raises(ValueError, match="to_token.weight"):
        load_model(bad)
    torch.save({"weights": 1}, bad)
    with pytest.raises(ValueError, match="not a sparsepose-lite model checkpoint"):
        load_model(bad)
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a readable checkpoint"):
        load_model(bad)
    good = tmp_path / "good.pt"
    save_model(model, good)
    with pytest.raises(ValueError, match="refine_steps=3 \\(expected 5\\)"):
        load_model(good, expected_config=model.cfg.replace(refine_steps=5))


def test_images_of_other_sizes_are_resized_with_K_adjusted(model, monkeypatch):
    seen = {}
    forward = model.forward

    def spy(images, K, mask, generator=None):
        seen.update(images=images, K=K)
        return forward(images, K, mask, generator=generator)

    monkeypatch.setattr(model, "forward", spy)
    g = torch.Generator().manual_seed(1)
    base = torch.rand(3, 3, 32, 32, generator=g)
    big = torch.rand(3, 64, 48, generator=g)  # H = 64, W = 48 -> 32 x 32
    K_big = intrinsics_matrix(60.0, 70.0, 23.5, 31.5)
    predict_poses(model, [base[0], big, base[2]], [_K(1)[0], K_big, _K(1)[0]])
    assert seen["images"].shape == (1, 3, 3, 32, 32)
    # hand-computed: x scale 32/48, y scale 32/64; pixel centres u -> (u + 0.5) s - 0.5
    sx, sy = 32 / 48, 32 / 64
    expected = torch.tensor(
        [
            [60.0 * sx, 0, (23.5 + 0.5) * sx - 0.5],
            [0, 70.0 * sy, (31.5 + 0.5) * sy - 0.5],
            [0, 0, 1],
        ]
    )
    torch.testing.assert_close(seen["K"][0, 1], expected)
    torch.testing.assert_close(seen["K"][0, 0], _K(1)[0])
    torch.testing.assert_close(seen["images"][0, 0], base[0])
    resized = torch.nn.functional.interpolate(
        big[None], size=(32, 32), mode="bilinear", antialias=True, align_corners=False
    )[0]
    torch.testing.assert_close(seen["images"][0, 1], resized.clamp(0, 1))
    # numpy HWC uint8 and non-square images are accepted
    imgs = [
        np.random.default_rng(0).integers(0, 255, (40, 56, 3), dtype=np.uint8) for _ in range(3)
    ]
    out = predict_poses(model, imgs, intrinsics_matrix(50.0, 50.0, 27.5, 19.5))
    assert out["R"].shape == (3, 3, 3) and torch.isfinite(out["t"]).all()
    white = [np.full((32, 32, 3), 255, dtype=np.uint8)] * 2
    predict_poses(model, white, intrinsics_matrix(50.0, 50.0, 15.5, 15.5))
    assert torch.equal(seen["images"], torch.ones(1, 2, 3, 32, 32))  # uint8 -> [0, 1]


def test_bad_input_is_a_clear_error(model):
    images = torch.rand(3, 3, 32, 32)
    with pytest.raises(ValueError, match="at least 2 images"):
        predict_poses(model, images[:1], _K(1))
    with pytest.raises(ValueError, match="K is required"):
        predict_poses(model, images, None)
    K = _K(3).clone()
    K[1, 0, 0] = 0.0
    with pytest.raises(ValueError, match="image 1: focal length must be positive"):
        predict_poses(model, images, K)
    K[1, 0, 0] = math.nan
    with pytest.raises(ValueError, match="image 1: focal length missing"):
        predict_poses(model, images, K)
    with pytest.raises(ValueError, match=r"K: expected shape \(3, 3, 3\)"):
        predict_poses(model, images, _K(2))
    with pytest.raises(ValueError, match="at most"):
        predict_poses(model, torch.rand(17, 3, 32, 32), _K(17))
    with pytest.raises(ValueError, match="image 0"):
        predict_poses(model, [torch.rand(4, 32, 32)] * 2, _K(2))


def test_checkpoint_version_constant():
    assert CHECKPOINT_VERSION.startswith("sparsepose-lite-model/")


def test_half_precision_checkpoint_round_trip(tmp_path):
    from sparsepose_lite.model import SparsePose
    from sparsepose_lite.model.inference import load_model, predict_poses, save_model

    from .conftest import tiny_config

    torch.manual_seed(0)
    model = SparsePose(tiny_config()).eval()
    full, half = tmp_path / "full.pt", tmp_path / "half.pt"
    save_model(model, full)
    save_model(model, half, half=True)
    assert half.stat().st_size < 0.7 * full.stat().st_size
    m2 = load_model(half)
    assert all(p.dtype == torch.float32 for p in m2.parameters())
    images = torch.rand(3, 3, 32, 32)
    K = torch.tensor([[30.0, 0, 15.5], [0, 30.0, 15.5], [0, 0, 1]])
    a, b = predict_poses(model, images, K), predict_poses(m2, images, K)
    assert torch.allclose(a["R"], b["R"], atol=2e-2)
