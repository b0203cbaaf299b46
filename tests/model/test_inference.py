import math
import os
import pickle
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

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
    with pytest.raises(ValueError, match="not a sparsepose-lite checkpoint, or it holds"):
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


class Custom:
    """A class of the test's own: PyTorch's safe loader refuses to build it."""


class Malicious:
    """Unpickled unsafely, this would run a shell command."""

    def __reduce__(self):
        return (os.system, ("echo this would run",))


def test_damaged_and_malicious_checkpoints_are_refused_without_unsafe_advice(model, tmp_path):
    good = tmp_path / "good.pt"
    save_model(model, good)
    data = good.read_bytes()
    files = {
        "truncated.pt": data[: len(data) // 2],
        "random.pt": np.random.default_rng(0).bytes(4096),
        "empty.pt": b"",
        "custom_class.pt": pickle.dumps({"version": 1, "config": Custom(), "state_dict": {}}),
        "malicious.pt": pickle.dumps({"state_dict": Malicious()}),
    }
    torch.save({"config": Custom()}, tmp_path / "torch_save_custom.pt")
    for name, content in files.items():
        (tmp_path / name).write_bytes(content)
    for name in [*files, "torch_save_custom.pt"]:
        with pytest.raises(ValueError) as info, warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            load_model(tmp_path / name)
        msg = str(info.value)
        assert msg == (
            f"{tmp_path / name}: not a sparsepose-lite checkpoint, or it holds objects other "
            "than tensors and plain Python values; PyTorch's safe loader refused it"
        )
        assert info.value.__cause__ is None and info.value.__suppress_context__  # no chained
        assert "weights_only" not in msg  # PyTorch's advice is not passed on
        assert not caught  # nor its warnings about the file


def test_no_message_of_the_package_suggests_turning_the_safe_loader_off():
    import sparsepose_lite

    root = Path(sparsepose_lite.__file__).parent
    for path in root.rglob("*.py"):
        text = path.read_text().replace(" ", "")
        assert "weights_only=False" not in text, path


@pytest.fixture
def spy(model, monkeypatch):
    """The batch the model was called with, after the last predict_poses."""
    seen = {}
    forward = model.forward

    def record(images, K, mask, generator=None):
        seen["images"] = images
        return forward(images, K, mask, generator=generator)

    monkeypatch.setattr(model, "forward", record)
    return seen


def test_float_images_in_0_255_are_refused_and_slight_overshoot_is_clamped(model, spy):
    g = torch.Generator().manual_seed(0)
    images = torch.rand(3, 3, 32, 32, generator=g)
    in_255 = images[1] * 255
    in_255[0, 0, 0] = 255.0
    with pytest.raises(ValueError, match=r"^image 1: float values up to 255, .*divide by 255"):
        predict_poses(model, [images[0], in_255, images[2]], _K(3))
    with pytest.raises(ValueError, match=r"^image 2: float values down to -2.*normalization"):
        predict_poses(model, [images[0], images[1], (images[2] - 0.5) / 0.2], _K(3))
    over = images.clone()
    over[0, 0, 0, 0], over[1, 1, 1, 1] = 1.04, -0.03  # resampling overshoot
    predict_poses(model, over, _K(3))
    torch.testing.assert_close(spy["images"][0], over.clamp(0, 1), rtol=0, atol=0)


def test_a_non_finite_pixel_names_its_image(model):
    images = torch.rand(3, 3, 32, 32)
    images[2, 1, 5, 7] = math.nan
    with pytest.raises(ValueError, match=r"^image 2: contains non-finite values"):
        predict_poses(model, images, _K(3))
    images[2, 1, 5, 7] = math.inf
    with pytest.raises(ValueError, match=r"^image 2: contains non-finite values"):
        predict_poses(model, list(images.numpy()), _K(3))


def _rgb(seed, size=32):
    return np.random.default_rng(seed).integers(0, 256, (size, size, 3), dtype=np.uint8)


def test_image_paths_are_read_as_rgb(model, spy, tmp_path):
    rgb = [_rgb(i) for i in range(3)]
    gray = rgb[1][..., 0]
    paths = [tmp_path / "a.png", str(tmp_path / "b.png"), tmp_path / "c.png"]
    Image.fromarray(rgb[0]).save(paths[0])
    Image.fromarray(gray).save(paths[1])  # mode L: repeated to RGB
    rgba = np.concatenate([rgb[2], np.full((32, 32, 1), 7, np.uint8)], -1)
    Image.fromarray(rgba).save(paths[2])  # mode RGBA: alpha dropped
    by_path = predict_poses(model, paths, _K(3))
    from_paths = spy["images"].clone()
    expected = [rgb[0], np.repeat(gray[..., None], 3, -1), rgb[2]]
    by_array = predict_poses(model, expected, _K(3))
    assert torch.equal(from_paths, spy["images"])  # the same pixels, exactly
    assert torch.equal(by_path["R"], by_array["R"])
    by_pil = predict_poses(model, [Image.open(p) for p in paths], _K(3))
    assert torch.equal(by_pil["R"], by_array["R"])
    with pytest.raises(FileNotFoundError, match=r"^image 1: no such file: .*nope.png"):
        predict_poses(model, [paths[0], tmp_path / "nope.png"], _K(2))
    (tmp_path / "text.png").write_text("not an image")
    with pytest.raises(ValueError, match=r"^image 0: .*text.png: not a readable image"):
        predict_poses(model, [tmp_path / "text.png", paths[0]], _K(2))


def test_grayscale_arrays_are_repeated_to_rgb(model, spy):
    gray = torch.rand(32, 32, generator=torch.Generator().manual_seed(3))
    rgb = gray.expand(3, 32, 32)
    for layout in (gray, gray[None], gray[..., None], gray.numpy()):
        predict_poses(model, [layout, rgb], _K(2))
        assert torch.equal(spy["images"][0, 0], rgb) and torch.equal(spy["images"][0, 1], rgb)
    with pytest.raises(ValueError, match=r"^image 1: expected \(3, H, W\) or \(H, W, 3\)"):
        predict_poses(model, [rgb, torch.rand(2, 32, 32)], _K(2))
    with pytest.raises(ValueError, match=r"^image 0: dtype torch.int64 is not supported"):
        predict_poses(model, [torch.zeros(3, 32, 32, dtype=torch.int64), rgb], _K(2))


def test_16_bit_image_files_and_pil_images_are_scaled_to_0_1(model, spy, tmp_path):
    levels = np.random.default_rng(0).integers(0, 65536, (32, 32), dtype=np.uint16)
    Image.fromarray(levels).save(tmp_path / "deep.png")  # mode I;16
    Image.fromarray(_rgb(1)).save(tmp_path / "rgb.png")
    predict_poses(model, [tmp_path / "deep.png", tmp_path / "rgb.png"], _K(2))
    expected = torch.from_numpy(levels / 65535.0).float().expand(3, 32, 32)
    torch.testing.assert_close(spy["images"][0, 0], expected, rtol=0, atol=1e-6)
    predict_poses(model, [Image.open(tmp_path / "deep.png"), tmp_path / "rgb.png"], _K(2))
    torch.testing.assert_close(spy["images"][0, 0], expected, rtol=0, atol=1e-6)


def test_saved_model_has_the_mode_of_a_plain_open(model, tmp_path):
    old = os.umask(0o022)
    try:
        save_model(model, tmp_path / "model.pt")
    finally:
        os.umask(old)
    assert (tmp_path / "model.pt").stat().st_mode & 0o777 == 0o644
    assert os.listdir(tmp_path) == ["model.pt"]


def test_whether_a_checkpoint_has_a_search_stage_is_read_without_building_it(
    model, tmp_path, monkeypatch
):
    from sparsepose_lite.model import has_search_stage, pipeline

    path = tmp_path / "m.pt"
    save_model(model, path)

    def no_build(*a, **k):
        raise AssertionError("a model was built")

    monkeypatch.setattr(pipeline.PosePipeline, "build", no_build)
    assert has_search_stage(path) is False
    torch.save([1, 2], tmp_path / "list.pt")
    with pytest.raises(ValueError, match="not a sparsepose-lite model checkpoint"):
        has_search_stage(tmp_path / "list.pt")
