r"""Losses: Barron's general and adaptive robust loss, and the SparsePose pose loss.

**Barron's general loss** ("A General and Adaptive Robust Loss Function", CVPR 2019):

.. math::
    \rho(x, \alpha, c) = \frac{|\alpha - 2|}{\alpha}
        \left( \left( \frac{(x/c)^2}{|\alpha - 2|} + 1 \right)^{\alpha/2} - 1 \right)

with the limits alpha = 2: L2 ``x^2/2c^2``; alpha = 1: pseudo-Huber/Charbonnier
``sqrt((x/c)^2 + 1) - 1``; alpha = 0: Cauchy ``log((x/c)^2/2 + 1)``; alpha = -2:
Geman-McClure ``2 (x/c)^2 / ((x/c)^2 + 4)``; alpha -> -inf: Welsch ``1 - exp(-(x/c)^2/2)``.

**The adaptive loss** makes alpha and c learnable by minimising the negative log-likelihood of
the density ``p(x | alpha, c) = exp(-rho(x, alpha, c)) / (c Z(alpha))``:
``nll = rho(x, alpha, c) + log c + log Z(alpha)``, which stops the trivial solution (a huge c
or a very negative alpha) that minimising rho alone would reach. The density exists for
alpha >= 0, so alpha lives in a range inside ``[0, 4]`` (default ``(0.001, 1.999)``).

``Z(alpha) = \int exp(-rho(x, alpha, 1)) dx`` has no closed form. Barron precomputes it on a
grid and interpolates a spline; here :func:`log_partition_table` integrates it numerically
(float64, the substitution ``x = tan(theta)`` maps the real line to ``(-pi/2, pi/2)`` so the
Cauchy tails of alpha = 0 are integrated exactly, composite Simpson rule) on 513 values of
alpha in ``[0, 4]`` once per process, and :func:`log_partition` interpolates it linearly (so it
is differentiable in alpha). Checked values: ``Z(2) = sqrt(2 pi)``, ``Z(0) = pi sqrt(2)``,
``Z(1) = 2 e K_1(1)``.

Example:
    >>> x = torch.tensor([0.0, 1.0, 3.0])
    >>> general_robust_loss(x, torch.tensor(2.0), torch.tensor(1.0))  # L2: x^2 / 2
    tensor([0.0000, 0.5000, 4.5000])
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping

import torch
from torch import nn

from .config import SparsePoseConfig
from .initializer import free_cameras


def general_robust_loss(
    x: torch.Tensor, alpha: torch.Tensor | float, scale: torch.Tensor | float
) -> torch.Tensor:
    """Barron's ``rho(x, alpha, c)``, elementwise, with its limits at 0, 2 and +-inf.

    Args:
        x: residuals, any shape.
        alpha: shape parameter, broadcastable with ``x`` (``-inf`` allowed).
        scale: ``c > 0``, broadcastable with ``x``.

    Returns:
        ``rho`` with ``x``'s shape (broadcast).
    """
    x = torch.as_tensor(x)
    alpha = torch.as_tensor(alpha, dtype=x.dtype, device=x.device)
    scale = torch.as_tensor(scale, dtype=x.dtype, device=x.device)
    if (scale <= 0).any():
        raise ValueError("scale must be > 0")
    alpha, x = torch.broadcast_tensors(alpha, x)
    sq = (x / scale) ** 2
    eps = torch.finfo(x.dtype).eps
    # general case, away from the singular values 0 and 2 (the limits are taken below)
    # (infinite alphas take a finite stand-in here, so no NaN leaks into gradients of where)
    a_safe = torch.where(alpha >= 0, alpha.clamp_min(eps), alpha.clamp_max(-eps))
    a_safe = torch.where(torch.isinf(alpha), torch.full_like(alpha, -1.0), a_safe)
    beta = torch.clamp((a_safe - 2.0).abs(), min=eps)
    general = (beta / a_safe) * torch.expm1(0.5 * a_safe * torch.log1p(sq / beta))
    out = torch.where(alpha == 2.0, 0.5 * sq, general)
    out = torch.where(alpha == 0.0, torch.log1p(0.5 * sq), out)
    out = torch.where(alpha == -math.inf, -torch.expm1(-0.5 * sq), out)
    # the +inf branch overflows for large x: feed it a safe input where it is not selected, so
    # the unselected inf never meets a zero gradient in backward (0 * inf = NaN)
    is_inf = alpha == math.inf
    out = torch.where(is_inf, torch.expm1(0.5 * torch.where(is_inf, sq, torch.zeros_like(sq))), out)
    return out


@functools.lru_cache(maxsize=4)
def log_partition_table(
    n_alpha: int = 513, n_theta: int = 4001, alpha_max: float = 4.0
) -> tuple[torch.Tensor, torch.Tensor]:
    """``log Z(alpha)`` on an even grid of alpha in ``[0, alpha_max]``, by numerical integration.

    ``Z(alpha) = 2 \\int_0^{pi/2} exp(-rho(tan(theta), alpha, 1)) sec^2(theta) d theta``,
    composite Simpson rule on ``n_theta`` (odd) nodes, float64. Cached per process (~0.3 s).

    Returns:
        ``alphas (n_alpha,)`` and ``log_z (n_alpha,)``, both float64.
    """
    if n_theta % 2 == 0:
        raise ValueError("n_theta must be odd (Simpson's rule)")
    alphas = torch.linspace(0.0, alpha_max, n_alpha, dtype=torch.float64)
    theta = torch.linspace(0.0, math.pi / 2, n_theta, dtype=torch.float64)
    x = torch.tan(theta[:-1])  # the end point pi/2 (x = inf) contributes 2 at alpha = 0, else 0
    sec2 = 1.0 + x**2
    weights = torch.ones(n_theta, dtype=torch.float64)
    weights[1:-1:2], weights[2:-1:2] = 4.0, 2.0
    h = theta[1] - theta[0]
    log_z = torch.empty(n_alpha, dtype=torch.float64)
    # limit of the integrand at theta = pi/2: exp(-rho) ~ 2/x^2 for alpha = 0, 0 for alpha > 0
    end = torch.where(alphas == 0.0, 2.0, 0.0).to(torch.float64)
    for i in range(0, n_alpha, 64):  # vectorized over chunks of alphas (~10 MB each)
        a = alphas[i : i + 64, None]
        f = torch.exp(-general_robust_loss(x[None, :], a, 1.0)) * sec2
        f = torch.cat([f, end[i : i + 64, None]], dim=1)
        log_z[i : i + 64] = torch.log(2.0 * (f * weights).sum(1) * h / 3.0)
    return alphas, log_z


def log_partition(alpha: torch.Tensor) -> torch.Tensor:
    """``log Z(alpha)`` for alpha in ``[0, 4]``, linear interpolation of the table.

    Differentiable in ``alpha`` (piecewise-constant gradient).
    """
    alphas, log_z = log_partition_table()
    if (alpha < 0).any() or (alpha > float(alphas[-1])).any():
        raise ValueError(f"log_partition: alpha must lie in [0, {float(alphas[-1])}]")
    alphas = alphas.to(alpha.device, alpha.dtype)
    log_z = log_z.to(alpha.device, alpha.dtype)
    step = alphas[1] - alphas[0]
    pos = (alpha / step).clamp(0, len(alphas) - 1 - 1e-6)
    idx = pos.detach().floor().long()
    frac = pos - idx.to(alpha.dtype)
    return log_z[idx] * (1 - frac) + log_z[idx + 1] * frac


class AdaptiveRobustLoss(nn.Module):
    """Barron's adaptive loss for one kind of residual: learnable shape alpha and scale c.

    ``alpha = lo + (hi - lo) * sigmoid(a)``, ``c = c_min + softplus(s)``, initialised at the
    middle of the alpha range and at ``scale_init``. Add its parameters to the optimiser (they
    are part of :class:`~sparsepose_lite.model.SparsePose`'s ``loss_fn``).

    Args:
        alpha_range: ``(lo, hi)`` inside ``[0, 4]``.
        scale_init: initial c, or ``"auto"``: c is set to the median of the first residuals
            :meth:`init_scale_from` sees in training mode (averaged over DDP ranks), once; the
            flag is a buffer, so a resumed or loaded model is not re-initialised. A fixed c far
            above the residuals puts every residual in the kernel's quadratic regime, and c
            moves only about ``lr`` per Adam step in its softplus parametrisation.
        scale_min: smallest c.

    >>> loss = AdaptiveRobustLoss()
    >>> nll = loss(torch.zeros(3))  # residual 0: log c + log Z(alpha)
    >>> bool(torch.allclose(nll, nll[0]))
    True
    """

    def __init__(
        self,
        alpha_range: tuple[float, float] = (0.001, 1.999),
        scale_init: float | str = 1.0,
        scale_min: float = 1e-3,
    ) -> None:
        super().__init__()
        self.lo, self.hi = alpha_range
        self.scale_min = scale_min
        self.alpha_latent = nn.Parameter(torch.zeros(()))
        auto = scale_init == "auto"
        self.scale_latent = nn.Parameter(torch.zeros(()))
        self._set_scale(1.0 if auto else float(scale_init))
        self.register_buffer("scale_pending", torch.tensor(auto))

    def _set_scale(self, c: float) -> None:
        s0 = max(c - self.scale_min, 1e-6)
        with torch.no_grad():
            self.scale_latent.fill_(math.log(math.expm1(s0)))

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        # checkpoints from before scale_init="auto" carry no flag: their c is final
        state_dict.setdefault(prefix + "scale_pending", torch.tensor(False))
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    def init_scale_from(self, x: torch.Tensor) -> None:
        """With ``scale_init="auto"``, in training mode, the first call sets c to the median of
        the residuals ``x`` (any shape; pass only real entries). Later calls do nothing."""
        if not (self.training and bool(self.scale_pending)) or x.numel() == 0:
            return
        c = x.detach().abs().median().to(torch.float64).reshape(1)
        if torch.distributed.is_available() and torch.distributed.is_initialized():
            c = c.to(self.scale_latent.device, torch.float32)
            torch.distributed.all_reduce(c)
            c = c / torch.distributed.get_world_size()
        self._set_scale(max(float(c), 2 * self.scale_min))
        self.scale_pending.fill_(False)

    @property
    def alpha(self) -> torch.Tensor:
        return self.lo + (self.hi - self.lo) * torch.sigmoid(self.alpha_latent)

    @property
    def scale(self) -> torch.Tensor:
        return self.scale_min + nn.functional.softplus(self.scale_latent)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Elementwise negative log-likelihood ``rho(x, alpha, c) + log c + log Z(alpha)``."""
        alpha, scale = self.alpha.to(x.dtype), self.scale.to(x.dtype)
        return general_robust_loss(x, alpha, scale) + torch.log(scale) + log_partition(alpha)


def rotation_residual(
    R: torch.Tensor, R_gt: torch.Tensor, kind: str = "quaternion"
) -> torch.Tensor:
    """Per-camera rotation error ``(...)`` of ``R, R_gt (..., 3, 3)``.

    ``"frobenius"``: ``||R R_gt^T - I||_F`` (= ``2 sqrt(2) sin(theta/2)``).
    ``"quaternion"``: ``min(||q - q_gt||, ||q + q_gt||)`` of the unit quaternions, computed from
    the matrices (``= sqrt(2 - 2 cos(theta/2))``, the same for q and -q), so it needs no
    matrix-to-quaternion branch and is defined for refined matrices too.
    """
    rel = R @ R_gt.transpose(-1, -2)
    eps = 1e-12 if R.dtype == torch.float64 else 1e-8
    if kind == "frobenius":
        eye = torch.eye(3, dtype=R.dtype, device=R.device)
        return torch.sqrt(((rel - eye) ** 2).sum((-2, -1)) + eps)
    if kind == "quaternion":
        trace = rel.diagonal(dim1=-2, dim2=-1).sum(-1)
        cos_half = torch.sqrt(((1.0 + trace) / 4.0).clamp(min=eps, max=1.0))
        return torch.sqrt((2.0 - 2.0 * cos_half).clamp_min(0.0) + eps)
    raise ValueError(f"kind must be 'frobenius' or 'quaternion', got {kind!r}")


def translation_residual(
    t: torch.Tensor, t_gt: torch.Tensor, kind: str = "squared"
) -> torch.Tensor:
    """``||t - t_gt||^2`` (``"squared"``, the paper's formula) or ``||t - t_gt||`` (``"l2"``)."""
    sq = ((t - t_gt) ** 2).sum(-1)
    if kind == "squared":
        return sq
    if kind == "l2":
        return torch.sqrt(sq + (1e-12 if t.dtype == torch.float64 else 1e-8))
    raise ValueError(f"kind must be 'squared' or 'l2', got {kind!r}")


def masked_mean(x: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Mean of ``x`` over entries with ``weight`` > 0 (weights 0/1)."""
    w = weight.to(x.dtype)
    return (x * w).sum() / w.sum().clamp_min(1.0)


class SparsePoseLoss(nn.Module):
    """The training loss of the paper (Sec. 3.2):
    ``E_i sum_{k in {0, T}} d(rot_res(R_i^k, R_i^gt)) + d(trans_res(t_i^k, t_i^gt))``.

    ``d`` is Barron's adaptive loss (one per residual kind) or, with ``robust_loss=False``
    (ablation 6), the identity. Averaged over real cameras i >= 1 (camera 0 is fixed to the
    identity, padded cameras are masked out). With ``loss_on_all_steps`` (a departure) every
    refinement step is a term, not only the last one.

    Call ``loss_fn(out, batch) -> (loss, logs)`` with the model output and the batch dict
    (``R (B, C, 3, 3)``, ``t (B, C, 3)``, ``mask (B, C)``); ``logs`` holds floats: the total,
    the per-stage residuals and mean rotation errors in degrees, and alpha and c.
    """

    def __init__(self, cfg: SparsePoseConfig) -> None:
        super().__init__()
        self.cfg = cfg
        if cfg.robust_loss:
            kw = dict(
                alpha_range=cfg.robust_alpha_range,
                scale_init=cfg.robust_scale_init,
                scale_min=cfg.robust_scale_min,
            )
            self.rot_kernel: nn.Module = AdaptiveRobustLoss(**kw)
            self.trans_kernel: nn.Module = AdaptiveRobustLoss(**kw)
        else:
            self.rot_kernel = self.trans_kernel = nn.Identity()

    def stage_terms(self, R, t, R_gt, t_gt, free) -> tuple[torch.Tensor, torch.Tensor]:
        rot = rotation_residual(R, R_gt, self.cfg.rotation_loss)
        trans = translation_residual(t, t_gt, self.cfg.translation_residual)
        if self.cfg.robust_loss:  # scale_init="auto": set c from the first residuals
            self.rot_kernel.init_scale_from(rot[free > 0])
            self.trans_kernel.init_scale_from(trans[free > 0])
        return masked_mean(self.rot_kernel(rot), free), masked_mean(self.trans_kernel(trans), free)

    def forward(
        self, out: Mapping[str, torch.Tensor], batch: Mapping[str, torch.Tensor]
    ) -> tuple[torch.Tensor, dict[str, float]]:
        cfg = self.cfg
        R_gt, t_gt, mask = batch["R"], batch["t"], batch["mask"]
        free = free_cameras(mask)
        R_steps, t_steps = out["R_steps"], out["t_steps"]  # (T+1, B, C, ...)
        n = R_steps.shape[0]
        if cfg.loss_on_all_steps:
            stages = list(range(n))
        else:
            stages = [0] if n == 1 else [0, n - 1]
        total = R_steps.new_zeros(())
        logs: dict[str, float] = {}
        for k in stages:
            rot, trans = self.stage_terms(R_steps[k], t_steps[k], R_gt, t_gt, free)
            total = total + cfg.rotation_weight * rot + cfg.translation_weight * trans
            if k in (0, n - 1):
                name = "init" if k == 0 else "final"
                logs[f"rot_{name}"] = float(rot.detach())
                logs[f"trans_{name}"] = float(trans.detach())
        with torch.no_grad():
            for k, name in ((0, "init"), (n - 1, "final")):
                rel = R_steps[k] @ R_gt.transpose(-1, -2)
                cos = ((rel.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1, 1)
                logs[f"rot_deg_{name}"] = float(masked_mean(torch.rad2deg(torch.acos(cos)), free))
                logs[f"t_err_{name}"] = float(masked_mean((t_steps[k] - t_gt).norm(dim=-1), free))
            if cfg.robust_loss:
                logs["alpha_rot"], logs["scale_rot"] = (
                    float(self.rot_kernel.alpha),
                    float(self.rot_kernel.scale),
                )
                logs["alpha_trans"], logs["scale_trans"] = (
                    float(self.trans_kernel.alpha),
                    float(self.trans_kernel.scale),
                )
        logs["loss"] = float(total.detach())
        return total, logs
