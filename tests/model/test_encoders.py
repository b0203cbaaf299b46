import importlib.util

import pytest
import torch

from sparsepose_lite.model.config import SparsePoseConfig
from sparsepose_lite.model.encoders import CNNEncoder, DinoViTEncoder, build_encoder

HAS_TIMM = importlib.util.find_spec("timm") is not None


def test_cnn_shapes_and_per_image_independence():
    enc = CNNEncoder((8, 16, 32, 32), feature_dim=12, global_dim=20).eval()
    x = torch.rand(3, 3, 64, 48)
    feats, glob = enc(x)
    assert feats.shape == (3, 12, 16, 12) and glob.shape == (3, 20)
    # GroupNorm: an image's features do not depend on the other images of the batch
    f1, g1 = enc(x[:1])
    torch.testing.assert_close(f1, feats[:1], atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(g1, glob[:1], atol=1e-5, rtol=1e-5)
    with pytest.raises(ValueError, match=r"\(N, 3, H, W\)"):
        enc(torch.rand(2, 1, 8, 8))


def test_freeze_stops_gradients():
    enc = build_encoder(SparsePoseConfig(freeze_encoder=True, cnn_channels=(8, 8, 8, 8)))
    assert not any(p.requires_grad for p in enc.parameters()) and not enc.training


def test_dino_needs_an_existing_weights_file(tmp_path):
    with pytest.raises(ValueError, match="encoder_weights"):
        build_encoder(SparsePoseConfig(encoder="dino"))
    with pytest.raises(FileNotFoundError, match="nothing is fetched"):
        DinoViTEncoder(tmp_path / "missing.pth")


@pytest.mark.skipif(HAS_TIMM, reason="timm is installed")
def test_dino_without_timm_says_so(tmp_path):
    path = tmp_path / "w.pth"
    torch.save({}, path)
    with pytest.raises(ImportError, match="pip install"):
        DinoViTEncoder(path)


@pytest.mark.skipif(not HAS_TIMM, reason="timm is not installed")
def test_dino_loads_a_tiny_fake_vit(tmp_path):
    import timm

    kw = dict(patch_size=8, embed_dim=16, depth=1, num_heads=2)
    vit = timm.create_model(
        "vit_base_patch8_224", pretrained=False, num_classes=0, img_size=32, **kw
    )
    state = {f"module.backbone.{k}": v for k, v in vit.state_dict().items()}  # DINO-style prefixes
    path = tmp_path / "fake_dino.pth"
    torch.save({"teacher": state}, path)
    enc = DinoViTEncoder(path, "vit_base_patch8_224", img_size=32, **kw).eval()
    for k, v in vit.state_dict().items():
        assert torch.equal(enc.vit.state_dict()[k], v)
    feats, glob = enc(torch.rand(2, 3, 40, 40))  # resized to 32
    assert feats.shape == (2, 16, 4, 4) and glob.shape == (2, 16)
    torch.save({"pos_embed": torch.zeros(1, 5, 16)}, path)
    with pytest.raises(ValueError, match="pos_embed"):
        DinoViTEncoder(path, "vit_base_patch8_224", img_size=32, **kw)


def test_pretrained_cnn_weights_are_loaded_and_frozen(tmp_path):
    cfg = SparsePoseConfig(cnn_channels=(8, 8, 8, 8), feature_dim=8, global_dim=16)
    torch.manual_seed(1)
    pretrained = build_encoder(cfg)
    path = tmp_path / "cnn.pt"
    torch.save({"encoder": pretrained.state_dict()}, path)
    torch.manual_seed(2)
    enc = build_encoder(cfg.replace(encoder_weights=str(path), freeze_encoder=True))
    for k, v in pretrained.state_dict().items():
        assert torch.equal(enc.state_dict()[k], v)
    assert not any(p.requires_grad for p in enc.parameters())
    # init_only builds no feature head and still loads the same file
    build_encoder(cfg.replace(encoder_weights=str(path), init_only=True))
    with pytest.raises(ValueError, match="does not fit"):
        build_encoder(cfg.replace(encoder_weights=str(path), global_dim=12))
    with pytest.raises(FileNotFoundError):
        build_encoder(cfg.replace(encoder_weights=str(tmp_path / "none.pt")))
