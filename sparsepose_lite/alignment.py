"""Similarity alignment of point sets (Umeyama, TPAMI 1991).

Used by the camera-centre metric: predicted centres are aligned to ground truth by the
similarity ``x -> s R x + t`` that minimizes ``sum_i w_i ||dst_i - (s R src_i + t)||^2``.

>>> import torch
>>> src = torch.tensor([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
>>> dst = 2.0 * src + torch.tensor([1.0, 2.0, 3.0])
>>> s, R, t = umeyama(src, dst)
>>> round(float(s), 4), torch.allclose(R, torch.eye(3), atol=1e-5), t.round(decimals=4).tolist()
(2.0, True, [1.0, 2.0, 3.0])
"""

from __future__ import annotations

import torch

from ._checks import as_tensor, check_finite, check_shape

__all__ = ["umeyama", "apply_similarity"]


def umeyama(
    src: torch.Tensor,
    dst: torch.Tensor,
    weights: torch.Tensor | None = None,
    with_scale: bool = True,
    eps: float = 1e-12,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Least-squares similarity (or rigid) transform taking ``src`` onto ``dst``.

    Args:
        src: ``(..., N, 3)`` points.
        dst: ``(..., N, 3)`` corresponding points.
        weights: optional ``(..., N)`` non-negative weights (a bool mask works: False = ignore).
        with_scale: estimate ``s``; otherwise ``s = 1`` (rigid).
        eps: guards the division by the source variance (all ``src`` points equal gives ``s = 0``
            and ``t`` = the ``dst`` centroid: the best constant prediction).

    Returns:
        ``s (...)``, ``R (..., 3, 3)`` (a proper rotation, det +1), ``t (..., 3)`` with
        ``dst ~ s * src @ R^T + t``.
    """
    src = as_tensor(src, "src")
    dst = as_tensor(dst, "dst", dtype=src.dtype)
    check_shape(src, "src", (-1, 3))
    check_shape(dst, "dst", (-1, 3))
    if src.shape[-2] != dst.shape[-2]:
        raise ValueError(f"src {tuple(src.shape)} and dst {tuple(dst.shape)}: different N")
    check_finite(src, "src")
    check_finite(dst, "dst")
    if weights is None:
        w = torch.ones(src.shape[:-1], dtype=src.dtype, device=src.device)
    else:
        w = torch.as_tensor(weights, device=src.device).to(src.dtype)
        if w.shape != src.shape[:-1]:
            raise ValueError(
                f"weights: expected shape {tuple(src.shape[:-1])}, got {tuple(w.shape)}"
            )
    wsum = w.sum(-1, keepdim=True)
    if (wsum <= 0).any():
        raise ValueError("umeyama: every set needs at least one point with positive weight")
    wn = (w / wsum)[..., None]  # (..., N, 1)
    mu_s = (wn * src).sum(-2)
    mu_d = (wn * dst).sum(-2)
    xs = src - mu_s[..., None, :]
    xd = dst - mu_d[..., None, :]
    cov = (wn * xd).transpose(-1, -2) @ xs  # (..., 3, 3) = sum w dst src^T
    U, S, Vh = torch.linalg.svd(cov)
    d = torch.sign(torch.linalg.det(U) * torch.linalg.det(Vh))
    d = torch.where(d == 0, torch.ones_like(d), d)
    D = torch.ones(*d.shape, 3, dtype=src.dtype, device=src.device)
    D[..., 2] = d
    R = U @ (D[..., None] * Vh)
    if with_scale:
        var_s = (wn[..., 0] * (xs**2).sum(-1)).sum(-1)
        s = (S * D).sum(-1) / var_s.clamp_min(eps)
        s = torch.where(var_s > eps, s, torch.zeros_like(s))
    else:
        s = torch.ones(src.shape[:-2], dtype=src.dtype, device=src.device)
    t = mu_d - s[..., None] * (R @ mu_s[..., None])[..., 0]
    return s, R, t


def apply_similarity(
    s: torch.Tensor, R: torch.Tensor, t: torch.Tensor, x: torch.Tensor
) -> torch.Tensor:
    """``s R x + t`` for points ``x (..., N, 3)``."""
    s = torch.as_tensor(s, dtype=x.dtype, device=x.device)
    return s[..., None, None] * (x @ R.transpose(-1, -2)) + t[..., None, :]
