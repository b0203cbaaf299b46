"""The iterative pose refiner (paper, Sec. 3.2), every step spelled out.

Each of T steps, from the current poses ``R^(k), t^(k)``:

1. **Sampling.** ``c`` = the least-squares intersection of the principal rays, ``r`` = the
   mean distance of the camera centres to ``c``; P points uniform in the ball ``B(c, r/2)``,
   drawn anew every step (:func:`ball_center_and_radius`, :func:`sample_ball`).
2. **Featurisation.** Project the points with ``K (R x + t)``; bilinearly sample each view's
   feature map there (``grid_sample``); points behind the camera or off the image get zero
   features and a validity flag 0 (:func:`sample_features`). Concatenate the feature, the flag
   and Fourier encodings ``gamma(x)``, ``gamma(R)``, ``gamma(t)``; one linear layer
   ``E_refine`` to 32 channels per point; flatten over the P points.
3. **Optimisation.** A linear projection to the token width (departure: the paper runs the
   transformer at width P * 32), ``T_refine`` across views with a skip, an LSTM cell whose state
   is carried across steps, and ``N_pose`` to ``dR`` (6D or axis-angle, initialised near the
   identity) and ``dt``: ``R <- R dR`` (right-multiplied), ``t <- t + dt``.

Camera 0 and padded cameras are never updated (camera 0 defines the canonical frame). The
sample points are probes: they are drawn from detached poses, while the projection itself is
differentiable in ``R`` and ``t``.

Example:
    >>> from sparsepose_lite.model.config import SparsePoseConfig
    >>> cfg = SparsePoseConfig(refine_steps=2, n_points=16)
    >>> ref = PoseRefiner(cfg, feature_dim=64)
    >>> B, C = 1, 3
    >>> K = torch.tensor([[60.0, 0, 31.5], [0, 60.0, 31.5], [0, 0, 1]]).expand(B, C, 3, 3)
    >>> R, t = torch.eye(3).expand(B, C, 3, 3), torch.zeros(B, C, 3)
    >>> mask = torch.ones(B, C, dtype=torch.bool)
    >>> steps = ref(torch.randn(B, C, 64, 16, 16), K, (64, 64), mask, R, t)
    >>> len(steps), tuple(steps[-1][0].shape)
    (2, (1, 3, 3, 3))
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..cameras import camera_centers, principal_ray_intersection
from ..encoding import fourier_encode, fourier_encoding_dim
from ..rotations import matrix_to_rotation_6d, rotation_6d_to_matrix
from .config import SparsePoseConfig
from .initializer import free_cameras
from .layers import MLP, ViewTransformer


def ball_center_and_radius(
    R: torch.Tensor, t: torch.Tensor, mask: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Centre ``c`` and radius ``r`` of the capture volume from the current poses.

    ``c`` is the least-squares intersection of the principal rays (regularised when the rays
    are parallel, so arbitrary predicted poses never fail); ``r`` is the mean distance from the
    real cameras' centres to ``c``.

    Args:
        R: ``(B, C, 3, 3)``; t: ``(B, C, 3)``; mask: ``(B, C)`` bool.

    Returns:
        ``c (B, 3)`` and ``r (B,)``.
    """
    dtype = R.dtype
    work = torch.float64 if dtype == torch.float64 else torch.float32  # (bf16 under autocast)
    R, t = R.to(work), t.to(work)
    c = principal_ray_intersection(R, t, mask=mask, degenerate="fallback")
    dist = (camera_centers(R, t) - c[:, None, :]).norm(dim=-1)  # (B, C)
    w = mask.to(dist.dtype)
    r = (dist * w).sum(-1) / w.sum(-1)
    return c.to(dtype), r.to(dtype)


def sample_ball(
    center: torch.Tensor, radius: torch.Tensor, n: int, generator: torch.Generator | None = None
) -> torch.Tensor:
    """``n`` points uniform in the ball ``B(center, radius)`` per batch element.

    Direction: a normalised Gaussian; distance: ``radius * u^(1/3)`` with ``u ~ U[0, 1]`` (the
    volume within distance ``s`` grows as ``s^3``), so the mean distance is ``3/4 radius``.

    Args:
        center: ``(B, 3)``; radius: ``(B,)``.
        n: points per ball.
        generator: for reproducible draws (on ``center``'s device).

    Returns:
        ``(B, n, 3)``.
    """
    B = center.shape[0]
    kw = dict(generator=generator, dtype=center.dtype, device=center.device)
    d = F.normalize(torch.randn(B, n, 3, **kw), dim=-1, eps=1e-12)
    s = torch.rand(B, n, 1, **kw).pow(1.0 / 3.0)
    return center[:, None, :] + d * s * radius[:, None, None]


def sample_features(
    feature_maps: torch.Tensor,
    points: torch.Tensor,
    K: torch.Tensor,
    R: torch.Tensor,
    t: torch.Tensor,
    image_hw: tuple[int, int],
) -> tuple[torch.Tensor, torch.Tensor]:
    """Bilinear samples of each view's feature map at the projections of shared 3D points.

    ``K`` is in pixels of the ``(H, W)`` image (OpenCV: the top-left pixel's centre is
    ``(0, 0)``). The feature map covers the same image extent at any resolution, so the
    pixel ``u`` maps to the normalised coordinate ``(2u + 1) / W - 1`` of ``grid_sample``
    with ``align_corners=False``.

    Args:
        feature_maps: ``(B, C, D, h, w)``.
        points: ``(B, P, 3)`` world (canonical-frame) points.
        K: ``(B, C, 3, 3)``; R: ``(B, C, 3, 3)``; t: ``(B, C, 3)``.
        image_hw: ``(H, W)`` of the images K refers to.

    Returns:
        ``features (B, C, P, D)`` (zero where invalid) and ``valid (B, C, P)`` bool (in front
        of the camera and inside the image).
    """
    B, C, D, h, w = feature_maps.shape
    H, W = image_hw
    K, R, t = (x.to(points.dtype) for x in (K, R, t))
    x_cam = torch.einsum("bcij,bpj->bcpi", R, points) + t[:, :, None, :]  # (B, C, P, 3)
    z = x_cam[..., 2]
    uv_h = torch.einsum("bcij,bcpj->bcpi", K, x_cam)
    uv = uv_h[..., :2] / z.clamp_min(1e-6)[..., None]
    size = torch.tensor([W, H], dtype=uv.dtype, device=uv.device)
    grid = (2.0 * uv + 1.0) / size - 1.0  # (B, C, P, 2), x then y
    valid = (z > 1e-6) & (grid.abs() <= 1.0).all(-1)
    grid = grid.clamp(-2.0, 2.0)  # off-image points: finite coordinates, zero samples
    sampled = F.grid_sample(
        feature_maps.reshape(B * C, D, h, w),
        grid.reshape(B * C, 1, -1, 2),
        mode="bilinear",
        padding_mode="zeros",
        align_corners=False,
    )  # (B*C, D, 1, P)
    sampled = sampled.reshape(B, C, D, -1).transpose(-1, -2)
    return sampled * valid[..., None].to(sampled.dtype), valid


class PoseRefiner(nn.Module):
    """T steps of sample - project - featurise - attend - LSTM - update.

    Args:
        cfg: the model config (refiner fields and ablation switches).
        feature_dim: D, channels of the feature maps the refiner samples.
    """

    def __init__(self, cfg: SparsePoseConfig, feature_dim: int) -> None:
        super().__init__()
        self.cfg = cfg
        enc = cfg.refine_positional_encoding
        self.freqs_point = cfg.n_freqs_point if enc == "fourier" else 0
        self.freqs_pose = cfg.n_freqs_pose if enc == "fourier" else 0
        # widths of gamma(x), gamma(R) (9 entries), gamma(t)
        pos_dim = fourier_encoding_dim(3, self.freqs_point) + fourier_encoding_dim(
            9 + 3, self.freqs_pose
        )
        self.e_refine = nn.Linear(feature_dim + 1 + pos_dim, cfg.point_dim)
        self.to_token = nn.Linear(cfg.n_points * cfg.point_dim, cfg.refine_dim)
        self.t_refine = ViewTransformer(
            cfg.refine_dim, cfg.refine_layers, cfg.refine_heads, cfg.refine_ff_dim
        )
        if cfg.refine_recurrence == "lstm":
            self.recurrent: nn.Module = nn.LSTMCell(cfg.refine_dim, cfg.lstm_dim)
        else:  # ablation (3): an MLP without state across steps
            self.recurrent = nn.Sequential(
                nn.Linear(cfg.refine_dim, cfg.lstm_dim),
                nn.GELU(),
                nn.Linear(cfg.lstm_dim, cfg.lstm_dim),
                nn.GELU(),
            )
        self.n_pose = MLP(cfg.lstm_dim, cfg.pose_mlp_hidden, cfg.pose_mlp_layers, 6 + 3)
        with torch.no_grad():  # updates start near the identity
            self.n_pose.last.weight.mul_(cfg.update_init_scale)
            self.n_pose.last.bias.zero_()
        self.register_buffer("identity_6d", matrix_to_rotation_6d(torch.eye(3)), persistent=False)

    def delta_pose(self, out: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """N_pose output ``(..., 9 | 6)`` -> ``dR (..., 3, 3)``, ``dt (..., 3)``; 0 -> identity."""
        dR = rotation_6d_to_matrix(out[..., :6] + self.identity_6d.to(out.dtype))
        return dR, out[..., -3:]

    def draw_points(
        self, R: torch.Tensor, t: torch.Tensor, mask: torch.Tensor, generator=None
    ) -> torch.Tensor:
        """Step 1's probes from the current poses: ``cfg.n_points`` points uniform in the ball
        ``B(c, r/2)`` (:func:`ball_center_and_radius`), ``(B, P, 3)``."""
        c, r = ball_center_and_radius(R, t, mask)
        return sample_ball(c, r / 2.0, self.cfg.n_points, generator)

    def point_features(self, feature_maps, points, K, R, t, image_hw) -> torch.Tensor:
        """The per-view token before ``T_refine``: ``(B, C, refine_dim)``."""
        feats, valid = sample_features(feature_maps, points, K, R, t, image_hw)
        B, C, P, _ = feats.shape
        g_x = fourier_encode(points, self.freqs_point)[:, None].expand(B, C, P, -1)
        g_R = fourier_encode(R.flatten(-2), self.freqs_pose)[:, :, None].expand(B, C, P, -1)
        g_t = fourier_encode(t, self.freqs_pose)[:, :, None].expand(B, C, P, -1)
        parts = [feats, valid[..., None].to(feats.dtype), g_x, g_R, g_t]
        per_point = self.e_refine(torch.cat(parts, dim=-1))  # (B, C, P, 32)
        return self.to_token(per_point.flatten(-2))

    def forward(
        self,
        feature_maps: torch.Tensor,
        K: torch.Tensor,
        image_hw: tuple[int, int],
        mask: torch.Tensor,
        R: torch.Tensor,
        t: torch.Tensor,
        generator: torch.Generator | None = None,
    ) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Refine the poses for ``cfg.refine_steps`` steps.

        Args:
            feature_maps: ``(B, C, D, h, w)``.
            K: ``(B, C, 3, 3)`` pixel intrinsics of the ``image_hw`` images.
            image_hw: ``(H, W)``.
            mask: ``(B, C)`` bool, True for real views (view 0 real).
            R: ``(B, C, 3, 3)``, t: ``(B, C, 3)`` initial canonical poses.
            generator: random source of the sample points (same seed, same output).

        Returns:
            ``[(R^(1), t^(1)), ..., (R^(T), t^(T))]``, each ``(B, C, 3, 3)``, ``(B, C, 3)``.
        """
        cfg = self.cfg
        B, C = mask.shape
        free = free_cameras(mask)[..., None]  # (B, C, 1)
        state = None
        points = None
        steps = []
        for _ in range(cfg.refine_steps):
            if points is None or cfg.resample_points:
                with torch.no_grad():
                    points = self.draw_points(R.detach(), t.detach(), mask, generator)
            token = self.point_features(feature_maps, points, K, R, t, image_hw)
            token = self.t_refine(token, mask).reshape(B * C, -1)
            if cfg.refine_recurrence == "lstm":
                state = self.recurrent(token, state)
                hidden = state[0]
            else:
                hidden = self.recurrent(token)
            dR, dt = self.delta_pose(self.n_pose(hidden).reshape(B, C, -1))
            eye = torch.eye(3, dtype=R.dtype, device=R.device)
            dR = torch.where(free[..., None], dR, eye)
            R = R @ dR
            t = t + dt * free.to(dt.dtype)
            steps.append((R, t))
        return steps
