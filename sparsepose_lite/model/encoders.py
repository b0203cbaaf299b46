"""Image encoders ``E_init``: a small CNN (the CPU default), a DINO ViT via timm, raw RGB.

Every encoder maps ``N`` images ``(N, 3, H, W)`` (float RGB in ``[0, 1]``) to

* ``features (N, D, h, w)``: a local feature map that covers the whole image (the refiner
  samples it at projected 3D points; cell ``(i, j)`` covers the same image area at any
  resolution, so normalised image coordinates address it directly), and
* ``global (N, G)``: one vector per image, the token ``T_init`` reads.

The paper's E_init is a frozen DINO ViT-B/8. :class:`DinoViTEncoder` builds that network with
timm from a weights file the user supplies; no code path downloads weights.

Example:
    >>> enc = CNNEncoder(feature_dim=64, global_dim=256)
    >>> feats, glob = enc(torch.rand(2, 3, 64, 64))
    >>> tuple(feats.shape), tuple(glob.shape)
    ((2, 64, 16, 16), (2, 256))
"""

from __future__ import annotations

import importlib
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

from .._checks import load_torch_file
from .config import SparsePoseConfig

# ImageNet statistics: DINO was trained on images normalised with these.
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def _check_images(images: torch.Tensor, channels: int = 3) -> None:
    if images.dim() != 4 or images.shape[1] != channels:
        raise ValueError(f"images: expected shape (N, {channels}, H, W), got {tuple(images.shape)}")


def _conv_block(c_in: int, c_out: int, stride: int) -> nn.Sequential:
    # GroupNorm, not BatchNorm: statistics are per image, so padded cameras in a batch and the
    # batch composition never change the features of a real image.
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1, bias=False),
        nn.GroupNorm(min(8, c_out), c_out),
        nn.GELU(),
    )


class CNNEncoder(nn.Module):
    """A small from-scratch CNN: the CPU stand-in for DINO.

    Four stride-2 stages (each conv-GN-GELU, then a stride-1 conv): the local feature map is a
    1x1 projection of stage 2 (1/4 resolution: 16x16 for 64x64 input), the global vector is the
    average-pooled stage 4, linearly projected.

    Args:
        channels: channels of the four stages.
        feature_dim: D, channels of the feature map; 0 builds no feature head and returns
            ``None`` for the map (when nothing samples it: ``init_only`` or RGB refinement,
            so that no parameter is left without a gradient).
        global_dim: G, width of the global vector.
        in_channels: 3 (one RGB image), or 6 for a view stacked with the reference view
            (``encoder_input="paired"``).
    """

    def __init__(
        self,
        channels: tuple[int, ...] = (32, 64, 128, 256),
        feature_dim: int = 64,
        global_dim: int = 256,
        in_channels: int = 3,
    ) -> None:
        super().__init__()
        if len(channels) < 3:
            raise ValueError(f"channels: need at least 3 stages, got {channels}")
        self.in_channels = in_channels
        stages, c_in = [], in_channels
        for c in channels:
            stages.append(nn.Sequential(_conv_block(c_in, c, 2), _conv_block(c, c, 1)))
            c_in = c
        self.stages = nn.ModuleList(stages)
        self.to_features = nn.Conv2d(channels[1], feature_dim, 1) if feature_dim > 0 else None
        self.to_global = nn.Linear(channels[-1], global_dim)
        self.feature_dim, self.global_dim = feature_dim, global_dim

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``images (N, 3, H, W)`` in [0, 1] -> ``features (N, D, H/4, W/4)``, ``global (N, G)``."""
        _check_images(images, self.in_channels)
        x = images * 2.0 - 1.0
        feats = None
        for i, stage in enumerate(self.stages):
            x = stage(x)
            if i == 1 and self.to_features is not None:
                feats = self.to_features(x)
        return feats, self.to_global(x.mean(dim=(-2, -1)))


def _import_timm():
    try:
        return importlib.import_module("timm")
    except ImportError as err:
        raise ImportError(
            "encoder='dino' needs timm, which is not installed: pip install 'timm>=0.9' "
            "(or pip install 'sparsepose-lite[dino]')"
        ) from err


def _clean_state_dict(state: dict) -> dict:
    """Accept the common layouts of ViT weight files: a bare state dict, or one nested under
    ``model``/``state_dict``/``teacher`` with ``module.``/``backbone.`` prefixes (DINO's own
    training checkpoints)."""
    for key in ("teacher", "state_dict", "model"):
        if isinstance(state.get(key), dict):
            state = state[key]
            break
    out = {}
    for k, v in state.items():
        for prefix in ("module.", "backbone."):
            if k.startswith(prefix):
                k = k[len(prefix) :]
        if k.startswith("head."):
            continue  # a classifier or DINO projection head: not part of the backbone
        out[k] = v
    return out


class DinoViTEncoder(nn.Module):
    """A ViT (the paper: DINO ViT-B/8) built by timm, weights from a user-supplied file.

    Patch tokens form the feature map ``(N, D, H/p, W/p)``; the class token is the global
    vector. Images are normalised with ImageNet statistics and resized to ``img_size``.

    Args:
        weights: path of a ``.pth``/``.pt`` state dict (e.g. DINO's
            ``dino_vitbase8_pretrain.pth``). ``None`` builds random weights; only
            :func:`~sparsepose_lite.model.inference.load_model` does that, because the
            checkpoint it loads holds the encoder's weights.
        arch: timm model name, e.g. ``"vit_base_patch8_224"``.
        img_size: input side the ViT is built for.
        **vit_kwargs: passed to ``timm.create_model`` (e.g. ``embed_dim``, ``depth`` for a
            small test ViT).

    Raises:
        ImportError: timm is not installed.
        FileNotFoundError: ``weights`` does not exist.
        ValueError: the file does not fit the architecture (names the missing/unexpected keys).
    """

    def __init__(
        self,
        weights: str | Path | None,
        arch: str = "vit_base_patch8_224",
        img_size: int = 224,
        **vit_kwargs,
    ) -> None:
        super().__init__()
        if weights is not None and not Path(weights).is_file():
            raise FileNotFoundError(
                f"DINO weights file not found: {weights} (download it "
                "yourself, e.g. from the DINO release; nothing is fetched)"
            )
        timm = _import_timm()
        self.vit = timm.create_model(
            arch, pretrained=False, num_classes=0, img_size=img_size, **vit_kwargs
        )
        if weights is not None:
            state = load_torch_file(weights, what="DINO ViT weights file")
            state = _clean_state_dict(state)
            if "pos_embed" in state and state["pos_embed"].shape != self.vit.pos_embed.shape:
                raise ValueError(
                    f"{weights}: pos_embed {tuple(state['pos_embed'].shape)} does not fit "
                    f"{arch} at img_size={img_size} {tuple(self.vit.pos_embed.shape)}"
                )
            missing, unexpected = self.vit.load_state_dict(state, strict=False)
            missing = [k for k in missing if not k.startswith("head")]
            if missing or unexpected:
                raise ValueError(
                    f"{weights} does not fit {arch}: missing keys {missing[:8]}, "
                    f"unexpected keys {list(unexpected)[:8]}"
                )
        self.img_size = img_size
        self.patch = int(self.vit.patch_embed.patch_size[0])
        self.n_prefix = int(getattr(self.vit, "num_prefix_tokens", 1))
        self.feature_dim = self.global_dim = int(self.vit.embed_dim)
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``images (N, 3, H, W)`` -> ``features (N, D, s/p, s/p)``, ``global (N, D)``."""
        _check_images(images)
        x = images
        if x.shape[-2:] != (self.img_size, self.img_size):
            x = F.interpolate(
                x,
                size=(self.img_size, self.img_size),
                mode="bilinear",
                align_corners=False,
                antialias=True,
            )
        tokens = self.vit.forward_features((x - self.mean) / self.std)  # (N, prefix + hw, D)
        side = self.img_size // self.patch
        patches = tokens[:, self.n_prefix :, :]
        feats = patches.transpose(1, 2).reshape(x.shape[0], -1, side, side)
        return feats, tokens[:, 0, :]


def build_encoder(cfg: SparsePoseConfig, load_weights: bool = True) -> nn.Module:
    """The encoder that ``cfg.encoder`` names, frozen if ``cfg.freeze_encoder``.

    Args:
        cfg: the model config.
        load_weights: read ``cfg.encoder_weights`` (False when a checkpoint will provide the
            weights).

    Raises:
        ValueError: ``"dino"`` without a weights file, or a CNN weights file that does not fit.
        FileNotFoundError: the weights file does not exist.
    """
    if cfg.encoder == "cnn":
        needs_map = not cfg.init_only and cfg.refine_features == "encoder"
        enc: nn.Module = CNNEncoder(
            cfg.cnn_channels,
            cfg.feature_dim if needs_map else 0,
            cfg.global_dim,
            in_channels=6 if cfg.encoder_input == "paired" else 3,
        )
        if load_weights and cfg.encoder_weights is not None:
            load_cnn_weights(enc, cfg.encoder_weights)
    else:
        if load_weights and cfg.encoder_weights is None:
            raise ValueError(
                "encoder='dino' needs encoder_weights, the path of your DINO ViT "
                "weights file (nothing is downloaded)"
            )
        enc = DinoViTEncoder(
            cfg.encoder_weights if load_weights else None, cfg.dino_arch, img_size=cfg.image_size
        )
    if cfg.freeze_encoder:
        freeze(enc)
    return enc


def load_cnn_weights(enc: CNNEncoder, path: str | Path) -> None:
    """Load a pretrained :class:`CNNEncoder` state dict (a bare one, or under ``"encoder"``
    / ``"state_dict"``; the feature head may be absent when ``enc`` has none)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"encoder weights file not found: {path}")
    state = load_torch_file(path, what="CNN encoder weights file")
    for key in ("encoder", "state_dict"):
        if isinstance(state.get(key), dict):
            state = state[key]
            break
    if enc.to_features is None:
        state = {k: v for k, v in state.items() if not k.startswith("to_features.")}
    try:
        enc.load_state_dict(state)
    except RuntimeError as err:
        raise ValueError(f"{path} does not fit the CNN encoder of this config: {err}") from None


def freeze(module: nn.Module) -> nn.Module:
    """Stop gradients to ``module``'s parameters and keep it in eval mode (returns it)."""
    for p in module.parameters():
        p.requires_grad_(False)
    module.eval()
    module._frozen = True  # SparsePose.train() keeps frozen encoders in eval mode
    return module
