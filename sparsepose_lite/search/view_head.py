"""The view-geometry head: what one full frame says about its own camera, for the ground warp.

A small CNN reads one full frame (square, ``image_size`` pixels, with two coordinate channels,
since *where* things are in the frame matters here) and the focal length, and predicts:

* ``up``: the world's up direction in the camera frame (gravity, ``R e_z``): from the ground's
  perspective, the backdrop's vertical edges and the upright object;
* ``foot_px`` and ``log_depth``: the object's **foot**, the point of the ground plane below the
  object's centre, as its pixel (a heat map over the 1/4-resolution feature map, read out by a
  soft arg-max) and ``log(depth / f)`` (image-intrinsic: an object of a given size looks
  ``f / depth`` pixels large);
* ``mask_logits``: which pixels show the object (it hides the ground behind it).

These are free labels of the synthetic world (:func:`view_targets`); the head is trained on the
train categories and scored on the held-out ones (``docs/learnability.md``, section 17).

>>> head = ViewGeometryHead(64)
>>> out = head(torch.rand(2, 3, 64, 64), torch.tensor([60.0, 70.0]))
>>> tuple(out["up"].shape), tuple(out["foot_px"].shape), tuple(out["mask_logits"].shape)
((2, 3), (2, 2), (2, 64, 64))
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from .._checks import check_shape

__all__ = ["ViewGeometryHead", "view_targets", "view_head_loss", "foot_in_camera"]


def _block(ci: int, co: int, stride: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(ci, co, 3, stride, 1, bias=False), nn.BatchNorm2d(co), nn.ReLU(inplace=True)
    )


class ViewGeometryHead(nn.Module):
    """Per-view up direction, foot pixel and depth, and object mask from one full frame.

    Args:
        image_size: the square input side S (a multiple of 32).
    """

    def __init__(self, image_size: int = 64) -> None:
        super().__init__()
        if image_size % 32:
            raise ValueError(f"image_size must be a multiple of 32, got {image_size}")
        self.image_size = S = int(image_size)
        self.res2 = nn.Sequential(_block(5, 24, 2), _block(24, 24, 1))  # 1/2
        self.res4 = nn.Sequential(_block(24, 48, 2), _block(48, 48, 1))  # 1/4
        self.res32 = nn.Sequential(_block(48, 64, 2), _block(64, 64, 1), _block(64, 96, 2),
                                  _block(96, 128, 2))  # 1/32  # fmt: skip
        n = S // 32
        self.globals = nn.Sequential(nn.Linear(128 * n * n + 1, 256), nn.ReLU(), nn.Linear(256, 4))
        self.heat = nn.Sequential(_block(48 + 1, 32, 1), nn.Conv2d(32, 1, 1))
        self.mask_quarter = _block(48, 32, 1)
        self.mask_half = nn.Sequential(_block(32 + 24, 24, 1), nn.Conv2d(24, 1, 1))

    def forward(self, images: torch.Tensor, focal: torch.Tensor) -> dict[str, torch.Tensor]:
        """Predict each view's geometry.

        Args:
            images: ``(N, 3, S, S)`` float RGB in [0, 1], full frames.
            focal: ``(N,)`` focal length in pixels of those images.

        Returns:
            ``up (N, 3)`` (unit), ``foot_px (N, 2)`` (pixels, OpenCV grid), ``log_depth (N,)``
            (``log(depth / focal)`` of the foot), ``mask_logits (N, S, S)``.
        """
        check_shape(images, "images", (3, self.image_size, self.image_size), min_dims=1)
        N, _, H, W = images.shape
        ys, xs = torch.meshgrid(
            torch.linspace(-1, 1, H, device=images.device, dtype=images.dtype),
            torch.linspace(-1, 1, W, device=images.device, dtype=images.dtype),
            indexing="ij",
        )
        x = torch.cat([images, xs.expand(N, 1, H, W), ys.expand(N, 1, H, W)], 1)
        h2 = self.res2(x)
        h4 = self.res4(h2)
        d = self.res32(h4)
        g = self.globals(
            torch.cat([d.flatten(1), (focal.to(x.dtype) / self.image_size)[:, None]], 1)
        )
        up = F.normalize(
            g[:, :3] + torch.tensor([0.0, -1.0, 0.0], dtype=x.dtype, device=x.device), dim=-1
        )
        log_depth = g[:, 3] + math.log(2.0 / self.image_size)
        heat = self.heat(torch.cat([h4, F.interpolate(d[:, :1], size=h4.shape[-2:])], 1))[:, 0]
        p = torch.softmax(heat.flatten(1), -1).view_as(heat)
        cells = (torch.arange(heat.shape[-1], dtype=x.dtype, device=x.device) + 0.5) * (
            W / heat.shape[-1]
        ) - 0.5
        foot_px = torch.stack([(p.sum(1) * cells).sum(-1), (p.sum(2) * cells).sum(-1)], -1)
        m = F.interpolate(
            self.mask_quarter(h4), scale_factor=2, mode="bilinear", align_corners=False
        )
        m = self.mask_half(torch.cat([m, h2], 1))
        mask_logits = F.interpolate(m, size=(H, W), mode="bilinear", align_corners=False)[:, 0]
        return {"up": up, "foot_px": foot_px, "log_depth": log_depth, "mask_logits": mask_logits}


def foot_in_camera(foot_px: torch.Tensor, log_depth: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """The foot point in camera coordinates ``(N, 3)`` from its pixel ``(N, 2)``, ``log(depth /
    f)`` ``(N,)`` and the intrinsics ``K (N, 3, 3)``.

    >>> K = torch.tensor([[[50.0, 0, 31.5], [0, 50.0, 31.5], [0, 0, 1]]])
    >>> foot_in_camera(torch.tensor([[41.5, 31.5]]), torch.tensor([math.log(2.0 / 50)]), K)
    tensor([[0.4000, 0.0000, 2.0000]])
    """
    K = K.to(foot_px.dtype)
    z = torch.exp(log_depth) * K[:, 0, 0]
    x = (foot_px[:, 0] - K[:, 0, 2]) / K[:, 0, 0] * z
    y = (foot_px[:, 1] - K[:, 1, 2]) / K[:, 1, 1] * z
    return torch.stack([x, y, z], -1)


def view_targets(
    K: torch.Tensor, R: torch.Tensor, t: torch.Tensor, ground_z: float | torch.Tensor
) -> dict[str, torch.Tensor]:
    """The head's labels for views of world scenes whose object stands on ``z = ground_z`` (one
    height, or one per view ``(N,)``) with its centre on the z axis: ``up``, ``foot_px``,
    ``log_depth`` (as predicted) and ``foot`` (camera frame).

    >>> from sparsepose_lite.cameras import look_at
    >>> R, t = look_at(torch.tensor([[0.0, -2.0, 0.0]]), torch.zeros(1, 3))
    >>> K = torch.tensor([[[50.0, 0, 31.5], [0, 50.0, 31.5], [0, 0, 1]]])
    >>> y = view_targets(K, R, t, ground_z=-0.5)
    >>> y["up"].tolist(), y["foot_px"].tolist()  # looking horizontally: up is -y; foot below
    ([[0.0, -1.0, 0.0]], [[31.5, 44.0]])
    """
    R, t, K = R.double(), t.double(), K.double()
    gz = torch.as_tensor(ground_z, dtype=R.dtype).expand(R.shape[0])
    foot = R[:, :, 2] * gz[:, None] + t
    uvw = torch.einsum("nij,nj->ni", K, foot)
    return {
        "up": R[:, :, 2].float(),
        "foot_px": (uvw[:, :2] / uvw[:, 2:]).float(),
        "log_depth": torch.log(foot[:, 2] / K[:, 0, 0]).float(),
        "foot": foot.float(),
    }


def view_head_loss(
    out: dict[str, torch.Tensor], targets: dict[str, torch.Tensor], mask: torch.Tensor
) -> tuple[torch.Tensor, dict[str, float]]:
    """The head's training loss and its parts (for the log).

    ``300 (1 - cos(up))`` (a squared angle in radians, times 150), ``0.3 |foot error|_1`` in
    64-px pixels, ``10 (log-depth error)^2`` and ``5 BCE(mask)``: weights that make each part
    about 1 at the start of training.

    Args:
        out: :class:`ViewGeometryHead`'s output.
        targets: :func:`view_targets`'s.
        mask: ``(N, S, S)`` the object masks (0/1).
    """
    scale = 64.0 / out["mask_logits"].shape[-1]
    parts = {
        "up": 300 * (1 - (out["up"] * targets["up"]).sum(-1)).mean(),
        "foot": 0.3 * ((out["foot_px"] - targets["foot_px"]) * scale).abs().sum(-1).mean(),
        "depth": 10 * (out["log_depth"] - targets["log_depth"]).pow(2).mean(),
        "mask": 5
        * F.binary_cross_entropy_with_logits(out["mask_logits"], mask.to(out["mask_logits"])),
    }
    return sum(parts.values()), {k: float(v.detach()) for k, v in parts.items()}
