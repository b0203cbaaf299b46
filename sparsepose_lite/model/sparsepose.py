"""``SparsePose``: the encoder, the initializer and the refiner together.

A trainer calls ``out = model(batch)`` and ``loss, logs = model.loss_fn(out, batch)`` with the
batch dict ``images (B, C, 3, H, W)`` (float RGB in [0, 1]), ``K (B, C, 3, 3)`` pixel intrinsics
of the ``(H, W)`` images, ``R (B, C, 3, 3)``, ``t (B, C, 3)`` canonical OpenCV world-to-camera
poses and ``mask (B, C)`` bool. Sequences with fewer views are padded and masked; padded views
are never encoded (only ``images[mask]`` goes through E_init), are ignored by the attention,
get identity poses and do not change any output of a real view.

The loss module (with the adaptive kernels' learnable alpha and c) is a submodule, so
``model.parameters()`` and ``model.state_dict()`` include it.

Example:
    >>> from sparsepose_lite.model.config import SparsePoseConfig
    >>> model = SparsePose(SparsePoseConfig(refine_steps=2, n_points=16))
    >>> B, C = 2, 3
    >>> K = torch.tensor([[60.0, 0, 31.5], [0, 60.0, 31.5], [0, 0, 1]]).expand(B, C, 3, 3)
    >>> out = model(torch.rand(B, C, 3, 64, 64), K, torch.ones(B, C, dtype=torch.bool))
    >>> tuple(out["R_steps"].shape), tuple(out["t"].shape)
    ((3, 2, 3, 3, 3), (2, 3, 3))
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torch import nn

from .config import SparsePoseConfig
from .encoders import build_encoder
from .initializer import PoseInitializer
from .losses import SparsePoseLoss
from .refiner import PoseRefiner


def check_inputs(images: torch.Tensor, K: torch.Tensor, mask: torch.Tensor) -> None:
    """Shape and content checks of a batch; ``ValueError`` naming the problem."""
    if images.dim() != 5 or images.shape[2] != 3:
        raise ValueError(f"images: expected shape (B, C, 3, H, W), got {tuple(images.shape)}")
    B, C = images.shape[:2]
    if K.shape != (B, C, 3, 3):
        raise ValueError(f"K: expected shape {(B, C, 3, 3)}, got {tuple(K.shape)}")
    if mask.shape != (B, C) or mask.dtype != torch.bool:
        raise ValueError(
            f"mask: expected a bool tensor of shape {(B, C)}, got {mask.dtype} {tuple(mask.shape)}"
        )
    if not bool(mask[:, 0].all()):
        raise ValueError("mask: view 0 (the reference camera) must be real in every sequence")
    if bool((mask.sum(1) < 2).any()):
        raise ValueError("each sequence needs at least 2 real views")


def check_start(R: torch.Tensor, t: torch.Tensor, mask: torch.Tensor) -> None:
    """Shape checks of starting poses for ``mask (B, C)``; ``ValueError`` naming the problem."""
    B, C = mask.shape
    if R.shape != (B, C, 3, 3) or t.shape != (B, C, 3):
        raise ValueError(
            f"start: expected R {(B, C, 3, 3)} and t {(B, C, 3)}, got {tuple(R.shape)} and "
            f"{tuple(t.shape)}"
        )


class SparsePose(nn.Module):
    """The two-stage SparsePose model (Sinha et al., CVPR 2023).

    Args:
        cfg: the model config (see :mod:`sparsepose_lite.model.config`).
        load_encoder_weights: read the DINO weights file named in ``cfg`` (False when a
            checkpoint provides every weight).
    """

    def __init__(self, cfg: SparsePoseConfig | None = None, load_encoder_weights: bool = True):
        super().__init__()
        self.cfg = cfg = cfg or SparsePoseConfig()
        self.encoder = build_encoder(cfg, load_weights=load_encoder_weights)
        self.initializer = PoseInitializer(
            self.encoder.global_dim,
            cfg.init_dim,
            cfg.init_layers,
            cfg.init_heads,
            cfg.init_ff_dim,
            cfg.init_mlp_hidden,
            cfg.init_mlp_layers,
            cfg.max_views,
            cfg.init_translation,
        )
        refine_dim = 3 if cfg.refine_features == "rgb" else self.encoder.feature_dim
        self.refiner = None if cfg.init_only else PoseRefiner(cfg, refine_dim)
        self.loss_fn = SparsePoseLoss(cfg)

    def train(self, mode: bool = True) -> SparsePose:
        super().train(mode)
        if getattr(self.encoder, "_frozen", False):
            self.encoder.eval()  # a frozen encoder stays in eval mode
        return self

    def refine_source(self, images: torch.Tensor, fmap: torch.Tensor | None) -> torch.Tensor:
        """What the refiner samples (``cfg.refine_features``): E_init's feature maps ``fmap
        (B, C, D, h, w)``, or the ``images (B, C, 3, H, W)`` themselves (ablation 5)."""
        return images if self.cfg.refine_features == "rgb" else fmap

    def encode(
        self, images: torch.Tensor, mask: torch.Tensor
    ) -> tuple[torch.Tensor | None, torch.Tensor]:
        """E_init on the real views only: ``feature maps (B, C, D, h, w)``, ``global (B, C, G)``
        (zeros at padded views)."""
        B, C = mask.shape
        if self.cfg.encoder_input == "paired":  # each view stacked with the reference view 0
            images = torch.cat([images, images[:, :1].expand_as(images)], dim=2)
        feats, glob = self.encoder(images[mask])
        gvec = glob.new_zeros(B, C, glob.shape[-1])
        gvec[mask] = glob
        fmap = None  # no feature head when nothing samples the map
        if feats is not None:
            fmap = feats.new_zeros(B, C, *feats.shape[1:])
            fmap[mask] = feats
        return fmap, gvec

    def forward(
        self,
        images: torch.Tensor | Mapping[str, torch.Tensor],
        K: torch.Tensor | None = None,
        mask: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
        start: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> dict[str, torch.Tensor]:
        """Predict canonical-frame poses.

        Args:
            images: ``(B, C, 3, H, W)`` float RGB in [0, 1], or the batch dict (then ``K`` and
                ``mask`` are taken from it).
            K: ``(B, C, 3, 3)`` pixel intrinsics of the ``(H, W)`` images.
            mask: ``(B, C)`` bool, True for real views; default all True.
            generator: random source of the refiner's sample points.
            start: optional ``(R (B, C, 3, 3), t (B, C, 3))`` canonical poses (camera 0 at the
                identity) for the refiner to start from instead of the initializer's estimate
                (a departure: the paper always starts from ``T_init``; poses from another stage,
                or perturbed true poses when the refiner is trained or studied alone). Step 0 of
                the output is then ``start`` and there is no ``q_init``.

        Returns:
            dict with ``R_init (B, C, 3, 3)``, ``t_init (B, C, 3)``, ``q_init (B, C, 4)``, the
            stacked steps ``R_steps (T+1, B, C, 3, 3)``, ``t_steps (T+1, B, C, 3)`` (index 0 is
            the initial estimate) and the final ``R``, ``t``. OpenCV world-to-camera, camera 0 at
            the identity.
        """
        if isinstance(images, Mapping):
            batch = images
            images, K = batch["images"], batch["K"]
            mask = batch.get("mask") if mask is None else mask
        if K is None:
            raise ValueError("K (B, C, 3, 3) pixel intrinsics are required")
        if mask is None:
            mask = torch.ones(images.shape[:2], dtype=torch.bool, device=images.device)
        check_inputs(images, K, mask)
        K = K.to(images.dtype)
        fmap, gvec = self.encode(images, mask)
        if start is None:
            R0, t0, q0 = self.initializer(gvec, mask)
        else:
            R0, t0 = (x.to(images.dtype) for x in start)
            check_start(R0, t0, mask)
            q0 = None
        R_list, t_list = [R0], [t0]
        if self.refiner is not None:
            source = self.refine_source(images, fmap)
            for R, t in self.refiner(source, K, tuple(images.shape[-2:]), mask, R0, t0, generator):
                R_list.append(R)
                t_list.append(t)
        R_steps, t_steps = torch.stack(R_list), torch.stack(t_list)
        out = {
            "R_init": R0,
            "t_init": t0,
            "R_steps": R_steps,
            "t_steps": t_steps,
            "R": R_steps[-1],
            "t": t_steps[-1],
        }
        if q0 is not None:
            out["q_init"] = q0
        return out
