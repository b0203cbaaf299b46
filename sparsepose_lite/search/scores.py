"""Pairwise yaw scores: masked normalised cross-correlation of polar ground warps over every
circular shift, maximised over small moves of one view's grid centre.

``T[a, b, s]`` scores the hypothesis that view b's yaw minus view a's is ``s * 360 / NA``
degrees (:mod:`sparsepose_lite.search.polar` for the frames). The NCC of the two warps is
computed over the samples valid in both (on the ground, inside both images, off the object) for
all NA shifts at once with FFTs along the angle axis (6 circular correlations: the overlap, the
two sums, the two sums of squares and the cross term).

The centres come from one frame each and are off by a few centimetres; a centre that is off by
``d`` turns a ring of radius ``r`` by up to ``d / r`` radians, which at the inner rings is more
than the yaw resolution. So view b's grid is laid at ``n x n`` offsets around its centre, and
each pair keeps the best: any common ground point will do as the centre, so the search over b's
offsets finds the one that matches a's grid (``docs/learnability.md``, section 17).

>>> import math
>>> torch.manual_seed(0)  # doctest: +ELLIPSIS
<torch._C.Generator object at ...>
>>> a = torch.rand(24, 180)
>>> b = torch.roll(a, shifts=-40, dims=1)  # b[k] = a[k + 40]: yaw_b - yaw_a = 40 bins
>>> s = circular_ncc(a, torch.ones_like(a), b, torch.ones_like(b))
>>> int(s.argmax()), round(float(s.max()), 4)
(40, 1.0)
"""

from __future__ import annotations

import torch

__all__ = ["MIN_STD", "circular_ncc", "offset_grid", "pairwise_yaw_scores"]

#: A shift whose samples in common vary less than this (standard deviation, in gray levels of
#: [0, 1]) in either view scores -1: a ground of one colour has no yaw, and the NCC of nearly
#: constant samples is rounding noise over rounding noise (values in the thousands were seen
#: on one-colour backgrounds). Textured ground varies by 0.06 to 0.13 (the synthetic world's
#: held-out views); no pose of those changes with this floor.
MIN_STD = 0.01


def _xcorr(A: torch.Tensor, B: torch.Tensor) -> torch.Tensor:
    """``out[..., s] = sum_r sum_k A[..., r, k + s] B[..., r, k]`` (circular in k)."""
    n = A.shape[-1]
    fa, fb = torch.fft.rfft(A, dim=-1), torch.fft.rfft(B, dim=-1)
    return torch.fft.irfft(fa * torch.conj(fb), n=n, dim=-1).sum(-2)


def circular_ncc(
    A: torch.Tensor, WA: torch.Tensor, B: torch.Tensor, WB: torch.Tensor, min_overlap: float = 30.0
) -> torch.Tensor:
    """Masked NCC of ``A`` shifted by ``s`` against ``B``, for every shift ``s``.

    Args:
        A, B: ``(..., NR, NA)`` polar warps (broadcastable against each other); values where
            their weight is 0 are ignored.
        WA, WB: ``(..., NR, NA)`` validity weights in [0, 1].
        min_overlap: shifts with fewer valid samples in common score -1.

    Returns:
        ``(..., NA)``: ``score[s] = NCC(A[:, k + s], B[:, k])``, in [-1, 1].
    """
    a, b = A * WA, B * WB
    n = _xcorr(WA, WB)
    sa, sb = _xcorr(a, WB), _xcorr(WA, b)
    saa, sbb = _xcorr(a * A, WB), _xcorr(WA, b * B)
    sab = _xcorr(a, b)
    m = n.clamp_min(1.0)
    cov = sab - sa * sb / m
    var_a = (saa - sa * sa / m).clamp_min(0)
    var_b = (sbb - sb * sb / m).clamp_min(0)
    ncc = cov / (var_a * var_b).sqrt().clamp_min(1e-8)
    return torch.where(n >= min_overlap, ncc, torch.full_like(ncc, -1.0))


def offset_grid(n: int, step: float, dtype=torch.float64) -> torch.Tensor:
    """``((2n+1)^2, 2)`` ground-plane offsets ``(dx, dy)`` on a square grid of spacing ``step``.

    >>> offset_grid(1, 0.5).tolist()[:3]
    [[-0.5, -0.5], [-0.5, 0.0], [-0.5, 0.5]]
    """
    r = torch.arange(-n, n + 1, dtype=dtype) * step
    return torch.cartesian_prod(r, r)


def pairwise_yaw_scores(
    centre_warps: tuple[torch.Tensor, torch.Tensor],
    offset_warps: tuple[torch.Tensor, torch.Tensor],
    min_overlap: float = 30.0,
    min_std: float = MIN_STD,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``T[a, b, s]`` for every ordered pair of views, and the offset of b that gave it.

    The same NCC as :func:`circular_ncc`, for all pairs and offsets at once: every circular
    correlation summed over the radii is one inverse FFT of the radius-summed products of the
    two warps' FFTs, so each warp is transformed once.

    Args:
        centre_warps: ``(values, valid)``, each ``(C, NR, NA)``: every view's warp at its
            centre (values 0 where invalid).
        offset_warps: ``(values, valid)``, each ``(C, O, NR, NA)``: every view's warp at O
            offsets of its centre.
        min_overlap: see :func:`circular_ncc`.
        min_std: shifts where either view's samples in common vary less score -1
            (:data:`MIN_STD`).

    Returns:
        ``scores (C, C, NA)`` (the diagonal is -1) and ``best_offset (C, C, NA)`` (the index of
        b's offset that scored best at each shift).
    """
    A, WA = centre_warps
    B, WB = offset_warps
    n_ang = A.shape[-1]
    a = A * WA
    b = B * WB
    fa = {k: torch.fft.rfft(x, dim=-1) for k, x in (("w", WA), ("v", a), ("vv", a * A))}
    fb = {k: torch.conj(torch.fft.rfft(x, dim=-1)) for k, x in (("w", WB), ("v", b), ("vv", b * B))}

    def xc(ka: str, kb: str) -> torch.Tensor:  # (C_a, C_b, O, NA)
        return torch.fft.irfft(torch.einsum("arf,borf->abof", fa[ka], fb[kb]), n=n_ang, dim=-1)

    n, sa, sb = xc("w", "w"), xc("v", "w"), xc("w", "v")
    saa, sbb, sab = xc("vv", "w"), xc("w", "vv"), xc("v", "v")
    m = n.clamp_min(1.0)
    cov = sab - sa * sb / m
    var_a, var_b = (saa - sa * sa / m).clamp_min(0), (sbb - sb * sb / m).clamp_min(0)
    ok = (n >= min_overlap) & (torch.minimum(var_a, var_b) >= m * min_std**2)
    ncc = torch.where(ok, cov / (var_a * var_b).sqrt().clamp_min(1e-8), torch.full_like(n, -1.0))
    scores, best = ncc.max(dim=2)
    eye = torch.eye(A.shape[0], dtype=torch.bool)
    scores[eye] = -1.0
    return scores, best
