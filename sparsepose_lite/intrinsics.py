"""Pinhole intrinsics ``K``: built from focal lengths and a principal point, and followed
exactly through a crop and resize (``docs/conventions.md``, "Pixel grid": OpenCV's pixel
centres at integers). Both are importable from :mod:`sparsepose_lite.cameras` too."""

from __future__ import annotations

import torch

from ._checks import as_tensor, check_shape

__all__ = ["intrinsics_matrix", "crop_resize_intrinsics"]


def intrinsics_matrix(
    fx: torch.Tensor | float,
    fy: torch.Tensor | float,
    cx: torch.Tensor | float,
    cy: torch.Tensor | float,
) -> torch.Tensor:
    """``K (..., 3, 3)`` from focal lengths and principal point in pixels."""
    fx, fy, cx, cy = torch.broadcast_tensors(*(as_tensor(v, "K entry") for v in (fx, fy, cx, cy)))
    K = torch.zeros(*fx.shape, 3, 3, dtype=fx.dtype, device=fx.device)
    K[..., 0, 0], K[..., 1, 1], K[..., 0, 2], K[..., 1, 2], K[..., 2, 2] = fx, fy, cx, cy, 1.0
    return K


def crop_resize_intrinsics(
    K: torch.Tensor, box: torch.Tensor, out_size: tuple[int, int]
) -> torch.Tensor:
    """Intrinsics after cropping the box ``(x0, y0, x1, y1)`` and resizing it to ``(H, W)``.

    The box is in continuous pixel-edge coordinates: a crop of pixels ``x0 .. x1-1`` is the box
    ``(x0, y0, x1, y1)``. With OpenCV's pixel centres at integers, a pixel centre ``u`` maps to
    ``(u + 0.5 - x0) * W / (x1 - x0) - 0.5``, which is what ``torch.nn.functional.interpolate``
    with ``align_corners=False`` (and ``torchvision``/``kornia`` crops) does to image content.

    Args:
        K: ``(..., 3, 3)``.
        box: ``(..., 4)``.
        out_size: ``(H, W)`` of the resized crop.
    """
    K = as_tensor(K, "K")
    check_shape(K, "K", (3, 3))
    box = as_tensor(box, "box", dtype=K.dtype)
    check_shape(box, "box", (4,))
    H, W = out_size
    sx = W / (box[..., 2] - box[..., 0])
    sy = H / (box[..., 3] - box[..., 1])
    out = K.clone()
    out[..., 0, 0] = K[..., 0, 0] * sx
    out[..., 0, 1] = K[..., 0, 1] * sx
    out[..., 1, 1] = K[..., 1, 1] * sy
    out[..., 0, 2] = (K[..., 0, 2] + 0.5 - box[..., 0]) * sx - 0.5
    out[..., 1, 2] = (K[..., 1, 2] + 0.5 - box[..., 1]) * sy - 0.5
    return out
